"""BVH reader: every shared mocap file, the README's quirks, and malformed input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.errors import BVHError
from motion_grammar_addon.motion import read_bvh
from motion_grammar_addon.motion.bvh import (drop_converter_tpose, has_converter_tpose,
                                             parse_bvh)
from motion_grammar_addon.motion.fk import forward_kinematics
from motion_grammar_addon.motion.rotations import euler_to_quat, quat_to_matrix

FOLDERS = {  # folder -> (joints, channels, fps)
    "snu_basketball/motion": (22, 69, 30.0),
    "snu_cmu69_retarget/motion": (22, 69, 30.0),
    "cmu_mb2": (31, 96, 120.0),
    "cmu16_30fps_cm": (31, 96, 30.0),
}

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0
4 5 6 90 0 0 0 45 0
"""


def _frame_count_from_header(path: Path) -> int:
    for line in path.read_text(errors="replace").splitlines():
        if line.strip().lower().startswith("frames:"):
            return int(line.split(":")[1])
    raise AssertionError("no Frames line")


@pytest.mark.parametrize("folder", sorted(FOLDERS))
def test_reads_every_shared_file(shared_mocap: Path, folder: str) -> None:
    joints, channels, fps = FOLDERS[folder]
    files = sorted((shared_mocap / folder).glob("*.bvh"))
    assert files, f"no BVH files in {folder}"
    for path in files:
        motion = read_bvh(path)
        assert motion.skeleton.num_joints == joints, path
        assert motion.skeleton.num_channels == channels, path
        assert motion.fps == fps, path
        assert motion.num_frames == _frame_count_from_header(path), path
        norms = np.linalg.norm(motion.rotations, axis=-1)
        assert np.allclose(norms, 1.0), path


def test_values_match_the_file_text(shared_mocap: Path) -> None:
    """Frame 5 of an SNU take, decoded by hand from its text, equals the reader's output."""
    path = shared_mocap / "snu_basketball/motion/s_003_1_1.bvh"
    lines = path.read_text().splitlines()
    first = next(i for i, l in enumerate(lines) if l.startswith("Frame Time")) + 1
    row = np.array(lines[first + 5].split(), dtype=float)
    motion = read_bvh(path)
    assert np.allclose(motion.root_positions[5], row[:3])
    # joint 0 rotation is columns 3..5 (ZXY), joint 1 (Spine) columns 6..8
    for j, cols in ((0, slice(3, 6)), (1, slice(6, 9))):
        expected = quat_to_matrix(euler_to_quat(row[cols], "ZXY"))
        assert np.allclose(quat_to_matrix(motion.rotations[5, j]), expected)


def test_quirks_crlf_tabs_exponents_short_frame_time() -> None:
    text = SMALL.replace("Frames: 2", "Frames:\t2").replace("Frame Time: 0.0333333",
                                                          "Frame Time:\t.0083333")
    text = text.replace("OFFSET 0 10 0", "OFFSET 0 1.0e+001 0")
    text = text.replace("Yrotation\n  JOINT", "Yrotation   \n  JOINT")
    text = text.replace("\n", "\r\n")
    motion = parse_bvh(text.encode(), "quirks.bvh")
    assert motion.fps == 120.0
    assert np.allclose(motion.skeleton.offsets[1], [0, 10, 0])
    assert motion.skeleton.channels[0][-1] == "Yrotation"
    assert np.allclose(motion.root_positions, [[1, 2, 3], [4, 5, 6]])
    assert motion.skeleton.end_sites == {1: pytest.approx(np.array([0, 5, 0]))}
    # 90 deg about Z maps the spine offset (0, 10) to (-10, 0) in the parent frame.
    pos = forward_kinematics(motion)
    assert np.allclose(pos[1, 1], [4 - 10, 5, 6])


def test_brace_on_joint_line_and_tabs_everywhere() -> None:
    text = ("HIERARCHY\nROOT Hips {\n\tOFFSET\t0\t0\t0\n\tCHANNELS\t3\tXposition\tYposition"
            "\tZposition\n\tEnd Site {\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 1\n"
            "Frame Time: 0.04\n7\t8\t9\n")
    motion = parse_bvh(text.encode(), "t.bvh")
    assert motion.fps == 25.0
    assert np.allclose(motion.root_positions, [[7, 8, 9]])
    assert np.allclose(motion.rotations[0, 0], [1, 0, 0, 0])


def test_position_channels_on_every_joint() -> None:
    text = SMALL.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                         "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    text = text.replace("1 2 3 0 0 0 0 0 0\n4 5 6 90 0 0 0 45 0",
                        "1 2 3 0 0 0 0 3 0 0 0 0\n4 5 6 0 0 0 1 7 0 0 0 0")
    motion = parse_bvh(text.encode(), "pos.bvh")
    assert motion.joint_translations is not None
    assert np.allclose(motion.joint_translations[:, 1], [[0, 3, 0], [1, 7, 0]])
    pos = forward_kinematics(motion)
    assert np.allclose(pos[:, 1], [[1, 5, 3], [5, 12, 6]])


