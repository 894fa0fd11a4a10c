"""Skeleton and Motion containers: validation, lookup, slicing, comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.motion import Motion, Skeleton, read_bvh

ROT = ("Zrotation", "Xrotation", "Yrotation")


def test_skeleton_validates_its_tree() -> None:
    with pytest.raises(ValueError, match="parent must come before"):
        Skeleton(["a", "b", "c"], np.array([-1, 2, 0]), np.zeros((3, 3)), [ROT] * 3)
    with pytest.raises(ValueError, match="unique"):
        Skeleton(["a", "a"], np.array([-1, 0]), np.zeros((2, 3)), [ROT] * 2)
    with pytest.raises(ValueError, match="unknown channels"):
        Skeleton(["a"], np.array([-1]), np.zeros((1, 3)), [("Wrotation",)])


def test_lookup_orders_and_comparison(shared_mocap: Path) -> None:
    snu = read_bvh(shared_mocap / "snu_basketball/motion/s_003_1_1.bvh").skeleton
    other_take = read_bvh(shared_mocap / "snu_basketball/motion/s_004_1_2.bvh").skeleton
    cmu = read_bvh(shared_mocap / "cmu_mb2/06_01.bvh").skeleton
    assert snu.index("LeftUpLeg") == snu.find("leftupleg")
    assert snu.find("NoSuchJoint") is None
    with pytest.raises(KeyError, match="NoSuchJoint"):
        snu.index("NoSuchJoint")
    assert snu.rotation_order(0) == "ZXY" and snu.position_axes(0) == "XYZ"
    assert cmu.rotation_order(5) == "ZYX" and not cmu.has_position_channels(5)
    assert snu.children(0) == [1, 14, 18]          # spine, left leg, right leg
    assert snu == snu.copy() and snu != cmu
    assert snu == other_take                        # every SNU take has the same skeleton
    moved = snu.copy()
    moved.offsets[3] += 1e-6
    assert moved != snu and moved.matches(snu, atol=1e-5) and moved.same_structure(snu)


def test_motion_slice_is_inclusive(shared_mocap: Path) -> None:
    motion = read_bvh(shared_mocap / "snu_cmu69_retarget/motion/69_01_1.bvh")
    part = motion.slice(10, 19)
    assert part.num_frames == 10
    assert np.array_equal(part.rotations, motion.rotations[10:20])
    assert part.duration == pytest.approx(9 / 30)
    with pytest.raises(IndexError):
        motion.slice(5, motion.num_frames)
    with pytest.raises(ValueError, match="fps"):
        Motion(motion.skeleton, motion.root_positions, motion.rotations, 0.0)
