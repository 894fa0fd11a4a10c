"""Seams are as smooth on the evaluated character in Blender as the clips' own motion.

The NLA writer puts one strip per clip on one track with blend in/out 0 and bakes the thesis
Stitch/Warp into each strip's action (``blender_io/nla.py``). This measures, on the rigs
Blender evaluates frame by frame, the per-frame displacement of every joint at the step
across each seam against the steps inside clips (outside the stitch window), for real plans
of three shipped plays; then the same with the engine's stitch switched off
(``player_motions(..., stitch=False)``).

Measured (7 plays x seeds 0-2, 2 s synthesis, 1 chain; bench/bench_nla.py prints the same on
its own plan): per-joint speed p99 at seams 17.7 cm/frame against 11.9 inside clips (ratio
1.48 pooled, 1.07-1.68 per plan), while the clips' own motion right next to the same seams
has p99 18.3: seams sit where players move fast (mid-run, into a catch), and the stitched
seam step is no faster than the capture there. Hence the bounds: seam p99 <= 2 x the inside
p99 and <= 1.3 x the clips' own p99 next to the seams. Without the stitch the seam p99 is
79.8 cm/frame (ratio 6.7 pooled, >= 4.8 per plan): >= 3 x inside is required of it, which
shows the measure sees a seam jump.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"
NAMES = ("pass_and_shoot", "screen", "give_and_go")


@pytest.fixture(scope="module")
def plans(mg, library):
    synth = mg("motion_grammar_addon.synthesis")
    return [synth.synthesize(PLAYS / f"{name}.json", library, "basketball", seed=0,
                             time_limit=2.0, chains=1).plan for name in NAMES]


def _measure(mg, library, plans, **switches):
    """Pooled per-joint step speeds (m/frame): seam steps, inside clips, clips next to seams."""
    nla = mg("blender_io.nla")
    poses = mg("motion_grammar_addon.scene.poses")
    metrics = mg("motion_grammar_addon.scene.metrics")
    names = list(library.skeleton.names)
    seam, inside, near = [], [], []
    for plan in plans:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        motions = poses.player_motions(plan, library, **switches)
        built = nla.apply_plan(plan, library, scene=scene, motions=motions, with_ball=False)
        frames = range(built.frame_start, built.frame_end + 1)
        evaluated = nla.evaluated_joint_positions(scene, built.rigs, names, frames)
        parts = metrics.pooled_seam_speeds(evaluated, motions, plan["frame_count"],
                                           clear=poses.STITCH_FRAMES + 6)
        for pool, part in zip((seam, inside, near), parts):
            pool.append(part)
    return tuple(np.concatenate(x) for x in (seam, inside, near))


def test_seams_are_no_jumpier_than_the_clips(mg, library, plans):
    seam, inside, near = _measure(mg, library, plans)
    assert seam.shape[0] >= 30                       # enough seams to speak of a p99
    p_seam, p_inside, p_near = (np.percentile(x, 99) for x in (seam, inside, near))
    raw_seam, raw_inside, _ = _measure(mg, library, plans, stitch=False)
    p_raw = np.percentile(raw_seam, 99)
    print(f"seams {seam.shape[0]} steps x {seam.shape[1]} joints: p99 {100 * p_seam:.1f} "
          f"cm/frame (max {100 * seam.max():.1f}), inside clips {100 * p_inside:.1f} "
          f"(max {100 * inside.max():.1f}), clips next to the seams {100 * p_near:.1f}; "
          f"without the stitch {100 * p_raw:.1f} (max {100 * raw_seam.max():.1f})")
    assert p_seam <= 2.0 * p_inside
    assert p_seam <= 1.3 * p_near
    assert p_raw >= 3.0 * np.percentile(raw_inside, 99)     # what the warp removes
    bpy.ops.wm.read_homefile(use_empty=True)