def test_joints_with_fewer_channels() -> None:
    """CHANNELS 0 and a single rotation channel are legal BVH."""
    text = SMALL.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 1 Yrotation")
    text = text.replace("0 0 0 0 0 0\n4 5 6 90 0 0 0 45 0", "0 0 0 30\n4 5 6 90 0 0 45")
    motion = parse_bvh(text.encode(), "few.bvh")
    assert motion.skeleton.rotation_order(1) == "Y"
    assert np.allclose(quat_to_matrix(motion.rotations[:, 1]),
                       quat_to_matrix(euler_to_quat(np.array([[30.0], [45.0]]), "Y")))
    none = SMALL.replace("    CHANNELS 3 Zrotation Xrotation Yrotation\n", "    CHANNELS 0\n")
    none = none.replace("0 0 0 0 0 0\n4 5 6 90 0 0 0 45 0", "0 0 0\n4 5 6 90 0 0")
    motion = parse_bvh(none.encode(), "none.bvh")
    assert motion.skeleton.channels[1] == ()
    assert np.allclose(motion.rotations[:, 1], [1, 0, 0, 0])
    assert motion.skeleton.num_channels == 6


def _big_rig(num_joints: int, frames: int, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    """A BVH chain-and-branch rig of ``num_joints`` joints and its motion values."""
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation"]
    depth = 1
    for j in range(1, num_joints):
        lines += [f"JOINT j{j}", "{", f"OFFSET {rng.normal():.6f} 1.5 0",
                  "CHANNELS 3 Xrotation Zrotation Yrotation"]
        depth += 1
        if j % 7 == 0:                # close a branch now and then
            lines += ["End Site", "{", "OFFSET 0 1 0", "}", "}"]
            depth -= 1
    lines += ["}"] * depth
    values = rng.uniform(-90, 90, size=(frames, 6 + 3 * (num_joints - 1)))
    body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in values)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333", body]
    return "\n".join(lines) + "\n", values


def test_rig_with_over_100_joints() -> None:
    rng = np.random.default_rng(3)
    text, values = _big_rig(130, 12, rng)
    motion = parse_bvh(text.encode(), "big.bvh")
    assert motion.skeleton.num_joints == 130
    assert np.allclose(motion.root_positions, values[:, :3])
    assert motion.skeleton.rotation_order(0) == "YXZ"
    assert motion.skeleton.rotation_order(129) == "XZY"
    expected = quat_to_matrix(euler_to_quat(values[:, -3:], "XZY"))
    assert np.allclose(quat_to_matrix(motion.rotations[:, 129]), expected)


def test_converter_tpose_of_cmu_mb2_is_exposed(shared_mocap: Path) -> None:
    motion = read_bvh(shared_mocap / "cmu_mb2/06_01.bvh")
    assert has_converter_tpose(motion)
    trimmed = drop_converter_tpose(motion)
    assert trimmed.num_frames == motion.num_frames - 1
    assert np.array_equal(trimmed.rotations[0], motion.rotations[1])
    assert not has_converter_tpose(read_bvh(shared_mocap / "cmu16_30fps_cm/16_15_1.bvh"))
    assert not has_converter_tpose(read_bvh(shared_mocap
                                            / "snu_basketball/motion/s_003_1_1.bvh"))


# Malformed input: (description, transformed text, expected line, words in the message)
def _lines(text: str) -> list[str]:
    return text.split("\n")


MALFORMED = [
    ("truncated motion", SMALL.rsplit("\n", 2)[0] + "\n", 19, "truncated"),
    ("too few values", SMALL.replace("4 5 6 90 0 0 0 45 0", "4 5 6 90 0 0 0 45"), 20,
     "expected 9 values"),
    ("too many values", SMALL.replace("1 2 3 0 0 0 0 0 0", "1 2 3 0 0 0 0 0 0 0"), 19,
     "expected 9 values"),
    ("text for a number", SMALL.replace("4 5 6 90", "4 5 six 90"), 20, "'six'"),
    ("nan", SMALL.replace("4 5 6 90", "4 5 nan 90"), 20, "not a finite"),
    ("infinity", SMALL.replace("1 2 3 0", "1 2 3 inf"), 19, "not a finite"),
    ("duplicate joint", SMALL.replace("JOINT Spine", "JOINT Hips"), 6, "duplicate joint"),
    ("missing hierarchy", SMALL.replace("HIERARCHY\n", ""), 1, "HIERARCHY"),
    ("zero frame time", SMALL.replace("0.0333333", "0"), 18, "positive"),
    ("negative frame time", SMALL.replace("0.0333333", "-0.1"), 18, "positive"),
    ("not a bvh", "This is a text file\nnothing here\n", 1, "not a BVH"),
    ("empty", "", 1, "not a BVH"),
    ("missing MOTION", SMALL.split("MOTION")[0], 15, "MOTION"),
    ("bad offset", SMALL.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), 8, "expected a number"),
    ("unknown channel", SMALL.replace("Zrotation Xrotation Yrotation\n    End",
                                      "Zrotation Wrotation Yrotation\n    End"), 9, "Wrotation"),
    ("missing brace", SMALL.replace("  }\n}\nMOTION", "  }\nMOTION"), 15, "not finished"),
    ("extra frame", SMALL + "1 1 1 1 1 1 1 1 1\n", 21, "more frame lines"),
    ("bad frame count", SMALL.replace("Frames: 2", "Frames: two"), 17, "integer frame count"),
    ("missing frame time", SMALL.replace("Frame Time: 0.0333333\n", ""), 18, "Frame Time"),
    ("second root", SMALL.replace("}\nMOTION", "}\nROOT Other\nMOTION"), 16, "second ROOT"),
    ("binary", "\x00\x01\x02HIERARCHY", 1, "not a BVH"),
]


