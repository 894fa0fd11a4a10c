"""Thesis 2.1 pose algebra (difference, addition, scaling, Warp, Stitch) and resampling."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.motion import read_bvh
from motion_grammar_addon.motion.algebra import (add_displacement, cosine_window,
                                                 pose_difference, scale_displacement,
                                                 stitch, warp)
from motion_grammar_addon.motion.bvh import drop_converter_tpose
from motion_grammar_addon.motion.facing import heading_angles
from motion_grammar_addon.motion.fk import forward_kinematics
from motion_grammar_addon.motion.resample import resample
from motion_grammar_addon.motion.rotations import quat_angle, quat_inv, quat_mul
from motion_grammar_addon.motion.units import to_court_frame


def same_rotations(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.all(np.abs(np.sum(a * b, axis=-1)) > 1 - tol))


@pytest.fixture(scope="module")
def walk(shared_mocap: Path):
    return to_court_frame(read_bvh(shared_mocap / "cmu16_30fps_cm/16_15_1.bvh"), "cm")


def test_difference_then_addition_gives_back_the_pose(walk) -> None:
    a, b = walk.slice(10, 10), walk.slice(40, 40)
    v = pose_difference(a, b, 0, 0)
    rebuilt = add_displacement(b, v)
    assert np.allclose(rebuilt.root_positions, a.root_positions)
    assert same_rotations(rebuilt.rotations, a.rotations)
    # per-frame difference of two motions
    m1, m2 = walk.slice(0, 19), walk.slice(20, 39)
    d = pose_difference(m1, m2)
    assert d.rotations.shape == (20, walk.skeleton.num_joints, 4)
    assert same_rotations(add_displacement(m2, d).rotations, m1.rotations)


def test_scaling_uses_the_quaternion_exponential(walk) -> None:
    v = pose_difference(walk.slice(0, 0), walk.slice(30, 30), 0, 0)
    zero = scale_displacement(v, 0.0)
    assert np.allclose(zero.translation, 0)
    assert same_rotations(zero.rotations, np.array([1.0, 0, 0, 0]))
    half = scale_displacement(v, 0.5)
    assert np.allclose(quat_angle(half.rotations), quat_angle(v.rotations) / 2)
    twice = half + half
    assert np.allclose(twice.translation, v.translation)
    assert same_rotations(twice.rotations, v.rotations)


def test_cosine_window() -> None:
    w = cosine_window(21, 10, 5)
    assert w[10] == 1.0 and w[4] == 0.0 and w[16] == 0.0 and w[15] == pytest.approx(0.0)
    assert w[12] == pytest.approx(np.cos(np.pi / 2 * 2 / 5))
    assert np.allclose(w, w[::-1])


def test_warp_hits_the_target_and_fades_out(walk) -> None:
    target = walk.slice(80, 80)
    s, delta = 30, 10
    warped = warp(walk, target, s, delta)
    assert np.allclose(warped.root_positions[s], target.root_positions[0])
    assert same_rotations(warped.rotations[s], target.rotations[0])
    far = np.r_[0:s - delta, s + delta + 1:walk.num_frames]
    assert np.allclose(warped.root_positions[far], walk.root_positions[far])
    assert same_rotations(warped.rotations[far], walk.rotations[far])
    # in between, part of the way: half the displacement angle at w = cos(pi/3) = 0.5
    t = s + int(round(delta * 2 / 3))
    w = np.cos(np.pi / 2 * (t - s) / delta)
    d_full = quat_angle(quat_mul(quat_inv(walk.rotations[s]), target.rotations[0]))
    d_t = quat_angle(quat_mul(quat_inv(walk.rotations[t]), warped.rotations[t]))
    assert np.allclose(d_t, w * d_full, atol=1e-9)


def test_stitch_is_continuous(walk) -> None:
    a, b = walk.slice(0, 40), walk.slice(60, 110)
    stitched = stitch(a, b)
    assert stitched.num_frames == a.num_frames + b.num_frames - 1
    assert np.array_equal(stitched.rotations[:41], a.rotations)
    pos = forward_kinematics(stitched)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1)       # (F-1, J) per-frame joint travel
    original = np.linalg.norm(np.diff(forward_kinematics(walk), axis=0), axis=-1)
    assert step.max() < 1.5 * original.max()                   # no pop at the seam
    heading = np.unwrap(heading_angles(stitched.skeleton, pos))
    assert np.abs(np.diff(heading)).max() < np.radians(10)
    # without alignment the root would jump by the distance walked between frames 40 and 60
    unaligned = stitch(a, b, align=False)
    assert np.allclose(unaligned.root_positions[40], a.root_positions[-1])


def test_resample_120_to_30_and_back(shared_mocap: Path) -> None:
    motion = drop_converter_tpose(read_bvh(shared_mocap / "cmu_mb2/07_01.bvh"))
    down = resample(motion, 30)
    assert down.fps == 30 and down.num_frames == (motion.num_frames - 1) // 4 + 1
    assert np.array_equal(down.rotations, motion.rotations[::4])
    assert np.array_equal(down.root_positions, motion.root_positions[::4])
    up = resample(down, 120)
    assert up.fps == 120 and up.num_frames == (down.num_frames - 1) * 4 + 1
    assert same_rotations(up.rotations[::4], down.rotations)
    # interpolated frames lie between their neighbours, close to the real 120 fps capture
    pos_up = forward_kinematics(up)
    pos_real = forward_kinematics(motion)[: up.num_frames]
    assert np.median(np.linalg.norm(pos_up - pos_real, axis=-1)) < 0.5   # file units (CMU)
    mid = up.rotations[2]
    half = quat_angle(quat_mul(quat_inv(down.rotations[0]), mid))
    full = quat_angle(quat_mul(quat_inv(down.rotations[0]), down.rotations[1]))
    assert np.allclose(half, full / 2, atol=1e-9)


def test_resample_keeps_joint_translations() -> None:
    from motion_grammar_addon.motion import Motion, Skeleton
    sk = Skeleton(["r", "c"], np.array([-1, 0]), np.zeros((2, 3)),
                  [("Xposition", "Yposition", "Zposition"), ("Xposition", "Yposition",
                                                              "Zposition")])
    jt = np.zeros((3, 2, 3))
    jt[:, 1, 0] = [0, 2, 4]
    m = Motion(sk, np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 2, 1)), 10, jt)
    up = resample(m, 20)
    assert up.num_frames == 5
    assert np.allclose(up.joint_translations[:, 1, 0], [0, 1, 2, 3, 4])
