// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type "motion-grammar-batch" (Flamenco names a job type after its file:
// motion_grammar_batch.js). Written by
//     python -m motion_grammar_addon farm flamenco-jobtype --out MANAGER_DIR/scripts/
// from the template in motion_grammar_addon/farm/; put it in the `scripts` folder next to the
// flamenco-manager executable. Flamenco reads scripts/ again for every job type request, so
// refreshing the job types (Blender add-on, web interface) picks up a new version.
//
// One task per diagram x seed (x engine x resolution x samples); each task is one Blender
// process: {blender} {blenderArgs} [blendfile] --python-exit-code 1 --python batch_render.py
// -- --diagram D --library L --out OUT/<play>/seed-<n> --seed N ...  The argv equals the one
// the extension's Python task builder (motion_grammar_addon/farm/tasks.py) makes; the tests
// compile this file under node against a stand-in of Flamenco's `author` API and compare.
//
// Flamenco runs job compiler scripts in strict mode with only its own globals (author, path,
// print, ...): no console, require or timers here.

const DEFAULTS = /* defaults: */ {"script": "batch_render.py", "library": "", "output_root": ""} /* :defaults */;

const ENGINES = ["workbench", "eevee", "cycles"];

const JOB_TYPE = {
    label: "Motion Grammar batch",
    description: "Render tactics diagrams with several sampler seeds (and engines, " +
        "resolutions, samples): one Blender task per variant, each into OUT/<play>/seed-<n>",
    settings: [
        { key: "diagrams", type: "string", required: true,
          description: "Diagram JSON files (motion-grammar/diagram@1) as the workers see them, separated by ';'" },
        { key: "seeds", type: "string", required: true, default: "0-7",
          description: "Sampler seeds in frame-range notation: '0-7', '1,3,5-9', '2..4'" },
        { key: "library", type: "string", subtype: "file_path", default: DEFAULTS.library,
          description: "Action library (.mglib); empty: the library shipped with the extension" },
        { key: "output_root", type: "string", subtype: "dir_path", required: true,
          default: DEFAULTS.output_root,
          description: "Output folder on shared storage; each task writes OUT/<play>/seed-<n>" },
        { key: "engines", type: "string", default: "",
          description: "Render engines separated by ';' (workbench, eevee, cycles); empty: the add-on default" },
        { key: "resolutions", type: "string", default: "",
          description: "Resolutions WxH separated by ';' (e.g. '640x360;1280x720'); empty: the add-on default" },
        { key: "samples", type: "string", default: "",
          description: "Render samples separated by ';'; empty: the engine's default" },
        { key: "time_limit", type: "float", default: 0.0, propargs: {min: 0},
          description: "Synthesis time limit per task in seconds; 0: the add-on default" },
        { key: "chains", type: "int32", default: 0, propargs: {min: 0},
          description: "Parallel-tempering chains; 0: the add-on default" },
        { key: "still", type: "bool", default: true,
          description: "Also render the play's middle frame (NAME.still.png) for contact sheets" },
        { key: "video", type: "bool", default: true, description: "Render the MP4" },
        { key: "allow_infeasible", type: "bool", default: false,
          description: "Exit 0 for a play without a violation-free scene within the time limit (rendered either way), so Flamenco does not fail and retry its task" },
        { key: "rigs", type: "string", default: "",
          description: "Characters separated by ';': FILE[:OBJECT] for every player, ID=FILE[:OBJECT] for a player or team (offense=, defense=); empty: the add-on's mannequins" },
        { key: "rig_map", type: "string", subtype: "file_path", default: "",
          description: "JSON bone map completing or overriding the characters' detected bone names" },
        { key: "exports", type: "string", default: "",
          description: "Export formats separated by ';' (glb, fbx): NAME.glb / NAME.fbx beside NAME.blend" },
        { key: "keep_nla", type: "bool", default: false,
          description: "Keep the characters' keys as NLA strips (default: one active action per player)" },
        { key: "script", type: "string", subtype: "file_path", required: true,
          default: DEFAULTS.script, visible: "submission",
          description: "batch_render.py of the Motion Grammar extension, as the workers see it" },
        { key: "blendfile", type: "string", subtype: "file_path", default: "",
          description: "Optional .blend every task starts from (its court and scene); empty: an empty scene" },
    ]
};

function splitList(text) {
    const seen = new Set();
    const out = [];
    for (const part of String(text || "").split(/[;\n]/)) {
        const item = part.trim();
        if (item !== "" && !seen.has(item)) {
            seen.add(item);
            out.push(item);
        }
    }
    return out;
}

