"""Action library built from the real SNU basketball capture: clips, events, partners,
features, transition costs, the .mglib round trip and the shipped sample library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.cli import main as cli_main
from motion_grammar_addon.errors import LibraryError
from motion_grammar_addon.library import (ActionLibrary, build_library, default_library_path,
                                          load_library, save_library)
from motion_grammar_addon.library.features import compute_features, yaw_quat
from motion_grammar_addon.library.terminals import BASKETBALL_TERMINALS
from motion_grammar_addon.motion.bvh import read_bvh
from motion_grammar_addon.motion.rotations import quat_mul
from motion_grammar_addon.motion.units import to_court_frame

# Segment counts of shared/mocap/README.md, mapped to terminals.
README_COUNTS = {
    "dribble": 131, "guard": 108, "walk": 64, "run": 60, "catch": 35 + 9, "pass": 31 + 4,
    "shoot": 24, "block": 18, "pivot_right": 12, "pivot_left": 7, "layup": 11,
    "fake_shot": 11 + 1, "hold": 10 + 5, "screen": 9, "push": 9, "idle": 7, "feint": 3 + 2,
}


@pytest.fixture(scope="module")
def snu(shared_mocap: Path) -> ActionLibrary:
    return build_library([shared_mocap / "snu_basketball"])


def _clip_by(lib: ActionLibrary, stem: str, start: int, label: str) -> int:
    matches = [i for i, c in enumerate(lib.clips)
               if c.source.endswith(f"/{stem}.bvh") and c.start == start and c.label == label]
    assert len(matches) == 1, (stem, start, label, matches)
    return matches[0]


def test_every_basketball_terminal_has_clips(snu: ActionLibrary) -> None:
    counts = snu.terminals()
    print("clips per terminal:", counts)
    assert set(counts) == set(BASKETBALL_TERMINALS)
    assert counts == README_COUNTS
    assert snu.missing_terminals == []
    assert any("'kick'" in note for note in snu.skipped)           # reported, not silently lost
    assert set(snu.thin_terminals) == {t for t, n in README_COUNTS.items() if n < 12}
    assert {"feint", "push", "idle"} <= set(snu.thin_terminals)


def test_pass_and_catch_pair_in_one_take(snu: ActionLibrary) -> None:
    # s_004_1.lab: player 2 passes to player 1 (release 259), player 1 catches at 270.
    passer = snu.clips[_clip_by(snu, "s_004_1_2", 250, "pass")]
    catcher = snu.clips[_clip_by(snu, "s_004_1_1", 254, "pass'")]
    assert passer.terminal == "pass" and catcher.terminal == "catch"
    assert passer.events == {"release": 259 - 250}
    assert catcher.events == {"catch": 270 - 254}
    assert passer.partner == catcher.clip_id and catcher.partner == passer.clip_id
    assert passer.take == catcher.take == "s_004_1"
    # Placing the passer anywhere and the catcher by partner_pose/partner_lag reproduces the
    # captured pair: here the catcher stands ~5 m away, facing the passer, 4 frames later.
    i, j = snu.index_of(passer.clip_id), snu.index_of(catcher.clip_id)
    assert snu.partner_lag[i] == 254 - 250 and snu.partner_lag[j] == -4
    h = float(snu.headings[passer.offset])
    c, s = np.cos(h), np.sin(h)
    x, y, dh = snu.partner_pose[i]
    start = snu.root_positions[passer.offset, :2] + [c * x - s * y, s * x + c * y]
    np.testing.assert_allclose(start, snu.root_positions[catcher.offset, :2], atol=1e-4)
    assert 3.0 < np.hypot(x, y) < 8.0 and abs(dh) > np.radians(120)
    assert np.isnan(snu.partner_pose[snu.clips_of("dribble")]).all()
    # Every pass in the data has its receiver, and the catch comes after the release.
    for i in snu.clips_of("pass"):
        clip = snu.clips[i]
        partner = snu.partner_index(i)
        assert partner is not None, clip.clip_id
        other = snu.clips[partner]
        assert other.terminal == "catch" and other.source != clip.source
        assert other.start + other.events["catch"] >= clip.start + clip.events["release"]


def test_screen_and_push_share_the_contact_frame(snu: ActionLibrary) -> None:
    screener = snu.clips[_clip_by(snu, "s_008_2_1", 333, "screen")]
    pushed = snu.clips[_clip_by(snu, "s_008_2_3", 323, "screen'")]
    assert screener.terminal == "screen" and pushed.terminal == "push"
    assert screener.partner == pushed.clip_id
    assert screener.start + screener.events["contact"] == 359
    assert pushed.start + pushed.events["contact"] == 359


def test_ball_hand_from_ball_annotation(snu: ActionLibrary) -> None:
    # s_003_1_1 dribble 170-189: b_right spans 166-178 and 187-203 cover it.
    dribble = snu.clips[_clip_by(snu, "s_003_1_1", 170, "dribble")]
    assert dribble.ball_hand == "right"
    rows = snu.ball_hands[snu.rows(_clip_by(snu, "s_003_1_1", 170, "dribble"))]
    assert rows[:9].tolist() == [1] * 9 and rows[9:17].tolist() == [0] * 8   # 179-186 free
    assert all(snu.clips[i].ball_hand is not None for i in snu.clips_of("dribble"))
    assert all(snu.clips[i].ball_hand is None for i in snu.clips_of("guard"))


def test_clip_frames_are_the_take_in_court_metres(snu: ActionLibrary, shared_mocap: Path) -> None:
    i = _clip_by(snu, "s_004_1_2", 250, "pass")
    take = to_court_frame(read_bvh(shared_mocap / "snu_basketball/motion/s_004_1_2.bvh"), "cm")
    motion = snu.motion(i)
    assert motion.num_frames == 31
    np.testing.assert_allclose(motion.root_positions, take.root_positions[250:281], atol=1e-4)
    dots = np.abs(np.sum(motion.rotations * take.rotations[250:281], axis=-1))
    assert dots.min() > 1 - 1e-6
    assert 0.6 < float(np.median(snu.root_positions[:, 2])) < 1.2          # pelvis height, Z up


def test_local_paths_and_displacement(snu: ActionLibrary) -> None:
    paths = snu.local_paths
    assert len(paths) == snu.num_clips
    for i in range(snu.num_clips):
        np.testing.assert_allclose(paths[i][0], 0.0, atol=1e-6)
        np.testing.assert_allclose(paths[i][-1, :2], snu.displacement[i], atol=1e-5)
        assert abs(paths[i][-1, 2] - snu.heading_change[i]) < 1e-5
    walk = snu.clips_of("walk")
    forward = np.mean(snu.displacement[walk, 0] > 0)
    speed = np.array([np.linalg.norm(snu.displacement[i]) * snu.fps / (snu.clips[i].length - 1)
                      for i in snu.clips_of("run")])
    idle = np.linalg.norm(snu.displacement[snu.clips_of("idle")], axis=1)
    print(f"walk forward fraction {forward:.2f}, run median speed {np.median(speed):.2f} m/s")
    assert forward > 0.7                       # people walk mostly facing where they go
    assert 1.2 < np.median(speed) < 6.0
    assert idle.max() < 0.3
    assert np.all(snu.heading_change[snu.clips_of("pivot_left")] > np.radians(45))


@pytest.mark.parametrize("angle, shift", [(1.1, (3.0, -2.0)), (-2.9, (-10.0, 4.5)), (np.pi, (0.0, 0.0))])
def test_features_do_not_depend_on_placement(snu: ActionLibrary, angle: float,
                                             shift: tuple[float, float]) -> None:
    rows = slice(0, snu.clips[9].offset + snu.clips[9].length)
    offsets = np.array([c.offset for c in snu.clips[:10]])
    lengths = np.array([c.length for c in snu.clips[:10]])
    root = snu.root_positions[rows].astype(np.float64)
    rot = snu.rotations[rows].astype(np.float64)
    head = snu.headings[rows].astype(np.float64)
    base = compute_features(root, rot, head, offsets, lengths)
    c, s = np.cos(angle), np.sin(angle)
    moved_root = root @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + [*shift, 0.0]
    moved_rot = rot.copy()
    moved_rot[:, 0] = quat_mul(yaw_quat(np.full(len(rot), angle)), rot[:, 0])
    moved = compute_features(moved_root, moved_rot, head + angle, offsets, lengths)
    np.testing.assert_allclose(moved.local_path_rows, base.local_path_rows, atol=1e-5)
    np.testing.assert_allclose(moved.boundary_root, base.boundary_root, atol=1e-5)
    dots = np.abs(np.sum(moved.boundary_pose * base.boundary_pose, axis=-1))
    assert dots.min() > 1 - 1e-5


def test_transition_costs(snu: ActionLibrary) -> None:
    cost = snu.transition_cost
    assert cost.shape == (snu.num_clips, snu.num_clips)
    assert np.isfinite(cost).all() and cost.min() >= 0
    # A clip that starts where another ends in the same take continues it: near-zero cost.
    by_source: dict[str, list[int]] = {}
    for i, clip in enumerate(snu.clips):
        by_source.setdefault(clip.source, []).append(i)
    pairs = [(i, j) for members in by_source.values() for i in members for j in members
             if i != j and snu.clips[j].start in (snu.clips[i].end, snu.clips[i].end + 1)]
    assert len(pairs) > 100
    continuing = np.median([cost[i, j] for i, j in pairs])
    print(f"median cost: continuing {continuing:.3f}, all pairs {np.median(cost):.3f}")
    assert continuing < 0.1 * np.median(cost)
    rank = np.mean([np.mean(cost[i] < cost[i, j]) for i, j in pairs])
    assert rank < 0.02                        # the continuation is among the best 2% of starts
    # Lee et al. 2002 weights: hands, feet, head carry no weight; spine, hips, knees do.
    names = snu.skeleton.names
    weights = dict(zip(names, snu.joint_weights))
    assert weights["LeftHand"] == 0 and weights["Head"] == 0 and weights["RightToe"] == 0
    assert weights["Spine"] == 1 and weights["LeftUpLeg"] == 1 and weights["RightLeg"] == 1


def test_save_load_round_trip(snu: ActionLibrary, tmp_path: Path) -> None:
    path = save_library(snu, tmp_path / "lib")
    assert path.suffix == ".mglib"
    loaded = load_library(path)
    assert [c.to_json() for c in loaded.clips] == [c.to_json() for c in snu.clips]
    assert loaded.skeleton.names == snu.skeleton.names
    np.testing.assert_allclose(loaded.skeleton.offsets, snu.skeleton.offsets)
    for name in ("root_positions", "rotations", "headings", "ball_hands", "local_path_rows",
                 "displacement", "heading_change", "boundary_pose", "transition_cost",
                 "partner_pose", "partner_lag"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(snu, name), err_msg=name)
    assert loaded.summary() == snu.summary()
    assert loaded.provenance == snu.provenance
    assert loaded.motion(5).rotations.dtype == np.float64


def test_stored_file_is_the_same_library_and_format(snu: ActionLibrary, tmp_path: Path) -> None:
    """``compress=False`` (what the Blender import writes) gives the same arrays, bit for
    bit, in the same format: stored zip members instead of deflated ones."""
    import zipfile

    packed = load_library(save_library(snu, tmp_path / "packed.mglib"))
    path = save_library(snu, tmp_path / "stored.mglib", compress=False)
    with zipfile.ZipFile(path) as archive:
        assert {i.compress_type for i in archive.infolist()} == {zipfile.ZIP_STORED}
    stored = load_library(path)
    assert [c.to_json() for c in stored.clips] == [c.to_json() for c in packed.clips]
    for name in ("root_positions", "rotations", "headings", "ball_hands", "local_path_rows",
                 "displacement", "heading_change", "boundary_pose", "boundary_velocity",
                 "boundary_root", "transition_cost", "joint_weights", "partner_pose",
                 "partner_lag"):
        assert getattr(stored, name).tobytes() == getattr(packed, name).tobytes(), name


def _rewrite_header(src: Path, dst: Path, **changes) -> None:
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays["header"].tobytes())
    header.update(changes)
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with dst.open("wb") as handle:
        np.savez_compressed(handle, **arrays)


def test_unknown_versions_and_non_libraries_are_refused(snu: ActionLibrary, tmp_path: Path) -> None:
    path = save_library(snu, tmp_path / "lib.mglib")
    future = tmp_path / "future.mglib"
    _rewrite_header(path, future, version=99)
    with pytest.raises(LibraryError, match="version 99") as info:
        load_library(future)
    assert str(future) in str(info.value)
    other = tmp_path / "other.mglib"
    _rewrite_header(path, other, format="something/else")
    with pytest.raises(LibraryError, match="unknown file format"):
        load_library(other)
    text = tmp_path / "text.mglib"
    text.write_text("not a library")
    with pytest.raises(LibraryError, match="not a Motion Grammar library"):
        load_library(text)


def test_shipped_sample_library(repo_root: Path) -> None:
    path = default_library_path()
    assert path.is_relative_to(repo_root / "motion_grammar_addon" / "data" / "library")
    lib = load_library(path)
    assert set(lib.terminals()) == set(BASKETBALL_TERMINALS)
    assert path.stat().st_size < 10_000_000
    captured: dict[str, int] = {}
    for clip in lib.clips:
        if clip.label_source != "mirror":
            captured[clip.terminal] = captured.get(clip.terminal, 0) + 1
    assert captured == README_COUNTS              # every labelled SNU clip, plus mirror copies
    table = path.parent / "PROVENANCE.tsv"
    rows = [line.split("\t") for line in table.read_text().splitlines()[1:]]
    listed = {row[0] for row in rows}
    assert {c.source for c in lib.clips} <= listed
    assert listed == {row["local_path"] for row in lib.provenance}
    for repo in {row[1] for row in rows}:
        assert list((path.parent / "LICENSES").glob(repo.replace("/", "_") + "*")), repo


def test_cli_build_and_info(shared_mocap: Path, tmp_path: Path, capsys) -> None:
    csv_path = tmp_path / "labels.csv"
    bvh = shared_mocap / "snu_basketball" / "motion" / "s_004_1_2.bvh"
    csv_path.write_text("file,start,end,label,event_frame\n"
                        f"{bvh},250,280,pass,259\n{bvh},100,140,dribble,\n")
    out = tmp_path / "small.mglib"
    assert cli_main(["library", "build", "--labels", str(csv_path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "pass" in err and "dribble" in err and "no clips" in err   # missing terminals named
    assert cli_main(["library", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["clips"] == 2 and info["terminals"] == {"dribble": 1, "pass": 1}
    assert info["fps"] == 30.0 and info["skeleton"]["joints"] == 22
    assert cli_main(["library", "clips", str(out), "--terminal", "pass", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [(c["clip_id"], c["events"]) for c in listed] == [("s_004_1_2:250-280:pass",
                                                              {"release": 9})]
    assert cli_main(["library", "info", str(tmp_path / "missing.mglib")]) == 1
    assert "library file not found" in capsys.readouterr().err


def test_a_library_path_works_without_its_extension(shared_mocap: Path, tmp_path: Path,
                                                    capsys) -> None:
    """``library build --out lib`` writes lib.mglib; ``lib`` then names it everywhere."""
    csv_path = tmp_path / "labels.csv"
    bvh = shared_mocap / "snu_basketball" / "motion" / "s_004_1_2.bvh"
    csv_path.write_text(f"file,start,end,label,event_frame\n{bvh},100,140,dribble,\n")
    out = tmp_path / "lib"
    assert cli_main(["library", "build", "--labels", str(csv_path), "--out", str(out)]) == 0
    assert (tmp_path / "lib.mglib").is_file() and not out.exists()
    capsys.readouterr()
    assert cli_main(["library", "info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["terminals"] == {"dribble": 1}
    assert cli_main(["library", "clips", str(out), "--json"]) == 0
    assert load_library(out).num_clips == 1 == load_library(tmp_path / "lib.mglib").num_clips
    # synthesize takes it too (the shipped library under a bare name)
    (tmp_path / "shipped.mglib").write_bytes(default_library_path().read_bytes())
    play = default_library_path().parents[1] / "plays" / "pass_and_shoot.json"
    plan = tmp_path / "plan.json"
    assert cli_main(["synthesize", str(play), "--library", str(tmp_path / "shipped"),
                     "--out", str(plan), "--time-limit", "1", "--chains", "1", "--json"]) == 0
    assert json.loads(plan.read_text())["format"] == "motion-grammar/plan@1"


def test_cmu69_extra_source_with_auto_locomotion(shared_mocap: Path) -> None:
    source = shared_mocap / "snu_cmu69_retarget"
    labelled_only = build_library([source])
    assert labelled_only.terminals() == {"walk": 1}                # only 69_01 is annotated
    lib = build_library([], auto_locomotion=[source])
    auto = [i for i, c in enumerate(lib.clips) if c.label_source == "auto"]
    print(f"CMU 69: {len(auto)} auto-cut locomotion clips, terminals {lib.terminals()}")
    assert len(auto) > 50
    assert all(lib.clips[i].terminal == "walk" for i in auto)     # CMU 69 walks, never runs
    assert not any(lib.clips[i].source.endswith("69_01_1.bvh") for i in auto)
    assert not any(lib.clips[i].source.endswith(("69_16_1.bvh", "69_34_1.bvh")) for i in auto)
    speed = np.array([np.linalg.norm(lib.displacement[i]) * lib.fps / (lib.clips[i].length - 1)
                      for i in auto])
    assert np.all(lib.displacement[auto, 0] > 0) and 0.4 < np.median(speed) < 1.8


def test_cli_with_provenance_writes_rows_and_licences(shared_mocap: Path, tmp_path: Path) -> None:
    bvh = shared_mocap / "snu_basketball" / "motion" / "s_004_1_2.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(f"file,start,end,label,event_frame\n{bvh},250,280,pass,259\n")
    out = tmp_path / "ship" / "lib.mglib"
    assert cli_main(["library", "build", "--labels", str(csv_path), "--out", str(out),
                     "--with-provenance"]) == 0
    rows = (out.parent / "PROVENANCE.tsv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("snu_basketball/motion/s_004_1_2.bvh\tsnumrl/VSports")
    assert rows[1].split("\t")[-1] == next(
        line.split()[0] for line in (shared_mocap / "SHA256SUMS").read_text().splitlines()
        if line.endswith("snu_basketball/motion/s_004_1_2.bvh"))
    assert [p.name for p in (out.parent / "LICENSES").iterdir()] == [
        "snumrl_VSports_LICENSE_Apache-2.0.txt"]


def test_mirrored_clips_are_exact_reflections(shared_mocap: Path) -> None:
    from motion_grammar_addon.library.mirror import MIRROR_SUFFIX, mirror_joint_map
    from motion_grammar_addon.motion.facing import heading_angles
    from motion_grammar_addon.motion.fk import forward_kinematics

    lib = build_library([shared_mocap / "snu_basketball"], mirror="thin")
    counts = lib.terminals()
    print("with mirrored thin terminals:", counts)
    for terminal in ("feint", "idle", "screen", "push", "layup"):
        assert counts[terminal] == 2 * README_COUNTS[terminal]
    assert counts["pivot_left"] == counts["pivot_right"] == 7 + 12
    perm = mirror_joint_map(lib.skeleton)
    assert lib.skeleton.names[perm[lib.skeleton.index("LeftHand")]] == "RightHand"
    pivot = lib.clip("s_004_3_2:395-419:pivot_l" + MIRROR_SUFFIX)
    assert (pivot.terminal, pivot.label) == ("pivot_right", "pivot_r")
    assert lib.clip("s_006_5_2:194-223:shoot_near" + MIRROR_SUFFIX).ball_hand == "right"
    for original in ("s_008_2_1:333-389:screen", "s_004_3_2:395-419:pivot_l"):
        i, m = lib.index_of(original), lib.index_of(original + MIRROR_SUFFIX)
        world = forward_kinematics(lib.motion(i))
        mirrored = forward_kinematics(lib.motion(m))
        np.testing.assert_allclose(mirrored, world[:, perm] * [1, -1, 1], atol=1e-4)
        heading = heading_angles(lib.skeleton, mirrored)
        np.testing.assert_allclose(np.cos(heading - lib.headings[lib.rows(m)]), 1.0, atol=1e-5)
        np.testing.assert_allclose(lib.local_path(m), lib.local_path(i) * [1, -1, -1], atol=1e-4)
        assert abs(lib.heading_change[m] + lib.heading_change[i]) < 1e-4
    # the interaction is mirrored with it: the partner is the mirrored push, placed mirrored
    i = lib.index_of("s_008_2_1:333-389:screen")
    m = lib.index_of("s_008_2_1:333-389:screen" + MIRROR_SUFFIX)
    assert lib.clips[m].partner == lib.clips[i].partner + MIRROR_SUFFIX
    np.testing.assert_allclose(lib.partner_pose[m], lib.partner_pose[i] * [1, -1, -1], atol=1e-4)
    assert all(c.label_source == "mirror" for c in lib.clips if c.clip_id.endswith(MIRROR_SUFFIX))


def test_segments_given_directly_build_the_csv_library(shared_mocap: Path, tmp_path: Path) -> None:
    """The Blender import hands its labelled spans straight to build_library (no temporary
    CSV): the same spans as a CSV and as segments make the same library."""
    from motion_grammar_addon.library.labels import read_labels_csv
    bvh = shared_mocap / "snu_basketball" / "motion" / "s_004_1_2.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text("file,start,end,label,event_frame\n"
                        f"{bvh},250,280,pass,259\n{bvh},100,140,dribble,\n{bvh},141,170,walk,\n")
    from_csv = build_library([], csv_path)
    direct = build_library([], segments=read_labels_csv(csv_path))
    assert [c.to_json() for c in direct.clips] == [c.to_json() for c in from_csv.clips]
    for name in ("root_positions", "rotations", "headings", "transition_cost", "local_path_rows"):
        np.testing.assert_array_equal(getattr(direct, name), getattr(from_csv, name))
    with pytest.raises(LibraryError, match="no sources given"):
        build_library([], segments=[])


def test_every_clip_id_is_its_span(snu: ActionLibrary) -> None:
    """``clip_id_of`` is the one place a clip id is made (the Blender side finds the clips
    it added by it): every clip but the mirrored copies is ``<stem>:<start>-<end>:<label>``."""
    from motion_grammar_addon.library.build import clip_id_of
    from motion_grammar_addon.library.mirror import MIRROR_SUFFIX
    plain = [c for c in snu.clips if not c.clip_id.endswith(MIRROR_SUFFIX)]
    assert len(plain) > 100
    assert all(c.clip_id.split("#")[0] == clip_id_of(c.source, c.start, c.end, c.label)
               for c in plain)