@pytest.mark.parametrize("case,text,line,words", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_input_names_file_and_line(case: str, text: str, line: int, words: str,
                                             tmp_path: Path) -> None:
    path = tmp_path / "bad.bvh"
    path.write_bytes(text.encode())
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    err = info.value
    assert err.where == f"{path}:{line}", str(err)
    assert words.lower() in err.message.lower(), str(err)


def test_missing_file_is_a_bvh_error(tmp_path: Path) -> None:
    with pytest.raises(BVHError, match="cannot read"):
        read_bvh(tmp_path / "absent.bvh")


def test_crlf_error_line_numbers(tmp_path: Path) -> None:
    path = tmp_path / "crlf.bvh"
    path.write_bytes(SMALL.replace("4 5 6 90", "4 5 x 90").replace("\n", "\r\n").encode())
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    assert info.value.where.endswith(":20")


def test_plain_hierarchies_take_the_fast_path_with_the_same_skeleton(shared_mocap: Path) -> None:
    """Files written one statement per line skip the line-numbered token parser; the
    skeleton is the same, and any other layout still goes through it."""
    from motion_grammar_addon.motion import bvh

    def both(text: str):
        return bvh._fast_hierarchy(text), bvh._parse_hierarchy(bvh._Tokens(text, "t.bvh"))

    paths = [shared_mocap / f for f in ("snu_basketball/motion/s_003_1_1.bvh",
                                        "cmu_mb2/06_01.bvh", "cmu16_30fps_cm/16_11_1.bvh")]
    texts = [p.read_bytes().split(b"MOTION")[0].decode() for p in paths]
    texts.append(SMALL.split("MOTION")[0])
    for text in texts:
        fast, slow = both(text)
        assert fast is not None
        assert fast.names == slow.names and fast.channels == slow.channels
        assert fast.parents.tobytes() == slow.parents.tobytes()
        assert fast.offsets.tobytes() == slow.offsets.tobytes()
        assert {k: v.tobytes() for k, v in fast.end_sites.items()} == \
            {k: v.tobytes() for k, v in slow.end_sites.items()}
    head = SMALL.split("MOTION")[0]
    for unusual in (head.replace("ROOT Hips\n{", "ROOT Hips {"),              # still plain
                    head.replace("JOINT Spine", "JOINT Upper Spine"),         # two-word name
                    head.replace("  {\n    OFFSET 0 10 0", "  { OFFSET 0 10 0"),
                    head.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"),          # errors too
                    head.replace("JOINT Spine", "JOINT Hips")):
        fast = bvh._fast_hierarchy(unusual)
        if fast is not None:
            assert fast.names == bvh._parse_hierarchy(bvh._Tokens(unusual, "t.bvh")).names
    assert bvh._fast_hierarchy(head.replace("JOINT Spine", "JOINT Upper Spine")) is None
    assert bvh._fast_hierarchy(head.replace("OFFSET 0 10 0", "OFFSET 0 ten 0")) is None
    assert bvh._fast_hierarchy(head.replace("JOINT Spine", "JOINT Hips")) is None


def test_bvh_data_converts_only_the_frames_asked_for(shared_mocap: Path) -> None:
    from motion_grammar_addon.motion.bvh import read_bvh_data

    path = shared_mocap / "cmu_mb2/06_01.bvh"
    data = read_bvh_data(path)
    full = read_bvh(path)
    assert data.num_frames == full.num_frames and data.fps == full.fps == 120.0
    every4 = data.motion(slice(None, None, 4), fps=30.0)
    assert every4.fps == 30.0 and every4.num_frames == len(range(0, full.num_frames, 4))
    assert every4.rotations.tobytes() == full.rotations[::4].tobytes()
    assert every4.root_positions.tobytes() == full.root_positions[::4].tobytes()
    root, translations = data.positions(np.array([0, 3]))
    assert root.tobytes() == full.root_positions[[0, 3]].tobytes() and translations is None
