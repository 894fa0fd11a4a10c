"""The Library UI on real capture: import (folder/.lab, files/prefix, CSV), no duplicates,
save and reopen, preview matches engine FK, statistics, bad input, undo, menu and drop."""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np
import pytest


@pytest.fixture()
def snu_take(tmp_path, shared_mocap) -> Path:
    """SNU layout with one two-player take (s_004_1: dribble, pass, catch, pivot)."""
    snu = shared_mocap / "snu_basketball"
    root = tmp_path / "snu_subset"
    for sub in ("motion", "annotation", "ballAnnotation"):
        (root / sub).mkdir(parents=True)
    for bvh in sorted((snu / "motion").glob("s_004_1_*.bvh")):
        (root / "motion" / bvh.name).symlink_to(bvh)
    (root / "annotation" / "s_004_1.lab").symlink_to(snu / "annotation" / "s_004_1.lab")
    ball = snu / "ballAnnotation" / "s_004_1.lab"
    if ball.exists():
        (root / "ballAnnotation" / ball.name).symlink_to(ball)
    return root


@pytest.fixture()
def prefixed_files(tmp_path, shared_mocap) -> list[Path]:
    """Two cmu16 takes under names whose prefix is the label (walk_*, run_*)."""
    folder = tmp_path / "prefixed"
    folder.mkdir()
    src = shared_mocap / "cmu16_30fps_cm"
    pairs = [("walk_16_11.bvh", "16_11_1.bvh"), ("run_16_35.bvh", "16_35_1.bvh")]
    out = []
    for name, original in pairs:
        (folder / name).symlink_to(src / original)
        out.append(folder / name)
    return out


def _lib():
    return bpy.context.scene.motion_grammar_library


def _import_folder(folder: Path):
    return bpy.ops.motion_grammar.import_bvh(source='FOLDER', directory=str(folder))


def test_folder_import_with_lab_labels_and_no_duplicates(snu_take, mg):
    assert _import_folder(snu_take) == {'FINISHED'}
    lib = _lib()
    terminals = {c.terminal for c in lib.clips}
    assert {"dribble", "pass", "catch"} <= terminals
    assert all(c.action is not None and c.length == c.end - c.start + 1 for c in lib.clips)
    # pass and catch of one take are partners
    by_id = {c.name: c for c in lib.clips}
    passes = [c for c in lib.clips if c.terminal == "pass" and c.partner]
    assert passes and by_id[passes[0].partner].terminal == "catch"
    count, actions = len(lib.clips), len(bpy.data.actions)
    assert lib.reference is not None and lib.reference.type == 'ARMATURE'

    assert _import_folder(snu_take) == {'FINISHED'}
    assert len(lib.clips) == count
    assert len(bpy.data.actions) == actions
    assert len(lib.sources) == 1
    assert len([o for o in bpy.data.objects if o.type == 'ARMATURE']) == 1


def test_file_import_with_prefix_labels_and_csv(prefixed_files, tmp_path, shared_mocap, mg):
    folder = prefixed_files[0].parent
    result = bpy.ops.motion_grammar.import_bvh(
        source='FILES', directory=str(folder), files=[{"name": p.name} for p in prefixed_files])
    assert result == {'FINISHED'}
    lib = _lib()
    assert sorted(c.terminal for c in lib.clips) == ["run", "walk"]

    csv_path = tmp_path / "labels.csv"
    take = shared_mocap / "cmu16_30fps_cm" / "16_12_1.bvh"
    csv_path.write_text(f"file,start,end,label,event_frame\n{take},0,40,idle,\n{take},41,80,walk,\n")
    result = bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(tmp_path),
                                               files=[{"name": csv_path.name}])
    assert result == {'FINISHED'}
    assert sorted(c.terminal for c in lib.clips) == ["idle", "run", "walk", "walk"]
    idle = next(c for c in lib.clips if c.terminal == "idle")
    assert (idle.start, idle.end, idle.length) == (0, 40, 41)
    assert tuple(idle.action.frame_range) == (1.0, 41.0)


