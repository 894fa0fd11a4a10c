"""Text to animation: extraction accuracy, the thesis table 5.1 cosines, and script-to-plan
time for a five-sentence script with warm caches (the situation inside Blender).

    .venv/bin/python bench/bench_text.py
    .venv/bin/python bench/bench_text.py --feasibility [--time-limit 3]
    .venv/bin/python bench/bench_text.py --annotated [--feasibility] [--heldout]
    .venv/bin/python bench/bench_text.py --annotated --feasibility --set scripts_blind_fresh.json
    .venv/bin/python bench/bench_text.py --speed
    .venv/bin/python bench/bench_text.py --vectors

``--feasibility`` animates every script of the three script sets (a short MCMC each) and
counts those that become a feasible scene, listing the others with the reason.
``--annotated`` scores the blind-written set (tests/data/scripts_blind_tuning.json; with
``--heldout`` also the held-out half, which must not be used for tuning) per action:
character, terminal, object, place. ``--speed`` times a five-sentence script from a cold
command line (``text animate`` in a new process) against a new process that only imports
numpy, and warm (as inside Blender) against synthesising the same staged diagram.
``--vectors`` compares the packaged float16 vectors with all 400,000 float32 ones.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.text import VerbMapper  # noqa: E402
from motion_grammar_addon.text.animate import animate_script  # noqa: E402
from motion_grammar_addon.text.evaluate import evaluate  # noqa: E402
from motion_grammar_addon.text.nlp import load_pipeline  # noqa: E402
from motion_grammar_addon.text.vectors import load_vectors  # noqa: E402

SETS = ("scripts.json", "scripts_heldout.json", "scripts_heldout2.json")
FIVE = ("A1 dribbles to the wing. A3 sets a screen on D2. A2 cuts to the basket. "
        "A1 passes the ball to A2. A2 lays it in.")


# The parts of a cold start, timed inside one new process (as `text animate` runs them).
COLD_PHASES = """
import sys, time
t0 = time.perf_counter()
from motion_grammar_addon.text.nlp import load_pipeline
nlp = load_pipeline(); t1 = time.perf_counter()
from motion_grammar_addon.library import default_library_path, load_library
library = load_library(default_library_path()); t2 = time.perf_counter()
from motion_grammar_addon.text import VerbMapper
mapper = VerbMapper(sorted(library.terminals())); t3 = time.perf_counter()
from motion_grammar_addon.text.animate import animate_script
from motion_grammar_addon.text.extract import extract_script
parsed = extract_script(open(sys.argv[1]).read()); t4 = time.perf_counter()
result = animate_script(parsed and open(sys.argv[1]).read(), library, mapper=mapper,
                        parsed=parsed); t5 = time.perf_counter()
print(f"spaCy import + model + rules {t1 - t0:.2f} s, library {t2 - t1:.2f} s, word vectors "
      f"{t3 - t2:.2f} s, reading {t4 - t3:.2f} s, staging + sampling {t5 - t4:.2f} s "
      f"({'feasible' if result.feasible else 'infeasible'})")
