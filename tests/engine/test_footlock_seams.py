"""Foot lock at clip seams (issue 6: "feet do not slide at seams by more than in the source
capture"), on plans the synthesiser makes for the shipped plays with the shipped library."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.scene import player_motions
from motion_grammar_addon.scene.footlock import _stitched_height
from motion_grammar_addon.scene.kinematics import forward_positions
from motion_grammar_addon.scene.metrics import foot_joints, skating_frames

from scene_support import REPO

RADIUS = 8  # the seam window of the measure (as bench/bench_seams.py)
PLAYS = ("pass_and_shoot", "give_and_go", "screen")


@pytest.fixture(scope="module")
def plans(sample_library):
    from motion_grammar_addon.synthesis import synthesize
    folder = REPO / "motion_grammar_addon" / "data" / "plays"
    return [synthesize(folder / f"{name}.json", sample_library, seed=0, time_limit=3.0,
                       chains=2).plan for name in PLAYS]


def _seam_skate(plans, library, locked: bool) -> float:
    sk = library.skeleton
    parts = []
    for plan in plans:
        for m in player_motions(plan, library, lock_feet_at_seams=locked).values():
            mask = skating_frames(forward_positions(sk, m.root_positions, m.rotations), sk)
            parts += [mask[max(0, s - 1 - RADIUS):min(mask.size, s + RADIUS)] for s in m.seams]
    return float(np.concatenate(parts).mean())


def _source_skate(plans, library) -> float:
    sk = library.skeleton
    parts = []
    for plan in plans:
        for m in player_motions(plan, library).values():
            ids = [i.clip_index for i in m.instances]
            for a, b in zip(ids[:-1], ids[1:]):
                for clip, part in ((a, slice(-RADIUS - 1, None)), (b, slice(0, RADIUS + 1))):
                    rows = library.rows(clip)
                    pos = forward_positions(sk, library.root_positions[rows].astype(float),
                                            library.rotations[rows].astype(float))
                    parts.append(skating_frames(pos, sk)[part])
    return float(np.concatenate(parts).mean())


def test_seam_skate_near_the_source_capture(plans, sample_library):
    locked = _seam_skate(plans, sample_library, True)
    free = _seam_skate(plans, sample_library, False)
    source = _source_skate(plans, sample_library)
    print(f"seam foot skate: locked {locked:.3f}, unlocked {free:.3f}, source {source:.3f}")
    assert locked < free
    # over all seven plays (bench_seams.py) locked <= source; three short runs get a margin
    assert locked <= source + 0.03


def test_locked_feet_move_as_the_capture_moves_them(plans, sample_library):
    """The lock takes out the stitch's drift, not the capture's own pivots and slides."""
    sk = sample_library.skeleton
    feet = foot_joints(sk)
    err = {True: [], False: []}
    for plan in plans:
        for locked in (True, False):
            for m in player_motions(plan, sample_library, lock_feet_at_seams=locked).values():
                pos = forward_positions(sk, m.root_positions, m.rotations)[:, feet]
                raw = m.raw_positions[:, feet]
                for s in m.seams:
                    t = np.array([f for f in range(max(0, s - RADIUS - 1), min(len(pos) - 1, s + RADIUS))
                                  if f != s - 1])           # the seam step itself is the cut
                    low = (raw[t, :, 2] < 0.05) & (raw[t + 1, :, 2] < 0.05)
                    d = (pos[t + 1, :, :2] - pos[t, :, :2]) - (raw[t + 1, :, :2] - raw[t, :, :2])
                    err[locked].append(np.linalg.norm(d, axis=-1)[low])
    locked, free = (float(np.concatenate(err[k]).mean()) for k in (True, False))
    print(f"planted-foot step error against the capture: locked {locked:.4f}, free {free:.4f}")
    assert locked < free


def test_stitched_height_splits_the_seam_jump_and_fades_out():
    z = np.r_[np.full(20, 0.10), np.full(20, 0.30)]      # a 20 cm jump at frame 20
    out = _stitched_height(z, [20], 10)
    steps = np.abs(np.diff(out))
    assert steps.max() < 0.05                             # no pop left at the seam
    assert out[19] == pytest.approx(0.20) and out[20] == pytest.approx(0.20)
    assert np.allclose(out[:10], z[:10]) and np.allclose(out[30:], z[30:])  # untouched outside
