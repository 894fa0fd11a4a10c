"""Text to animation: extraction accuracy, the thesis table 5.1 cosines, and script-to-plan
time for a five-sentence script with warm caches (the situation inside Blender).

    .venv/bin/python bench/bench_text.py
"""

from __future__ import annotations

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

FIVE = ("A1 dribbles to the wing. A3 sets a screen on D2. A2 cuts to the basket. "
        "A1 passes the ball to A2. A2 lays it in.")


def main() -> int:
    t0 = time.perf_counter()
    nlp = load_pipeline()
    t1 = time.perf_counter()
    kv = load_vectors()
    t2 = time.perf_counter()
    library = load_library(default_library_path())
    print(f"load: spaCy {t1 - t0:.2f} s, GloVe {t2 - t1:.2f} s")
    for name in ("scripts.json", "scripts_heldout.json"):
        acc = evaluate(REPO / "tests" / "data" / name, nlp=nlp)
        print(f"\nextraction accuracy, {name}\n{acc.table()}")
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
