"""Text to animation: extraction accuracy, the thesis table 5.1 cosines, and script-to-plan
time for a five-sentence script with warm caches (the situation inside Blender).

    .venv/bin/python bench/bench_text.py
    .venv/bin/python bench/bench_text.py --feasibility [--time-limit 3]

``--feasibility`` animates every script of the three script sets (a short MCMC each) and
counts those that become a feasible scene, listing the others with the reason.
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--feasibility", action="store_true",
                        help="animate every script of the script sets and count feasible ones")
    parser.add_argument("--time-limit", type=float, default=3.0,
                        help="MCMC time limit per script for --feasibility (s)")
    args = parser.parse_args()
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
