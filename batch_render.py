"""Headless batch rendering of tactics diagrams: synthesise, build the scene, write the files.

    blender -b [file.blend] --python-exit-code 1 --python batch_render.py -- --diagram PATH...
        --library LIB --out DIR [--engine workbench|eevee|cycles] [--resolution WxH]
        [--samples N] [--seed N] [--time-limit S] [--chains K] [--frames] [--still]
    python batch_render.py [--blend FILE.blend] --diagram PATH... --library LIB --out DIR ...
                                                                            (bpy module)

With ``--script FILE...`` each text script becomes a plan through the text-to-animation
engine (the same sampler) and is rendered the same way.

For every diagram ``NAME.json`` this writes ``NAME.plan.json``, ``NAME.blend`` and ``NAME.mp4``
(and with ``--frames`` PNG frames in ``NAME_frames/``) into DIR and prints a summary row. With
no ``--diagram`` the play sketched on the Tactics board of the opened .blend is rendered
(``--plan`` renders existing plans without synthesising). A failing diagram is reported and
the others still run. A play without a violation-free scene within the time limit (or a
``--plan`` whose own table or frame-by-frame check, ``synthesis.check``, lists violations)
is still rendered, its violations logged, and its row says ``INFEAS``. Exit code: 0 all
rendered and feasible, 1 some input failed or was infeasible (0 for infeasible ones with
``--allow-infeasible``), 2 bad command line.

The open .blend (``blender -b FILE.blend``, or ``--blend FILE``) is where every job starts:
its current scene, court and Tactics board; the first job uses it as it is in memory, later
ones reopen FILE (``StartFile``). Without a file each job starts from an empty scene.

Flags that are not given come from the open scene's own synthesis settings when it
overrides the preferences, then the add-on preferences (when the extension is enabled in
this Blender: seed, time limit, chains, engine, resolution, samples), then the built-in
defaults (``resolve_settings``); the summary's first log line says which.

Under Blender, ``--python`` runs this file as ``__main__``; the final ``sys.exit(code)``
raises SystemExit, which Blender's ``BPY_run_filepath`` hands to Python's ``PyErr_Print``, and
that ends the process with ``code``. ``--python-exit-code 1`` (before ``--python``) makes an
exception that escapes the script fail the process too; without it Blender exits 0.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent
PACKAGE = "motion_grammar"        # the repository imported as a package under this name
log = logging.getLogger("motion_grammar.batch_render")


def _script_args(argv: list[str]) -> list[str]:
    """Arguments meant for this script: after ``--`` under Blender, all of them under python."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="batch_render.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--diagram", nargs="+", default=[], metavar="PATH",
                   help="diagram@1 JSON files (default: the Tactics sketch of the open .blend)")
    p.add_argument("--blend", default=None, metavar="FILE",
                   help="open this .blend first (what `blender -b FILE` does; for python runs)")
    p.add_argument("--plan", nargs="+", default=[], metavar="PATH",
                   help="render existing plan@1 files instead of synthesising")
    p.add_argument("--script", nargs="+", default=[], metavar="FILE",
                   help="text scripts: each becomes a plan (text to animation) and a video")
    p.add_argument("--scene", default=None, metavar="SCENE.json",
                   help="named places for --script: {name: [x, y]} in court metres")
    p.add_argument("--library", default=None, metavar="LIB",
                   help="action library .mglib (default: the shipped sample library)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    # Defaults of None: resolved in ``resolve_settings`` from the open scene's override, the
    # add-on preferences (when the extension is enabled in this Blender), else built in.
    p.add_argument("--engine", default=None, choices=("workbench", "eevee", "cycles"),
                   help="render engine (default: preferences, else workbench)")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="render size (default: preferences, else 640x360)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="render samples (default: preferences, else 16 for Cycles/EEVEE, "
                        "FXAA for Workbench)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="sampler seed (default: scene override, preferences, else 0)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="synthesis time limit per diagram, seconds (default: scene override, "
                        "preferences, else 10)")
    p.add_argument("--chains", type=int, default=None, metavar="K",
                   help="tempering chains (default: scene override, preferences, else 4)")
    p.add_argument("--grammar", default="basketball", help="grammar file or shipped name")
    p.add_argument("--frames", action="store_true", help="also write PNG frames")
    p.add_argument("--frame-step", type=int, default=1, metavar="N",
                   help="render every Nth frame (quick previews)")
    p.add_argument("--no-video", action="store_true", help="skip the MP4")
    p.add_argument("--rig", action="append", default=[], metavar="[ID=]FILE[:OBJECT]",
                   help="put every player (or player/team ID: offense=, defense=) on the "
                        "armature of a .blend/.fbx/.glb file (repeatable)")
    p.add_argument("--rig-map", default=None, metavar="MAP.json",
                   help="JSON bone map completing or overriding the rigs' auto-detected names")
    p.add_argument("--export", action="append", default=[], choices=("glb", "fbx"),
                   help="also write NAME.glb / NAME.fbx with one animation per player "
                        "(repeatable)")
    p.add_argument("--keep-nla", action="store_true",
                   help="key the characters (--rig) as one NLA strip per player instead of "
                        "each player's active action")
    p.add_argument("--export-per-player", action="store_true",
                   help="with --export: one file per player, NAME_<player>.glb / .fbx")
    p.add_argument("--allow-infeasible", action="store_true",
                   help="exit 0 even when a play has no violation-free scene within the time "
                        "limit (it is rendered either way, its violations listed)")
    p.add_argument("--still", action="store_true",
                   help="also write NAME.still.png, the play's middle frame (farm contact sheets)")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def load_package():
    """Import the extension from this file's folder as the package ``motion_grammar`` (works
    under blender and python); after it the functions below import it plainly."""
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    spec = importlib.util.spec_from_file_location(
        PACKAGE, REPO / "__init__.py", submodule_search_locations=[str(REPO)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    spec.loader.exec_module(module)
    return module


@dataclass
class StartFile:
    """Where every job starts: the .blend that was open when the script began (``blender -b
    FILE.blend``, or ``--blend``), in the scene that was current, else an empty scene.

    The first job uses the open file as it is in memory (what ``blender -b FILE.blend
    [-S SCENE] [--python-expr ...] --python batch_render.py`` left there); later jobs reopen
    FILE from disk and select the same scene, so no job sees the previous one's play."""

    filepath: str | None
    scene: str | None
    untouched: bool = True

    @property
    def name(self) -> str | None:
        return Path(self.filepath).stem if self.filepath else None

    def enter(self, bpy):
        """Reset to the start state; returns the scene the job works in."""
        if self.filepath is None:
            bpy.ops.wm.read_homefile(use_empty=True)
            return bpy.context.scene
        if self.untouched:
            self.untouched = False
        else:
            bpy.ops.wm.open_mainfile(filepath=self.filepath)
        scene = bpy.data.scenes.get(self.scene) if self.scene else None
        if scene is None:
            return bpy.context.scene
        window = bpy.context.window or next(iter(bpy.context.window_manager.windows), None)
        if window is not None and window.scene != scene:
            window.scene = scene          # context.scene / view_layer follow the window
        if bpy.context.scene != scene:
            log.warning("cannot make scene %r current (no window); using %r", scene.name,
                        bpy.context.scene.name)
            return bpy.context.scene
        return scene


def resolve_settings(args, prefs=None, scene_props=None) -> dict[str, str]:
    """Fill in the flags that were not given, in this order: the open scene's own synthesis
    settings when it overrides the preferences (Synthesis panel, *Use preferences* off), the
    add-on preferences (when the extension is enabled in this Blender), the built-in
    defaults. Returns where each value came from."""
    from motion_grammar import preferences as pref_mod
    synth = pref_mod.synthesis_settings(scene_props, prefs)
    render_defaults = pref_mod.batch_render_defaults(prefs)
    render_source = "preferences" if prefs is not None else "built-in"
    w, h = render_defaults.resolution
    fallback = {"seed": (synth.seed, synth.source),
                "time_limit": (synth.time_limit, synth.source),
                "chains": (synth.chains, synth.source),
                "engine": (render_defaults.engine, render_source),
                "resolution": (f"{w}x{h}", render_source),
                "samples": (render_defaults.samples, render_source)}
    sources = {}
    for name, (value, source) in fallback.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
            sources[name] = source
        else:
            sources[name] = "command line"
    return sources


def synthesise(diagram, library, args):
    """Run the synthesiser synchronously (the same job the operator runs in background mode)."""
    from motion_grammar.blender_io import synthesis_job as job_mod
    job = job_mod.SynthesisJob(job_mod.JobInputs(
        diagram=diagram, library=library, grammar=args.grammar, seed=args.seed,
        time_limit=args.time_limit, chains=args.chains)).start()
    state = job.wait()
    if state == "failed":
        raise job.error
    return job.result


def animate(path: Path, library, args):
    """A script file -> ``ScriptResult`` (plan@1 and the scene the synthesiser evaluated)
    through the text-to-animation engine."""
    from motion_grammar.motion_grammar_addon.errors import TextError
    from motion_grammar.motion_grammar_addon.text import animate as text_anim, staging
    scene = staging.read_scene_file(args.scene) if args.scene else {}
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TextError(
            f"cannot read the script: {exc.strerror}", where=str(path)) from exc
    result = text_anim.animate_script(text, library, grammar=args.grammar, scene=scene,
                                      seed=args.seed, time_limit=args.time_limit,
                                      name=path.stem)
    for problem in result.problems:
        log.warning("%s: %s", path.name, problem)
    return result


def plan_violations(plan: dict, violations: list[dict] | None = None) -> list[dict]:
    """What keeps ``plan`` from being feasible: the synthesiser's table (or the plan's own)
    plus the frame-by-frame scene checks of the finished plan (``synthesis.check``), so a
    plan file from anywhere is judged by the same numbers."""
    from motion_grammar.motion_grammar_addon.synthesis.check import check_plan
    table = list(plan.get("violations") or []) if violations is None else list(violations)
    seen = {(v.get("rule"), v.get("player"), v.get("element")) for v in table}
    for v in check_plan(plan):
        if (v["rule"], v["player"], v["element"]) not in seen:
            table.append(v)
    return table


def violation_summary(table: list[dict], limit: int = 4) -> str:
    """``N violation(s): rule player@frame, ...`` for the summary row."""
    parts = [f"{v.get('rule')} {v.get('player')}"
             + (f"@{v['frame']}" if v.get("frame") is not None else "") for v in table[:limit]]
    more = f", +{len(table) - limit} more" if len(table) > limit else ""
    return f"{len(table)} violation(s): {', '.join(parts)}{more}"


def run_one(bpy, name: str, source: Path | None, library, args, start: StartFile,
            plan: dict | None = None, script: Path | None = None) -> dict:
    """One diagram (or sketch, or plan) -> NAME.plan.json, NAME.blend, NAME.mp4."""
    from motion_grammar.blender_io import grease_pencil, play as play_mod, render
    from motion_grammar.motion_grammar_addon.errors import DiagramError
    from motion_grammar.motion_grammar_addon.tactics import load_diagram
    out = Path(args.out)
    row = {"name": name, "ok": False, "feasible": None, "frames": 0, "seconds": 0.0,
           "synth_s": 0.0, "render_s": 0.0, "message": ""}
    t0 = time.perf_counter()
    scene = start.enter(bpy)
    scene_motion = None      # the synthesiser's evaluation (SynthesisResult / ScriptResult.scene)
    if script is not None:
        t = time.perf_counter()
        result = animate(script, library, args)
        row["synth_s"] = time.perf_counter() - t
        plan, scene_motion = result.plan, result.scene
        row["feasible"] = bool(result.feasible)
    elif plan is None:
        if source is not None:
            diagram = load_diagram(source)
        else:
            read = grease_pencil.read_diagram(scene=scene, grammar=args.grammar)
            if not read.ok:
                raise DiagramError(
                    "the Tactics sketch cannot be read",
                    where=start.filepath or "open scene",
                    problems=list(read.problems),
                    hint="; ".join(str(p) for p in read.problems))
            diagram = read.diagram
        t = time.perf_counter()
        result = synthesise(diagram, library, args)
        row["synth_s"] = time.perf_counter() - t
        plan, scene_motion = result.plan, result.scene
        row["feasible"] = bool(result.feasible)
    table = plan_violations(plan)
    row["feasible"] = not table if row["feasible"] is None else bool(row["feasible"] and not table)
    row["violations"] = table
    for v in table:
        log.warning("%s: violation %s player %s element %s frame %s: %s %s (tolerance %s) %s",
                    name, v.get("rule"), v.get("player"), v.get("element"), v.get("frame"),
                    v.get("value"), v.get("unit", ""), v.get("tolerance"), v.get("detail", ""))
    plan_path = out / f"{name}.plan.json"
    plan_path.write_text(json.dumps(plan, indent=1))
    if args.rig:
        from motion_grammar.blender_io import retarget
        retarget.assign_from_specs(scene, args.rig, args.rig_map)
        retarget.set_keep_strips(scene, args.keep_nla)
    play = play_mod.build_play(plan, library, scene, scene_motion=scene_motion)
    render.configure(scene, render.RenderOptions(
        engine=args.engine, resolution=render.parse_resolution(args.resolution),
        samples=args.samples, frame_step=args.frame_step))
    blend = out / f"{name}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True, compress=True)
    if args.export:
        from motion_grammar.blender_io import export
        for fmt in dict.fromkeys(args.export):
            export.export_play(play.play, out / f"{name}.{fmt}", fmt, scene,
                               per_player=args.export_per_player)
    t = time.perf_counter()
    if not args.no_video:
        render.render_video(scene, out / f"{name}.mp4")
    if args.frames:
        render.render_frames(scene, out / f"{name}_frames", name)
    if args.still:
        [still] = render.render_frames(scene, out, f"{name}.still",
                                       [(play.frame_start + play.frame_end) // 2])
        still.replace(out / f"{name}.still.png")
    row["render_s"] = time.perf_counter() - t
    row.update(ok=True, frames=play.frame_end - play.frame_start + 1,
               seconds=time.perf_counter() - t0,
               message="ok" if row["feasible"] else "infeasible, rendered anyway: "
               + violation_summary(table))
    return row


def check_rig_args(args) -> str | None:
    """What is wrong with ``--rig`` / ``--rig-map`` before any job starts, or None."""
    from motion_grammar.motion_grammar_addon import errors
    from motion_grammar.motion_grammar_addon.retarget import load_map
    from motion_grammar.motion_grammar_addon.retarget.sources import parse_rig
    if args.rig_map:
        try:
            load_map(args.rig_map)
        except errors.MotionGrammarError as exc:
            return f"--rig-map: {exc}"
    for spec in args.rig:
        source = parse_rig(spec)
        if source.file is None:
            return (f"--rig {spec}: give a .blend, .fbx, .glb or .gltf file "
                    "(FILE, FILE:OBJECT or ID=FILE[:OBJECT])")
        if not Path(source.file).is_file():
            return f"--rig {spec}: no such file {source.file}"
    return None


def _print_rows(rows: list[dict]) -> None:
    header = f"{'play':<24} {'status':<7} {'feasible':<8} {'frames':>6} {'synth s':>8} {'render s':>9}  message"
    print(header)
    for r in rows:
        feas = "-" if r["feasible"] is None else ("yes" if r["feasible"] else "no")
        status = "FAILED" if not r["ok"] else ("ok" if r["feasible"] is not False else "INFEAS")
        print(f"{r['name']:<24} {status:<7} {feas:<8} {r['frames']:>6} "
              f"{r['synth_s']:>8.2f} {r['render_s']:>9.2f}  {r['message']}")
    sys.stdout.flush()


@dataclass
class Job:
    """One input to render: a diagram file (``source``), a script (``script``), an existing
    plan (``plan``, read from ``source``), or the open file's sketch (none of them);
    ``error``: why the input cannot be read (reported in its row)."""

    name: str
    source: Path | None = None
    plan: dict | None = None
    script: Path | None = None
    error: str | None = None


def parse_args(argv: list[str]):
    """The script's arguments, or the exit code (0 for --help, 2 for a bad command line)."""
    parser = build_parser()
    try:
        args = parser.parse_args(_script_args(argv))
        if args.resolution is not None:
            _ = tuple(int(v) for v in args.resolution.lower().split("x"))
            if len(_) != 2:
                raise ValueError
    except SystemExit as exc:
        return 2 if exc.code else 0
    except ValueError:
        print(f"batch_render.py: error: --resolution {args.resolution!r} must look like 640x360",
              file=sys.stderr)
        return 2
    return args


def list_jobs(args, start: StartFile) -> list[Job]:
    """Diagrams, then scripts, then plans; with none of them the open file's sketch."""
    jobs = [Job(Path(d).stem, source=Path(d)) for d in args.diagram]
    scripts = {Path(f).stem: Path(f) for f in args.script}
    jobs += [Job(name, script=path) for name, path in scripts.items()]
    for p in args.plan:
        path = Path(p)
        try:
            jobs.append(Job(path.name.removesuffix(".json").removesuffix(".plan"), source=path,
                            plan=json.loads(path.read_text())))
        except (OSError, json.JSONDecodeError) as exc:
            jobs.append(Job(path.stem, source=path, error=f"{path}: cannot read plan: {exc}"))
    if not jobs and start.filepath is not None:
        jobs.append(Job(start.name))
    return jobs


def failed_row(name: str, message: str) -> dict:
    return {"name": name, "ok": False, "feasible": None, "frames": 0, "synth_s": 0.0,
            "render_s": 0.0, "seconds": 0.0, "message": message}


def run_jobs(bpy, jobs: list[Job], library, args, start: StartFile) -> list[dict]:
    """Every job in turn; a failing one gets its row and the others still run."""
    from motion_grammar.motion_grammar_addon import errors
    rows = []
    for job in jobs:
        try:
            if job.error is not None:
                raise errors.MotionGrammarError(job.error)
            if job.script is not None:
                rows.append(run_one(bpy, job.name, None, library, args, start, script=job.script))
            else:
                rows.append(run_one(bpy, job.name, job.source if job.plan is None else None,
                                    library, args, start, job.plan))
        except errors.MotionGrammarError as exc:
            detail = "; ".join(str(p) for p in getattr(exc, "problems", None) or []) or str(exc)
            print(f"batch_render.py: {job.name}: {exc}", file=sys.stderr)
            rows.append(failed_row(job.name, detail))
        except Exception as exc:   # a bug: report it with the traceback, keep going
            traceback.print_exc()
            rows.append(failed_row(job.name, f"internal error: {type(exc).__name__}: {exc}"))
    return rows


def exit_code(rows: list[dict], args) -> int:
    """0 when every job rendered and was feasible (or --allow-infeasible), else 1."""
    infeasible = [r["name"] for r in rows if r["ok"] and r["feasible"] is False]
    if infeasible and not args.allow_infeasible:
        print(f"batch_render.py: no violation-free scene within the time limit for "
              f"{', '.join(infeasible)} (rendered; see the violations above, raise "
              f"--time-limit, or pass --allow-infeasible)", file=sys.stderr)
    ok = all(r["ok"] for r in rows) and (args.allow_infeasible or not infeasible)
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """Flags, start file, settings, library, jobs, summary rows; the process's exit code."""
    args = parse_args(sys.argv if argv is None else argv)
    if isinstance(args, int):
        return args
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    import bpy
    load_package()
    from motion_grammar import preferences
    from motion_grammar.blender_io import render
    from motion_grammar.motion_grammar_addon import errors, library as lib_mod
    if args.blend:
        if not Path(args.blend).is_file():
            print(f"batch_render.py: error: --blend {args.blend}: no such file", file=sys.stderr)
            return 2
        bpy.ops.wm.open_mainfile(filepath=str(Path(args.blend).resolve()))
    start = StartFile(bpy.data.filepath or None,
                      bpy.context.scene.name if bpy.context.scene is not None else None)
    prefs = preferences.find_addon_preferences(bpy.context.preferences)
    sources = resolve_settings(args, prefs,
                               getattr(bpy.context.scene, "motion_grammar_synthesis", None))
    try:
        render.parse_resolution(args.resolution)
    except ValueError as exc:
        print(f"batch_render.py: error: --resolution: {exc}", file=sys.stderr)
        return 2
    log.info("settings: %s", ", ".join(f"{k.replace('_', '-')} {getattr(args, k)} ({v})"
                                       for k, v in sources.items()))
    problem = check_rig_args(args)
    if problem:
        print(f"batch_render.py: error: {problem}", file=sys.stderr)
        return 2
    jobs = list_jobs(args, start)
    if not jobs:
        print("batch_render.py: error: give --diagram PATH... (or open a .blend with a "
              "Tactics sketch: blender -b FILE.blend --python batch_render.py -- ...)",
              file=sys.stderr)
        return 2
    bpy.context.preferences.filepaths.save_version = 0    # re-runs overwrite, no NAME.blend1
    Path(args.out).mkdir(parents=True, exist_ok=True)
    try:
        library = lib_mod.load_library(args.library or lib_mod.default_library_path())
    except errors.MotionGrammarError as exc:
        print(f"batch_render.py: {exc}", file=sys.stderr)
        return 1
    rows = run_jobs(bpy, jobs, library, args, start)
    _print_rows(rows)
    return exit_code(rows, args)


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(code)
