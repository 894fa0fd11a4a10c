"""Write then read gives the same motion (to 1e-6), on real files and random rigs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings, strategies as st

from motion_grammar_addon.motion import Motion, Skeleton, read_bvh, write_bvh
from motion_grammar_addon.motion.bvh import format_bvh, parse_bvh
from motion_grammar_addon.motion.fk import forward_kinematics
from motion_grammar_addon.motion.rotations import euler_to_quat, quat_normalize

ROT = ("Xrotation", "Yrotation", "Zrotation")
POS = ("Xposition", "Yposition", "Zposition")


def assert_same_motion(a: Motion, b: Motion, tol: float = 1e-6) -> None:
    assert a.skeleton.names == b.skeleton.names
    assert np.array_equal(a.skeleton.parents, b.skeleton.parents)
    assert a.skeleton.channels == b.skeleton.channels
    assert np.allclose(a.skeleton.offsets, b.skeleton.offsets, atol=tol)
    assert a.skeleton.end_sites.keys() == b.skeleton.end_sites.keys()
    for j in a.skeleton.end_sites:
        assert np.allclose(a.skeleton.end_sites[j], b.skeleton.end_sites[j], atol=tol)
    assert a.num_frames == b.num_frames
    assert abs(a.fps - b.fps) < 1e-6 * a.fps
    assert np.allclose(a.root_positions, b.root_positions, atol=tol)
    # q and -q are the same rotation
    dist = np.minimum(np.linalg.norm(a.rotations - b.rotations, axis=-1),
                      np.linalg.norm(a.rotations + b.rotations, axis=-1))
    assert np.all(dist < tol), float(dist.max())
    assert np.allclose(a.local_translations(), b.local_translations(), atol=tol)


def test_real_files_round_trip(shared_mocap: Path, tmp_path: Path) -> None:
    for rel in ("snu_basketball/motion/s_003_1_1.bvh", "cmu_mb2/06_14.bvh",
                "cmu16_30fps_cm/16_15_1.bvh", "snu_cmu69_retarget/motion/69_01_1.bvh"):
        original = read_bvh(shared_mocap / rel)
        out = tmp_path / Path(rel).name
        write_bvh(original, out)
        again = read_bvh(out)
        assert_same_motion(original, again)
        # and the world poses agree, which is what users see
        assert np.allclose(forward_kinematics(original), forward_kinematics(again), atol=1e-5)


def _depth_first_parents(rng: np.random.Generator, num_joints: int) -> list[int]:
    """A random tree whose joints are numbered depth-first, as in any BVH file."""
    parents = [-1]
    path = [0]                                   # the chain from the root to the last joint
    for j in range(1, num_joints):
        path = path[: int(rng.integers(1, len(path) + 1))]   # go back up some levels
        parents.append(path[-1])
        path.append(j)
    return parents


@st.composite
def random_motions(draw) -> Motion:
    num_joints = draw(st.integers(1, 12))
    frames = draw(st.integers(0, 6))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    parents = _depth_first_parents(rng, num_joints)
    channels = []
    for j in range(num_joints):
        rot = tuple(rng.permutation(ROT))
        has_pos = j == 0 or draw(st.booleans()) and rng.random() < 0.3
        chans = (tuple(rng.permutation(POS)) + rot) if has_pos else rot
        if j > 0 and rng.random() < 0.1:
            chans = ()                                           # a joint with no channels
        channels.append(chans)
    offsets = rng.normal(scale=20.0, size=(num_joints, 3))
    offsets[rng.random(num_joints) < 0.2] = 0.0                   # zero offsets
    end_sites = {j: rng.normal(size=3) for j in range(num_joints) if rng.random() < 0.4}
    names = [f"joint_{j}" for j in range(num_joints)]
    sk = Skeleton(names, np.array(parents), offsets, channels, end_sites)
    fps = draw(st.sampled_from([24.0, 30.0, 60.0, 120.0]))
    rotations = quat_normalize(rng.normal(size=(frames, num_joints, 4)))
    rotations[:, [j for j in range(num_joints) if not channels[j]]] = (1.0, 0.0, 0.0, 0.0)
    root = rng.uniform(-500, 500, size=(frames, 3))
    moving = [j for j in range(1, num_joints) if sk.has_position_channels(j)]
    jt = None
    if moving:
        jt = np.broadcast_to(offsets, (frames, num_joints, 3)).copy()
        jt[:, moving] = rng.uniform(-50, 50, size=(frames, len(moving), 3))
        jt[:, 0] = root
    return Motion(sk, root, rotations, fps, jt)


@settings(max_examples=50, deadline=None)
@given(random_motions())
def test_random_rigs_round_trip(motion: Motion) -> None:
    again = parse_bvh(format_bvh(motion).encode(), "random.bvh")
    assert_same_motion(motion, again)


def test_gimbal_lock_angles_round_trip() -> None:
    """Rotations at +-90 deg about the middle axis survive the Euler round trip."""
    sk = Skeleton(["root", "child"], np.array([-1, 0]), np.array([[0, 0, 0], [0, 1, 0]]),
                  [POS + ("Zrotation", "Xrotation", "Yrotation"),
                   ("Zrotation", "Yrotation", "Xrotation")])
    angles = np.array([[10, 90, 30], [-40, -90, 5], [0, 90, 0], [179, 89.99999, -179]])
    rot = np.stack([euler_to_quat(angles, "ZXY"), euler_to_quat(angles, "ZYX")], axis=1)
    motion = Motion(sk, np.zeros((4, 3)), rot, 30.0)
    assert_same_motion(motion, parse_bvh(format_bvh(motion).encode(), "gimbal.bvh"))


def test_writer_orders_joints_depth_first() -> None:
    """A skeleton built in another parent-first order is written as valid BVH."""
    sk = Skeleton(["root", "a", "b", "a_child"], np.array([-1, 0, 0, 1]),
                  np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]),
                  [POS + ROT, ROT, ROT, ROT], {3: np.array([0, 0, 2])})
    rng = np.random.default_rng(0)
    motion = Motion(sk, rng.normal(size=(3, 3)), quat_normalize(rng.normal(size=(3, 4, 4))), 30)
    again = parse_bvh(format_bvh(motion).encode(), "order.bvh")
    assert again.skeleton.names == ["root", "a", "a_child", "b"]
    perm = [again.skeleton.index(n) for n in sk.names]
    assert np.allclose(forward_kinematics(again)[:, perm], forward_kinematics(motion))
    assert 2 in again.skeleton.end_sites