def test_bad_input_names_the_place_and_changes_nothing(tmp_path, shared_mocap, mg):
    take = shared_mocap / "cmu16_30fps_cm" / "16_12_1.bvh"
    csv_path = tmp_path / "bad.csv"
    csv_path.write_text(f"file,start,end,label\n{take},0,40,moonwalk\n")
    with pytest.raises(RuntimeError) as info:
        bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(tmp_path),
                                          files=[{"name": "bad.csv"}])
    assert "bad.csv:2" in str(info.value) and "moonwalk" in str(info.value)
    # a file whose name carries no label, and no label given
    (tmp_path / "16_12_1.bvh").symlink_to(take)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(tmp_path),
                                          files=[{"name": "16_12_1.bvh"}])
    assert "16_12_1.bvh" in str(info.value) and "label" in str(info.value)
    lib = _lib()
    assert len(lib.clips) == 0 and len(lib.sources) == 0 and len(bpy.data.actions) == 0


def test_reopen_restores_library_and_preview_matches_fk(snu_take, tmp_path, mg):
    library_store = mg("blender_io.library_store")
    armature = mg("blender_io.armature")
    fk = mg("motion_grammar_addon.motion.fk")
    blend = tmp_path / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    assert _import_folder(snu_take) == {'FINISHED'}
    clips = [(c.name, c.terminal, c.length, c.action.name) for c in _lib().clips]
    assert Path(_lib().library_file).name == "lib_library.mglib"
    bpy.ops.wm.save_mainfile()

    bpy.ops.wm.read_homefile(use_empty=True)
    assert len(_lib().clips) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    lib = _lib()
    assert [(c.name, c.terminal, c.length, c.action.name) for c in lib.clips] == clips
    engine_lib = library_store.engine_library(bpy.context.scene)
    assert [c.clip_id for c in engine_lib.clips] == [c[0] for c in clips]

    index = next(i for i, c in enumerate(lib.clips) if c.terminal == "pass")
    assert bpy.ops.motion_grammar.preview_clip(index=index) == {'FINISHED'}
    scene = bpy.context.scene
    clip = lib.clips[index]
    assert (scene.frame_start, scene.frame_end) == (1, clip.length)
    expected = fk.forward_kinematics(engine_lib.motion(clip.name))
    for f in (0, clip.length // 2, clip.length - 1):
        scene.frame_set(f + 1)
        got = armature.evaluated_joint_positions(lib.reference)
        assert np.abs(got - expected[f]).max() < 1e-3
    assert json.loads(clip.events_json).get("release") is not None


def test_statistics_and_terminal_filter(snu_take, mg):
    library_store = mg("blender_io.library_store")
    panel = mg("panels.library_panel")
    assert _import_folder(snu_take) == {'FINISHED'}
    stats = library_store.statistics(bpy.context.scene)
    lib = _lib()
    assert stats["clips"] == len(lib.clips)
    assert stats["terminals"]["dribble"] == sum(c.terminal == "dribble" for c in lib.clips)
    assert stats["frames"] == sum(c.length for c in lib.clips)
    assert bpy.ops.motion_grammar.library_stats() == {'FINISHED'}
    flags = panel.filter_clip_flags(lib.clips, "", "pass", 1 << 30)
    shown = [c.terminal for c, f in zip(lib.clips, flags) if f]
    assert shown and set(shown) == {"pass"}
    flags = panel.filter_clip_flags(lib.clips, "s_004_1_2", "", 1)
    assert all(("s_004_1_2" in c.name) == bool(f) for c, f in zip(lib.clips, flags))
    passing = next(c for c in lib.clips if c.terminal == "pass" and c.partner)
    details = panel.clip_details(passing)
    assert details[0] == "pass (pass)" and any(line.startswith("events: release @") for line in details)
    assert f"partner: {passing.partner}" in details
    for idname in ("MOTIONGRAMMAR_PT_library", "MOTIONGRAMMAR_PT_library_clip",
                   "MOTIONGRAMMAR_PT_library_stats", "MOTIONGRAMMAR_UL_clips"):
        assert hasattr(bpy.types, idname), idname


def test_undo_removes_an_import(snu_take, mg):
    bpy.ops.ed.undo_push(message="before import")
    # (exec, undo=True): push an undo step like a click in the UI does
    assert bpy.ops.motion_grammar.import_bvh('EXEC_DEFAULT', True, source='FOLDER',
                                             directory=str(snu_take)) == {'FINISHED'}
    assert len(_lib().clips) > 0
    bpy.ops.ed.undo()
    assert len(_lib().clips) == 0
    assert not any(a.name.startswith("MG:") for a in bpy.data.actions)


def test_file_menu_and_drag_and_drop(prefixed_files, mg):
    ops = mg("operators.library_ops")
    assert hasattr(bpy.types, "MOTIONGRAMMAR_FH_bvh")
    assert ".bvh" in bpy.types.MOTIONGRAMMAR_FH_bvh.bl_file_extensions
    draw_funcs = bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
    assert ops.menu_import in draw_funcs
    # a drop calls the operator with directory + files through invoke(): no file browser
    folder = prefixed_files[0].parent
    result = bpy.ops.motion_grammar.import_bvh('INVOKE_DEFAULT', directory=str(folder),
                                               files=[{"name": prefixed_files[0].name}])
    assert result == {'FINISHED'}
    assert [c.terminal for c in _lib().clips] == ["walk"]


@pytest.mark.parametrize("dataset", ["snu", "cmu_mb2", "cmu16"])
def test_imported_clip_matches_engine_fk(dataset, mocap_files, shared_mocap, mg):
    """After the Library import (units, 120 -> 30 fps for CMU mb2), the reference armature's
    evaluated joints match the engine FK of the library's clip within 1 mm."""
    library_store = mg("blender_io.library_store")
    armature = mg("blender_io.armature")
    fk = mg("motion_grammar_addon.motion.fk")
    path, _unit = mocap_files[dataset]
    if dataset == "cmu_mb2":
        path = shared_mocap / "cmu_mb2" / "06_01.bvh"
    result = bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(path.parent),
                                               files=[{"name": path.name}], label="dribble")
    assert result == {'FINISHED'}
    engine_lib = library_store.engine_library(bpy.context.scene)
    assert engine_lib.fps == 30.0
    assert bpy.ops.motion_grammar.preview_clip(index=0) == {'FINISHED'}
    rig = _lib().reference
    expected = fk.forward_kinematics(engine_lib.motion(0))
    worst = 0.0
    for f in np.unique(np.linspace(0, len(expected) - 1, 6).astype(int)):
        bpy.context.scene.frame_set(int(f) + 1)
        worst = max(worst, float(np.abs(armature.evaluated_joint_positions(rig) - expected[f]).max()))
    assert worst < 1e-3, f"{dataset}: {worst * 1000:.3f} mm"


