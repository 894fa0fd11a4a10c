"""Forward kinematics, court-frame conversion and hip heading on real capture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.motion import read_bvh
from motion_grammar_addon.motion.bvh import drop_converter_tpose
from motion_grammar_addon.motion.facing import (heading_angles, hip_joints,
                                                root_ground_positions, wrap_angle)
from motion_grammar_addon.motion.fk import end_site_positions, forward_kinematics
from motion_grammar_addon.motion.units import (UNIT_SCALE, Y_UP_TO_Z_UP, from_court_frame,
                                               guess_unit, to_court_frame)

TAKES = [  # (file, unit)
    ("snu_basketball/motion/s_003_1_1.bvh", "cm"),
    ("snu_cmu69_retarget/motion/69_01_1.bvh", "cm"),
    ("cmu_mb2/07_01.bvh", "cmu"),
    ("cmu16_30fps_cm/16_15_1.bvh", "cm"),
]
WALKS = [("snu_cmu69_retarget/motion/69_01_1.bvh", "cm"), ("cmu_mb2/07_01.bvh", "cmu"),
         ("cmu_mb2/02_01.bvh", "cmu"), ("cmu16_30fps_cm/16_15_1.bvh", "cm"),
         ("cmu16_30fps_cm/16_21_1.bvh", "cm")]


def court(shared_mocap: Path, rel: str, unit: str):
    return to_court_frame(drop_converter_tpose(read_bvh(shared_mocap / rel)), unit)


def test_unit_table_matches_the_readme() -> None:
    assert UNIT_SCALE["cm"] == 0.01 and UNIT_SCALE["cmu"] == 0.05644 and UNIT_SCALE["m"] == 1.0
    assert np.allclose(Y_UP_TO_Z_UP @ [1, 2, 3], [1, -3, 2])


@pytest.mark.parametrize("rel,unit", TAKES)
def test_unit_guess(shared_mocap: Path, rel: str, unit: str) -> None:
    assert guess_unit(read_bvh(shared_mocap / rel).skeleton) == unit


@pytest.mark.parametrize("rel,unit", TAKES)
def test_court_frame_is_a_rigid_change_of_axes(shared_mocap: Path, rel: str, unit: str) -> None:
    raw = read_bvh(shared_mocap / rel)
    converted = to_court_frame(raw, unit)
    expected = forward_kinematics(raw) @ Y_UP_TO_Z_UP.T * UNIT_SCALE[unit]
    assert np.allclose(forward_kinematics(converted), expected, atol=1e-9)
    ends_raw = end_site_positions(raw)
    ends = end_site_positions(converted)
    for j in ends_raw:
        assert np.allclose(ends[j], ends_raw[j] @ Y_UP_TO_Z_UP.T * UNIT_SCALE[unit])
    back = from_court_frame(converted, unit)
    assert np.allclose(forward_kinematics(back), forward_kinematics(raw), atol=1e-9)


def test_snu_bone_lengths_are_preserved(shared_mocap: Path) -> None:
    motion = court(shared_mocap, "snu_basketball/motion/s_003_1_1.bvh", "cm")
    pos = forward_kinematics(motion)
    sk = motion.skeleton
    for j in range(1, sk.num_joints):
        lengths = np.linalg.norm(pos[:, j] - pos[:, sk.parents[j]], axis=-1)
        assert np.allclose(lengths, np.linalg.norm(sk.offsets[j]), atol=1e-9), sk.names[j]


@pytest.mark.parametrize("rel,unit", TAKES)
def test_feet_touch_the_floor_and_the_body_is_upright(shared_mocap: Path, rel: str,
                                                      unit: str) -> None:
    motion = court(shared_mocap, rel, unit)
    pos = forward_kinematics(motion)
    names = motion.skeleton.names
    feet = [j for j, n in enumerate(names) if "foot" in n.lower() or "toe" in n.lower()]
    head = names.index("Head")
    assert len(feet) >= 4
    lowest = pos[:, feet, 2].min()
    assert -0.06 <= lowest <= 0.15, lowest
    # the lowest foot in most frames is close to the ground (standing/walking, not floating)
    per_frame = pos[:, feet, 2].min(axis=1)
    assert np.median(per_frame) < 0.2
    assert np.median(pos[:, head, 2] - pos[:, 0, 2]) > 0.35     # head well above the hips
    assert 1.3 < np.median(pos[:, head, 2]) < 1.9


@pytest.mark.parametrize("rel,unit", WALKS)
def test_heading_follows_the_walking_direction(shared_mocap: Path, rel: str, unit: str) -> None:
    motion = court(shared_mocap, rel, unit)
    pos = forward_kinematics(motion)
    heading = heading_angles(motion.skeleton, pos)
    ground = root_ground_positions(pos)
    step = max(1, int(round(motion.fps / 3)))            # a third of a second
    travel = ground[step:] - ground[:-step]
    speed = np.linalg.norm(travel, axis=1) * motion.fps / step
    moving = speed > 0.5
    assert moving.mean() > 0.5
    direction = np.arctan2(travel[:, 1], travel[:, 0])
    # compare with the heading at the middle of each interval
    mid = heading[step // 2: step // 2 + len(direction)]
    error = np.abs(wrap_angle(mid - direction))[moving]
    assert np.degrees(np.median(error)) < 10, np.degrees(np.median(error))
    assert np.degrees(np.percentile(error, 90)) < 30


@pytest.mark.parametrize("take,turn", [("16_17_1", 90), ("16_18_1", 90), ("16_19_1", -90),
                                       ("16_20_1", -90)])
def test_turn_takes_turn_the_right_way(shared_mocap: Path, take: str, turn: float) -> None:
    """CMU describes these as 90-degree left/right turns; left is counter-clockwise."""
    motion = court(shared_mocap, f"cmu16_30fps_cm/{take}.bvh", "cm")
    heading = np.unwrap(heading_angles(motion.skeleton, forward_kinematics(motion)))
    change = np.degrees(heading[-5:].mean() - heading[:5].mean())
    assert abs(change - turn) < 20, change


def test_hips_found_by_name_skipping_zero_offset_hip_joints(shared_mocap: Path) -> None:
    cmu = court(shared_mocap, "cmu_mb2/07_01.bvh", "cmu")
    left, right = hip_joints(cmu.skeleton, forward_kinematics(cmu)[0])
    assert (cmu.skeleton.names[left], cmu.skeleton.names[right]) == ("LeftUpLeg", "RightUpLeg")


def test_hips_missing_is_explained() -> None:
    from motion_grammar_addon.motion import Skeleton
    sk = Skeleton(["root", "a"], np.array([-1, 0]), np.zeros((2, 3)), [(), ()])
    with pytest.raises(ValueError, match="LeftUpLeg"):
        heading_angles(sk, np.zeros((1, 2, 3)))


@pytest.mark.parametrize("take,expected", [("06_06", 180), ("06_08", 90), ("06_09", 90)])
def test_heading_is_the_body_not_the_travel(shared_mocap: Path, take: str,
                                            expected: float) -> None:
    """CMU 06_06 dribbles backward (heading opposite to travel), 06_08/06_09 sideways."""
    motion = court(shared_mocap, f"cmu_mb2/{take}.bvh", "cmu")
    pos = forward_kinematics(motion)
    heading = heading_angles(motion.skeleton, pos)
    ground = root_ground_positions(pos)
    step = int(motion.fps / 3)
    travel = ground[step:] - ground[:-step]
    moving = np.linalg.norm(travel, axis=1) * motion.fps / step > 0.4
    direction = np.arctan2(travel[:, 1], travel[:, 0])
    error = np.abs(wrap_angle(heading[step // 2: step // 2 + len(direction)] - direction))
    assert abs(np.degrees(np.median(error[moving])) - expected) < 30


@pytest.mark.parametrize("rel", ["snu_basketball/motion/s_003_1_1.bvh", "cmu_mb2/06_01.bvh"])
def test_fk_of_chosen_joints_equals_those_columns_of_full_fk(shared_mocap: Path, rel: str):
    motion = read_bvh(shared_mocap / rel)
    full = forward_kinematics(motion)
    left, right = hip_joints(motion.skeleton)
    chosen = [right, 0, left, motion.skeleton.num_joints - 1]
    part = forward_kinematics(motion, joints=chosen)
    assert part.shape == (motion.num_frames, len(chosen), 3)
    assert np.array_equal(part, full[:, chosen])
    with pytest.raises(IndexError):
        forward_kinematics(motion, joints=[motion.skeleton.num_joints])
