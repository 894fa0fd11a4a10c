"""Foot skate at clip seams against the source capture (issue: "feet do not slide at seams by
more than in the source capture").

For the shipped plays (seed 0), the fraction of frame steps within 8 frames of a seam where a
foot within 5 cm of the floor moves more than 2.5 cm, in the scene (stitched, with and
without the foot lock), against the same measure over the same clip ends in the raw capture
(the last 9 frames of the clip before a seam and the first 9 of the clip after it).

    .venv/bin/python bench/bench_seams.py [--time-limit 6]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.scene import player_motions  # noqa: E402
from motion_grammar_addon.scene.kinematics import forward_positions  # noqa: E402
from motion_grammar_addon.scene.metrics import skating_frames  # noqa: E402
from motion_grammar_addon.synthesis import synthesize  # noqa: E402

RADIUS = 8


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-limit", type=float, default=6.0)
    args = ap.parse_args()
    lib = load_library(default_library_path())
    sk = lib.skeleton
    windows = {"scene, foot lock": [], "scene, no foot lock": [], "source capture": []}
    for path in sorted((REPO / "motion_grammar_addon" / "data" / "plays").glob("*.json")):
        plan = synthesize(path, lib, seed=0, time_limit=args.time_limit, chains=2).plan
        for locked, key in ((True, "scene, foot lock"), (False, "scene, no foot lock")):
            for m in player_motions(plan, lib, lock_feet_at_seams=locked).values():
                mask = skating_frames(forward_positions(sk, m.root_positions, m.rotations), sk)
                windows[key] += [mask[max(0, s - 1 - RADIUS):min(mask.size, s + RADIUS)]
                                 for s in m.seams]
        for m in player_motions(plan, lib).values():
            ids = [i.clip_index for i in m.instances]
            for a, b in zip(ids[:-1], ids[1:]):
                for clip, part in ((a, slice(-RADIUS - 1, None)), (b, slice(0, RADIUS + 1))):
                    rows = lib.rows(clip)
                    pos = forward_positions(sk, lib.root_positions[rows].astype(float),
                                            lib.rotations[rows].astype(float))
                    windows["source capture"].append(skating_frames(pos, sk)[part])
    for key, parts in windows.items():
        print(f"{key:<22} {np.concatenate(parts).mean():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
