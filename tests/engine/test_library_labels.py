"""Label input for the action library: malformed .lab and CSV files name file:line, file-name
prefixes, terminal mapping, CSV-built libraries and the one-skeleton rule."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from motion_grammar_addon.errors import LabelError, LibraryError
from motion_grammar_addon.library import build_library
from motion_grammar_addon.library.labels import (label_from_file_name, parse_lab_blocks,
                                                 read_lab, read_labels_csv, read_prefix_labels)
from motion_grammar_addon.library.partners import match_partners
from motion_grammar_addon.library.terminals import terminal_for

BLOCK = """{{\r
\tfile:{file}\r
\tperson:{person}\r
\toppositePerson:{opposite}\r
\tstartFrame:{start}\r
\tendFrame:{end}\r
\ttype:{label}\r
\tinteractionFrame:{event}\r
}},\r
"""


def _block(**kw) -> str:
    values = dict(file="s_004_1_2.bvh", person=2, opposite=0, start=10, end=40, label="walk",
                  event=-1)
    values.update(kw)
    return BLOCK.format(**values)


def test_terminal_mapping() -> None:
    assert terminal_for("pass'") == "catch"
    assert terminal_for("screen'") == "push"
    assert terminal_for("mark") == "guard"
    assert terminal_for("shoot_near") == "layup"
    assert terminal_for("pickup") == "hold"
    assert terminal_for("pivot_l") == "pivot_left"
    assert terminal_for("fake_shoot") == terminal_for("fake_shot") == "fake_shot"
    assert terminal_for("layup") == "layup"             # terminal names are labels too
    assert terminal_for("kick") is None


def test_lab_blocks_parse_with_crlf_and_tabs(tmp_path: Path) -> None:
    lab = tmp_path / "s_004_1.lab"
    lab.write_bytes((_block() + _block(start=41, end=60, label="run")).encode())
    blocks = parse_lab_blocks(lab)
    assert [b.get("type") for b in blocks] == ["walk", "run"]
    assert blocks[1].line == 10 and blocks[1].integer("startFrame") == 41


@pytest.mark.parametrize("text, line, message", [
    (_block().replace("\tstartFrame:10", "\tstartFrame:ten"), 5, "'startFrame' must be an integer"),
    (_block().replace("},", ""), 1, "file ends inside a block"),
    (_block() + "\tfile:x.bvh\n", 10, "text outside a block"),
    (_block().replace("\ttype:walk", "\ttype walk"), 7, "expected 'key:value'"),
    (_block().replace("},", "{"), 9, "'{' inside a block"),
    (_block(start=50, end=40), 1, "before start frame"),
    (_block().replace("\tendFrame:40\r\n", ""), 1, "no 'endFrame'"),
])
def test_malformed_lab_names_file_and_line(tmp_path: Path, text: str, line: int,
                                           message: str) -> None:
    lab = tmp_path / "bad.lab"
    lab.write_text(text)
    (tmp_path / "s_004_1_2.bvh").write_text("")
    with pytest.raises(LabelError, match=message) as info:
        read_lab(lab, tmp_path)
    assert info.value.where == f"{lab}:{line}"


def test_lab_skips_missing_files_and_unlabelled_spans(tmp_path: Path) -> None:
    lab = tmp_path / "take.lab"
    lab.write_text(_block(file="absent.bvh") + _block(label=""))
    segments, skipped = read_lab(lab, tmp_path)
    assert segments == []
    assert len(skipped) == 2 and "absent.bvh" in skipped[0] and "unlabelled" in skipped[1]


def test_partners_follow_opposite_person_and_event_order(tmp_path: Path) -> None:
    for player in (1, 2, 3):
        (tmp_path / f"s_1_1_{player}.bvh").write_text("")
    lab = tmp_path / "s_1_1.lab"
    lab.write_text(
        _block(file="s_1_1_1.bvh", person=1, opposite=2, start=100, end=130, label="pass", event=110)
        # player 3 also "catches" at the same time, but the pass names player 2
        + _block(file="s_1_1_3.bvh", person=3, start=100, end=130, label="pass'", event=118)
        # a catch of player 2 before the release cannot be this pass's catch
        + _block(file="s_1_1_2.bvh", person=2, start=95, end=112, label="pass'", event=105)
        + _block(file="s_1_1_2.bvh", person=2, start=105, end=135, label="pass'", event=121))
    segments, _ = read_lab(lab, tmp_path)
    partners = match_partners(segments)
    assert partners == {0: 3, 3: 0}


CSV_HEADER = "file,start,end,label,event_frame\n"


@pytest.mark.parametrize("body, line, message", [
    ("{bvh},10,40,walk\n", 2, "expected 5 values, got 4"),
    ("{bvh},10,forty,walk,\n", 2, "column 'end' must be an integer"),
    ("{bvh},10,40,walk,\n{bvh},10,40,moonwalk,\n", 3, "unknown label 'moonwalk'"),
    ("nowhere.bvh,10,40,walk,\n", 2, "not found"),
    ("{bvh},40,10,walk,\n", 2, "before start frame"),
    ("{bvh},10,40,pass,50\n", 2, "outside \\[10, 40\\]"),
])
def test_malformed_csv_names_file_and_line(tmp_path: Path, body: str, line: int,
                                           message: str) -> None:
    bvh = tmp_path / "take.bvh"
    bvh.write_text("")
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(CSV_HEADER + body.format(bvh="take.bvh"))
    with pytest.raises(LabelError, match=message) as info:
        read_labels_csv(csv_path)
    assert info.value.where == f"{csv_path}:{line}"


def test_csv_header_must_name_the_columns(tmp_path: Path) -> None:
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text("# comment\nfile,begin,end,label\n")
    with pytest.raises(LabelError, match="start") as info:
        read_labels_csv(csv_path)
    assert info.value.where == f"{csv_path}:2"


def test_file_name_prefix_labels(tmp_path: Path) -> None:
    assert label_from_file_name("pivot_l_03") == "pivot_l"
    assert label_from_file_name("walk01") == "walk"
    assert label_from_file_name("Dribble-fast") == "dribble"
    assert label_from_file_name("walker") is None
    assert label_from_file_name("16_11_1") is None
    for name in ("run_1.bvh", "fake_shot_2.bvh", "misc.bvh"):
        (tmp_path / name).write_text("")
    segments, skipped = read_prefix_labels(tmp_path)
    assert sorted(s.label for s in segments) == ["fake_shot", "run"]
    assert all(s.start == 0 and s.end is None for s in segments)
    assert len(skipped) == 1 and "misc.bvh" in skipped[0]


def test_prefix_labelled_folder_builds(shared_mocap: Path, tmp_path: Path) -> None:
    shutil.copy(shared_mocap / "snu_basketball/motion/s_004_1_2.bvh", tmp_path / "idle_a.bvh")
    shutil.copy(shared_mocap / "snu_cmu69_retarget/motion/69_01_1.bvh", tmp_path / "walk_b.bvh")
    lib = build_library([tmp_path])
    assert lib.terminals() == {"walk": 1, "idle": 1}
    walk = lib.clips[lib.clips_of("walk")[0]]
    assert walk.start == 0 and walk.length == lib.motion(walk.clip_id).num_frames > 100
    assert "walk" not in lib.missing_terminals and "pass" in lib.missing_terminals


def test_mixing_skeletons_is_an_error_naming_both_files(shared_mocap: Path, tmp_path: Path) -> None:
    snu = shared_mocap / "snu_basketball/motion/s_004_1_2.bvh"
    cmu = shared_mocap / "cmu16_30fps_cm/16_11_1.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(CSV_HEADER + f"{snu},10,40,walk,\n{cmu},10,40,walk,\n")
    with pytest.raises(LibraryError, match="one skeleton") as info:
        build_library([], csv_path)
    assert snu.name in info.value.where and cmu.name in info.value.where


def test_label_past_the_take_names_the_label_line(shared_mocap: Path, tmp_path: Path) -> None:
    snu = shared_mocap / "snu_basketball/motion/s_004_1_2.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(CSV_HEADER + f"{snu},900,99999,walk,\n")
    with pytest.raises(LabelError, match="runs past the last frame") as info:
        build_library([], csv_path)
    assert info.value.where == f"{csv_path}:2"


def test_source_without_labels_is_an_error(shared_mocap: Path) -> None:
    with pytest.raises(LibraryError, match="no labelled clips") as info:
        build_library([shared_mocap / "cmu16_30fps_cm"])
    assert "cmu16_30fps_cm" in info.value.where


def test_120_fps_takes_are_resampled_to_the_library_rate(shared_mocap: Path, tmp_path: Path) -> None:
    from motion_grammar_addon.motion.bvh import read_bvh
    from motion_grammar_addon.motion.units import to_court_frame

    dribble = shared_mocap / "cmu_mb2/06_02.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(CSV_HEADER + f"{dribble},100,339,dribble,\n")
    shutil.copy(shared_mocap / "cmu_mb2/06_01.bvh", tmp_path / "walk_06_01.bvh")
    lib = build_library([], csv_path)
    clip = lib.clips[0]
    assert (clip.start, clip.end, clip.source_fps, lib.fps) == (100, 339, 120.0, 30.0)
    assert clip.length == round(339 / 4) - 100 // 4 + 1
    source = to_court_frame(read_bvh(dribble), "cmu")
    motion = lib.motion(0)
    assert motion.fps == 30.0
    assert abs(motion.root_positions[1] - source.root_positions[104]).max() < 1e-4
    # A whole-file prefix label skips the converter's T-pose frame 0 of the cmu_mb2 files.
    walk = build_library([tmp_path]).clips[0]
    assert walk.terminal == "walk" and walk.start == 1 and walk.source_fps == 120.0


def test_binary_lab_file_is_a_label_error(tmp_path: Path) -> None:
    lab = tmp_path / "take.lab"
    lab.write_bytes(b"{\n\tfile:\xff\xfe\x00\n}")
    with pytest.raises(LabelError, match="not a text label file") as info:
        parse_lab_blocks(lab)
    assert info.value.where == str(lab)
