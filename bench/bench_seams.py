"""Foot skate at clip seams against the source capture (issue 6: "feet do not slide at seams
by more than in the source capture").

For the shipped plays (seed 0), over the frame steps within 8 frames of every seam, in the
scene (stitched, with and without the foot lock) and in the source capture (the same clip
ends straight from the library: the last 9 frame steps of the clip before a seam and the
first 9 of the clip after it), ``scene.metrics.SeamSkate`` prints:

* skate: the issue's measure, the fraction of frame steps in which a foot within 5 cm of the
  floor moves more than 2.5 cm;
* strict: the same with the denominator fixed (feet low in the unlocked scene, resp. in the
  capture itself), so lifting a foot does not count as stopping it;
* lifted: how often a toe low in the unlocked scene is >= 5 cm higher in the locked scene,
  against how often the capture itself has it that much higher (the stitch lowers feet);
* lifted off capture: how often a toe low in the capture is >= 5 cm higher in the scene.

Also the time the foot lock takes (all players of all plays, locked minus unlocked).

    .venv/bin/python bench/bench_seams.py [--time-limit 6]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.scene import player_motions  # noqa: E402
from motion_grammar_addon.scene.metrics import SeamSkate  # noqa: E402
from motion_grammar_addon.synthesis import synthesize  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-limit", type=float, default=6.0)
    args = ap.parse_args()
    lib = load_library(default_library_path())
    report = SeamSkate(radius=8)
    t_lock = t_free = 0.0
    for path in sorted((REPO / "motion_grammar_addon" / "data" / "plays").glob("*.json")):
        plan = synthesize(path, lib, seed=0, time_limit=args.time_limit, chains=2).plan
        t0 = time.perf_counter()
        locked = player_motions(plan, lib)
        t1 = time.perf_counter()
        free = player_motions(plan, lib, lock_feet_at_seams=False)
        t2 = time.perf_counter()
        t_lock, t_free = t_lock + t1 - t0, t_free + t2 - t1
        report.add(locked, free, lib)
    print(report.table())
    src = "source capture"
    for key in ("scene, foot lock", "scene, no foot lock"):
        print(f"{key} / source: skate {report.skate(key) / report.skate(src):.3f}, "
              f"strict {report.strict(key) / report.strict(src):.3f}")
    print(f"foot lock time {t_lock - t_free:.2f} s (player_motions {t_lock:.2f} s locked, "
          f"{t_free:.2f} s unlocked)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