def test_load_library_file_and_refuse_merging_bvh(snu_take, prefixed_files, tmp_path, engine, mg):
    lib_file = engine.library.save_library(engine.library.build_library([snu_take]),
                                           tmp_path / "take.mglib")
    assert bpy.ops.motion_grammar.load_library(filepath=str(lib_file)) == {'FINISHED'}
    lib = _lib()
    count = len(lib.clips)
    assert count > 0 and Path(lib.library_file) == lib_file
    assert bpy.ops.motion_grammar.load_library(filepath=str(lib_file)) == {'FINISHED'}
    assert len(lib.clips) == count and len(lib.sources) == 1
    with pytest.raises(RuntimeError) as info:
        bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(prefixed_files[0].parent),
                                          files=[{"name": prefixed_files[0].name}])
    assert "cannot be merged" in str(info.value) and str(lib_file) in str(info.value)
    assert len(lib.clips) == count and len(lib.sources) == 1
    assert bpy.ops.motion_grammar.rebuild_library() == {'FINISHED'}
    assert len(lib.clips) == count and Path(lib.library_file) == lib_file


def test_malformed_bvh_is_reported_with_file_and_line(tmp_path, shared_mocap, mg):
    text = (shared_mocap / "cmu16_30fps_cm" / "16_11_1.bvh").read_bytes()
    bad = tmp_path / "walk_broken.bvh"
    cut = text.rindex(b"\n", 0, int(len(text) * 0.6)) + 1
    bad.write_bytes(text[:cut])                              # MOTION block cut after a line
    with pytest.raises(RuntimeError) as info:
        bpy.ops.motion_grammar.import_bvh(source='FILES', directory=str(tmp_path),
                                          files=[{"name": bad.name}])
    message = str(info.value)
    assert "walk_broken.bvh:" in message and "truncated" in message.lower()
    assert len(_lib().clips) == 0 and len(_lib().sources) == 0
    assert not [o for o in bpy.data.objects if o.type == 'ARMATURE']