function parseSeeds(text) {
    const seeds = new Set();
    for (const raw of String(text).split("..").join("-").split(",")) {
        const part = raw.trim();
        const bounds = part.split("-").map((b) => b.trim());
        if (part === "" || bounds.length > 2 || !bounds.every((b) => /^[0-9]+$/.test(b))) {
            throw `motion-grammar-batch: seed range part '${part}' of '${text}' is not N or A-B ` +
                "(write seeds like 0-7 or 1,3,5-9)";
        }
        const lo = parseInt(bounds[0], 10);
        const hi = parseInt(bounds[bounds.length - 1], 10);
        if (hi < lo) {
            throw `motion-grammar-batch: seed range '${part}' runs backwards (write ${hi}-${lo})`;
        }
        for (let s = lo; s <= hi; s++) {
            seeds.add(s);
        }
    }
    return Array.from(seeds).sort((a, b) => a - b);
}

function checkResolution(text) {
    const m = /^\s*([0-9]+)\s*[xX]\s*([0-9]+)\s*$/.exec(text);
    if (!m || parseInt(m[1], 10) < 4 || parseInt(m[2], 10) < 4) {
        throw `motion-grammar-batch: resolution '${text}' must look like 640x360`;
    }
    return `${parseInt(m[1], 10)}x${parseInt(m[2], 10)}`;
}

function orDefault(values) {
    return values.length > 0 ? values : [null];
}

function compileJob(job) {
    const settings = job.settings;
    const diagrams = splitList(settings.diagrams);
    if (diagrams.length === 0) {
        throw "motion-grammar-batch: no diagram given (setting 'diagrams': diagram JSON paths separated by ';')";
    }
    if (!settings.output_root) {
        throw "motion-grammar-batch: no output folder given (setting 'output_root')";
    }
    const seeds = parseSeeds(settings.seeds);
    const engines = orDefault(splitList(settings.engines));
    for (const e of engines) {
        if (e !== null && ENGINES.indexOf(e) < 0) {
            throw `motion-grammar-batch: unknown engine '${e}' (use one of ${ENGINES.join(", ")})`;
        }
    }
    const resolutions = orDefault(splitList(settings.resolutions).map(checkResolution));
    const samples = orDefault(splitList(settings.samples).map((s) => {
        if (!/^[0-9]+$/.test(s)) {
            throw `motion-grammar-batch: samples '${s}' must be a whole number`;
        }
        return parseInt(s, 10);
    }));
    const plays = {};
    for (const d of diagrams) {
        const play = path.stem(d);
        if (plays[play] !== undefined) {
            throw `motion-grammar-batch: two diagrams are both named '${play}': ${plays[play]} and ${d} ` +
                "(rename one: each play's outputs go to OUT/<file stem>/)";
        }
        plays[play] = d;
    }
    const suffix = (value, many, fmt) => (many && value !== null ? `-${fmt(value)}` : "");
    for (const diagram of diagrams) {
        const play = path.stem(diagram);
        for (const seed of seeds) {
            for (const engine of engines) {
                for (const res of resolutions) {
                    for (const spp of samples) {
                        const folder = `seed-${seed}` +
                            suffix(engine, engines.length > 1, String) +
                            suffix(res, resolutions.length > 1, String) +
                            suffix(spp, samples.length > 1, (s) => `s${s}`);
                        const out = path.join(settings.output_root, play, folder);
                        const args = ["--diagram", diagram];
                        if (settings.library) {
                            args.push("--library", settings.library);
                        }
                        args.push("--out", out, "--seed", String(seed));
                        if (engine) {
                            args.push("--engine", engine);
                        }
                        if (res) {
                            args.push("--resolution", res);
                        }
                        if (spp) {
                            args.push("--samples", String(spp));
                        }
                        if (settings.time_limit) {
                            args.push("--time-limit", String(settings.time_limit));
                        }
                        if (settings.chains) {
                            args.push("--chains", String(settings.chains));
                        }
                        if (settings.still) {
                            args.push("--still");
                        }
                        if (!settings.video) {
                            args.push("--no-video");
                        }
                        if (settings.allow_infeasible) {
                            args.push("--allow-infeasible");
                        }
                        for (const rig of splitList(settings.rigs)) {
                            args.push("--rig", rig);
                        }
                        if (settings.rig_map) {
                            args.push("--rig-map", settings.rig_map);
                        }
                        for (const fmt of splitList(settings.exports)) {
                            args.push("--export", fmt);
                        }
                        if (settings.keep_nla) {
                            args.push("--keep-nla");
                        }
                        const task = author.Task(`${play}-${folder}`, "blender");
                        task.addCommand(author.Command("blender-render", {
                            exe: "{blender}",
                            exeArgs: "{blenderArgs}",
                            argsBefore: [],
                            blendfile: settings.blendfile || "",
                            args: ["--python-exit-code", "1", "--python", settings.script, "--"].concat(args),
                        }));
                        job.addTask(task);
                    }
                }
            }
        }
    }
}