"""


def feasibility(library, mapper, time_limit: float) -> None:
    """Animate every script of every set; count feasible scenes and, among them, those
    whose chains are read exactly as annotated (a misread script can still give a feasible,
    wrong scene); print the failures."""
    import json

    from motion_grammar_addon.errors import MotionGrammarError
    from motion_grammar_addon.text.evaluate import chains
    for name in SETS:
        scripts = json.loads((REPO / "tests" / "data" / name).read_text())["scripts"]
        ok, right, failures = 0, 0, []
        for script in scripts:
            try:
                result = animate_script(script["text"], library, mapper=mapper, seed=0,
                                        time_limit=time_limit, relabel_jumps=0)
            except MotionGrammarError as exc:
                reasons = "; ".join(str(r) for r in getattr(exc, "problems", None) or [])
                failures.append((script["text"], f"error: {exc}" + (f": {reasons}" if reasons
                                                                    else "")))
                continue
            if result.feasible:
                ok += 1
                right += chains(result.parsed) == script["expect"]
            else:
                failures.append((script["text"], "violations: " + "; ".join(
                    f"{v['rule']} {v['player']} {v.get('detail', '')}"
                    for v in result.plan.get("violations", []))[:300]))
        print(f"\nanimate feasibility, {name}: {ok}/{len(scripts)} feasible, {right} of them "
              "read exactly as annotated")
        for text, why in failures:
            print(f"  - {text}\n      {why}")


def annotated(library, mapper, heldout: bool, with_feasibility: bool,
              time_limit: float, sets: list[str] | None = None) -> None:
    """Per-action scores on the blind-written sets (see tests/data/scripts_blind_README.md);
    ``sets`` names other annotated files in tests/data (the fresh held-out set)."""
    import json

    from motion_grammar_addon.text.evaluate import evaluate_annotated
    names = sets or (["scripts_blind_tuning.json"]
                     + (["scripts_blind_heldout.json"] if heldout else []))
    for name in names:
        path = REPO / "tests" / "data" / name
        texts = {s["id"]: s["text"] for s in json.loads(path.read_text())["scripts"]}
        score = evaluate_annotated(path, mapper, library if with_feasibility else None,
                                   time_limit=time_limit)
        print(f"\n{name}\n{score.table()}")
        for s in score.scripts:
            if not s.all_right or not score.feasible.get(s.id, True):
                print(f"  - {s.id} {texts[s.id]}" + ("" if score.feasible.get(s.id, True)
                                                       else "  [no complete scene]"))
                for miss in s.misses:
                    print(f"      {miss}")


def speed(library, mapper) -> None:
    """Cold: ``text animate`` of the five-sentence script in a new process vs a new process
    importing numpy; warm: script -> plan vs synthesising the staged diagram alone."""
    import os
    import subprocess
    import tempfile

    from motion_grammar_addon.synthesis import synthesize
    from motion_grammar_addon.text import extract_script
    from motion_grammar_addon.text.staging import stage_script
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "five.txt"
        script.write_text(FIVE, encoding="utf-8")
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        cold, base = [], []
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import numpy"], env=env, check=True)
            base.append(time.perf_counter() - t)
            t = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "text",
                                  "animate", "--file", str(script), "--out",
                                  str(Path(tmp) / "plan.json")], env=env,
                                 capture_output=True, text=True)
            cold.append(time.perf_counter() - t)
            if res.returncode != 0:
                print(res.stderr[-2000:])
        phases = subprocess.run([sys.executable, "-c", COLD_PHASES, str(script)], env=env,
                                capture_output=True, text=True)
    print(f"\ncold command line, five sentences: {', '.join(f'{c:.2f}' for c in cold)} s "
          f"(min {min(cold):.2f} s, goal 4 s; a bare 'import numpy' process {min(base):.2f} s,"
          f" ratio {min(cold) / min(base):.1f}x)")
    print(f"  where a cold process spends it: {phases.stdout.strip() or phases.stderr[-500:]}")
    animate_script("A1 passes to A2.", library, mapper=mapper, time_limit=2.0)   # warm-up
    warm, synth = [], []
    for seed in range(3):
        t = time.perf_counter()
        result = animate_script(FIVE, library, mapper=mapper, seed=seed, time_limit=5.0)
        warm.append(time.perf_counter() - t)
        diagram = stage_script(extract_script(FIVE), mapper).diagram
        t = time.perf_counter()
        synthesize(diagram, library, "basketball", seed=seed, time_limit=5.0, chains=2)
        synth.append(time.perf_counter() - t)
    print(f"warm (inside Blender), five sentences: {', '.join(f'{w:.2f}' for w in warm)} s "
          f"(min {min(warm):.2f} s, goal 2 s); "
          f"synthesising the staged diagram alone {', '.join(f'{s:.2f}' for s in synth)} s "
          f"(ratio {sum(warm) / sum(synth):.2f}); last scene "
          f"{'feasible' if result.feasible else 'infeasible'}")


def vectors_check(library) -> None:
    """Posteriors over the library's labels with the packaged vectors vs all 400,000 float32
    GloVe words, for every verb of the script sets."""
    import json
    import tempfile

    import numpy as np

    from motion_grammar_addon.text.vectors import build_vector_file, read_vector_file
    verbs = set()
    for name in SETS:
        for script in json.loads((REPO / "tests" / "data" / name).read_text())["scripts"]:
            verbs |= {a[0] for chain in script["expect"].values() for a in chain}
    labels = sorted(library.terminals())
    with tempfile.TemporaryDirectory() as tmp:
        full = VerbMapper(labels, vectors=read_vector_file(
            build_vector_file(tmp, words=0, dtype="float32")))
        for words in (20_000, 50_000, 100_000):
            packed = VerbMapper(labels, vectors=read_vector_file(
                build_vector_file(tmp, words=words, dtype="float16")))
            if packed.labels != full.labels:
                print(f"{words:>7} words float16: labels without a vector "
                      f"{sorted(set(full.labels) - set(packed.labels))}: too small")
                continue
            diffs, flips, unknown = [], [], []
            for verb in sorted(verbs):
                a, b = full.map(verb), packed.map(verb)
                if b.note and not a.note:
                    unknown.append(verb)
                diffs.append(float(np.abs(a.posterior - b.posterior).max()))
                if np.argmax(a.posterior) != np.argmax(b.posterior):
                    flips.append(verb)
            size = (Path(tmp) / f"glove-6b-50d-{words // 1000}k-float16.npy").stat().st_size
            print(f"{words:>7} words float16 ({size / 1e6:.1f} MB): {len(verbs)} verbs, max "
                  f"|dP| {max(diffs):.4f}, top label changed {flips or 'never'}, words "
                  f"missing {unknown or 'none'}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--feasibility", action="store_true",
                        help="animate every script of the script sets and count feasible ones")
    parser.add_argument("--time-limit", type=float, default=3.0,
                        help="MCMC time limit per script for --feasibility (s)")
    parser.add_argument("--annotated", action="store_true",
                        help="score the blind-written annotated set per action")
    parser.add_argument("--heldout", action="store_true",
                        help="with --annotated: also the held-out half (measure only)")
    parser.add_argument("--set", action="append", dest="sets", metavar="FILE",
                        help="with --annotated: score this file of tests/data instead "
                        "(repeatable), e.g. scripts_blind_fresh.json")
    parser.add_argument("--speed", action="store_true", help="cold and warm timings")
    parser.add_argument("--vectors", action="store_true",
                        help="packaged float16 vectors against the full float32 GloVe")
    args = parser.parse_args()
    if args.annotated or args.speed or args.vectors:
        library = load_library(default_library_path())
        mapper = VerbMapper(sorted(library.terminals()))
        if args.annotated:
            annotated(library, mapper, args.heldout, args.feasibility, args.time_limit,
                      args.sets)
        if args.speed:
            speed(library, mapper)
        if args.vectors:
            vectors_check(library)
        return 0
    t0 = time.perf_counter()
    nlp = load_pipeline()
    t1 = time.perf_counter()
    kv = load_vectors()
    t2 = time.perf_counter()
    library = load_library(default_library_path())
    print(f"load: spaCy {t1 - t0:.2f} s, GloVe {t2 - t1:.2f} s")
    for name in SETS:
        acc = evaluate(REPO / "tests" / "data" / name, nlp=nlp)
        print(f"\nextraction accuracy, {name}\n{acc.table()}")
    if args.feasibility:
        feasibility(library, VerbMapper(sorted(library.terminals()), vectors=kv),
                    args.time_limit)
        return 0
    words, motions = ["jog", "touch", "crush", "knock", "bounce"], \
        ["push", "run", "walk", "punch", "kick", "point", "bump"]
    print("\ncosine similarity (thesis table 5.1)\n" + " " * 8 +
          "".join(f"{m:>8}" for m in motions))
    for w in words:
        print(f"{w:<8}" + "".join(f"{kv.similarity(w, m):8.4f}" for m in motions))
    mapper = VerbMapper(sorted(library.terminals()), vectors=kv)
    print("\nverb -> top label of the shipped library")
    for verb in ("jog", "stroll", "sprint", "drive", "cut", "dunk", "lay in", "toss", "fake",
                 "defend", "wait", "shove"):
        top = mapper.map(verb).ranked()[:3]
        print(f"  {verb:<8} " + ", ".join(f"{l} {p:.2f}" for l, p in top))
    animate_script("A1 passes to A2.", library, mapper=mapper, time_limit=2.0)   # warm-up
    runs = []
    for seed in range(3):
        t = time.perf_counter()
        result = animate_script(FIVE, library, mapper=mapper, seed=seed, time_limit=5.0)
        runs.append((time.perf_counter() - t, result.feasible))
    print("\nfive-sentence script -> plan (warm caches): " +
          ", ".join(f"{s:.2f} s {'feasible' if f else 'with violations'}" for s, f in runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