def test_saving_keeps_the_library_file_beside_the_blend(prefixed_files, tmp_path, mg):
    library_store = mg("blender_io.library_store")
    folder = prefixed_files[0].parent
    assert bpy.ops.motion_grammar.import_bvh(
        source='FILES', directory=str(folder), files=[{"name": prefixed_files[0].name}]) == {'FINISHED'}
    assert Path(_lib().library_file).is_file()            # unsaved scene: the user folder
    project = tmp_path / "project"
    project.mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(project / "shot.blend"))
    assert _lib().library_file == "//shot_library.mglib"
    assert (project / "shot_library.mglib").is_file()
    moved = tmp_path / "moved"
    project.rename(moved)                                  # send the folder elsewhere
    bpy.ops.wm.open_mainfile(filepath=str(moved / "shot.blend"))
    engine_lib = library_store.engine_library(bpy.context.scene)
    assert [c.clip_id for c in engine_lib.clips] == [c.name for c in _lib().clips]


def test_reimport_after_relabelling_drops_stale_clips(tmp_path, shared_mocap, mg):
    take = shared_mocap / "cmu16_30fps_cm" / "16_12_1.bvh"
    csv_path = tmp_path / "labels.csv"
    csv_path.write_text(f"file,start,end,label\n{take},0,40,idle\n{take},41,80,walk\n")
    run = lambda: bpy.ops.motion_grammar.import_bvh(  # noqa: E731
        source='FILES', directory=str(tmp_path), files=[{"name": csv_path.name}])
    assert run() == {'FINISHED'}
    assert sorted(c.terminal for c in _lib().clips) == ["idle", "walk"]
    csv_path.write_text(f"file,start,end,label\n{take},0,40,idle\n{take},41,80,run\n")
    assert run() == {'FINISHED'}
    assert sorted(c.terminal for c in _lib().clips) == ["idle", "run"]
    assert sorted(a.name for a in bpy.data.actions if a.name.startswith("MG:")) == \
        sorted("MG:" + c.name for c in _lib().clips)


def test_clip_table_names_actions_and_old_pointers_migrate(prefixed_files, tmp_path, mg):
    """The clip table refers to its Actions by name, so the depsgraph keeps no evaluated copy
    of a library nobody plays; a file whose table held ID pointers is migrated on load."""
    folder = prefixed_files[0].parent
    assert bpy.ops.motion_grammar.import_bvh(
        source='FILES', directory=str(folder), files=[{"name": p.name} for p in prefixed_files]
    ) == {'FINISHED'}
    lib = _lib()
    names = [c.action.name for c in lib.clips]
    assert names == ["MG:" + c.name for c in lib.clips] == [c.action_name for c in lib.clips]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert not [i for i in depsgraph.ids if isinstance(i, bpy.types.Action)]
    # a renamed Action is still found through its clip id tag
    lib.clips[0].action.name = "renamed by hand"
    assert lib.clips[0].action is bpy.data.actions["renamed by hand"]
    lib.clips[0].action.name = names[0]
    # the layout of older files: an ID pointer "action" per clip, no name
    for clip in lib.clips:
        action = clip.action
        clip.action_name = ""
        clip["action"] = action
    blend = tmp_path / "old_layout.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    lib = _lib()
    assert [c.action_name for c in lib.clips] == names
    assert all("action" not in c.keys() for c in lib.clips)
    assert [c.action.name for c in lib.clips] == names
    assert bpy.ops.motion_grammar.preview_clip(index=1) == {'FINISHED'}


def test_a_library_file_is_named_with_or_without_its_extension(tmp_path, mg):
    """``lib`` names ``lib.mglib`` wherever the Blender side takes a library file: Load
    library, the Synthesis panel's Library file, and the scene library built from it."""
    import shutil
    lib_pkg = mg("motion_grammar_addon.library")
    store = mg("blender_io.library_store")
    synthesis_ops = mg("operators.synthesis_ops")
    shutil.copy(lib_pkg.default_library_path(), tmp_path / "lib.mglib")
    bare = tmp_path / "lib"
    shipped = lib_pkg.load_library(lib_pkg.default_library_path())
    report = store.load_library_file(bpy.context.scene, bare)
    assert report is not None and _lib().library_file
    assert store.build_engine_library(bpy.context.scene).num_clips == shipped.num_clips
    props = bpy.context.scene.motion_grammar_synthesis
    props.library_file = str(bare)
    assert synthesis_ops.run_library(bpy.context).num_clips == shipped.num_clips
    props.library_file = str(tmp_path / "nothing")
    with pytest.raises(mg("motion_grammar_addon.errors").LibraryError):
        synthesis_ops.run_library(bpy.context)
