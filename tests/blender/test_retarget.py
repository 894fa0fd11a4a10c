"""Retargeting a play onto real rigs, headless, on both bpy versions.

Rigs: a Rigify human generated with the bundled Rigify (deform bones, A-pose-ish, ~1.2x our
hip height), a Mixamo-named rig (``mixamorig:``), an Unreal-named rig with twist bones and a
``root``, the CMU skeleton from Blender's BVH importer and the add-on's own rig. For each:
the player copies carry one action, Blender's evaluated joints equal the engine's retarget
(1 mm), and the measures of the issue hold. Exports: glTF validated with the Khronos
validator, glTF and FBX re-imported with Blender's importers, joints within 1 mm of the
baked scene, one animation per player. Bad input: an unmappable rig, a missing file and a
wrong object name each get a clear error and change nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import retarget_support as rs  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
VALIDATOR = REPO / "tools" / "gltf" / "validate.js"
RIGS = ["rigify", "rigify-deform", "mixamo", "unreal", "cmu", "own"]


@pytest.fixture(scope="session")
def rig_folder(tmp_path_factory):
    """Generated rigs are kept in the Blender scratch folder between runs (per version)."""
    scratch = os.environ.get("MG_BLENDER_SCRATCH")
    if not scratch:
        return tmp_path_factory.mktemp("rigs")
    folder = Path(scratch) / f"rigs-{bpy.app.version_string}"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def rigify_file(rig_folder):
    return rs.rigify_blend(rig_folder)


@pytest.fixture(scope="session")
def plan(library):
    sys.path.insert(0, str(REPO / "tests" / "engine"))
    import scene_support
    return scene_support.line_plan(library)


def _source(mg, which, rigify_file, shared_mocap, library):
    """A character source (and the object name) for one of ``RIGS``."""
    rt = mg("blender_io.retarget")
    if which == "rigify":
        return rt.CharacterSource(file=str(rigify_file), object="HumanRig")
    if which == "rigify-deform":          # the ``"controls": false`` fallback: deform bones
        return rt.CharacterSource(file=str(rigify_file), object="HumanRig", controls=False)
    if which == "mixamo":
        obj = rs.named_armature("MixamoGuy", "mixamo", scale=1.05, seed=3)
    elif which == "unreal":
        obj = rs.named_armature("Mannequin", "unreal", scale=1.1, arm_drop_deg=40, bend_deg=6,
                                seed=4)
    elif which == "cmu":
        obj = rs.cmu_armature(shared_mocap / "cmu16_30fps_cm" / "16_11_1.bvh")
    else:
        obj = rs.own_armature(mg, library)
    return rt.CharacterSource(object=obj.name)


def _evaluated_heads(obj, frames) -> np.ndarray:
    scene = bpy.context.scene
    names = [b.name for b in obj.data.bones]
    out = np.empty((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        heads = np.empty(len(names) * 3)
        ev.pose.bones.foreach_get("head", heads)
        m = np.array(ev.matrix_world)
        out[i] = heads.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return out, names


def _keyed_bones(action) -> set[str]:
    out = set()
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                out |= {fc.data_path.split('"')[1] for fc in bag.fcurves
                        if fc.data_path.startswith("pose.bones")}
    return out


def _evaluated_result(obj, res, frames):
    """``res`` with the heads and rotations of its bones as Blender evaluates ``obj``."""
    import dataclasses
    scene = bpy.context.scene
    index = {b.name: k for k, b in enumerate(obj.pose.bones)}
    pick = [index[n] for n in res.rig.bones]
    m = np.array(obj.matrix_world)
    rot = m[:3, :3] / np.cbrt(abs(np.linalg.det(m[:3, :3])))
    heads = np.empty((len(frames), len(pick), 3))
    world = np.empty((len(frames), len(pick), 3, 3))
    n = len(obj.pose.bones)
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        buf = np.empty(n * 16, dtype=np.float32)
        ev.pose.bones.foreach_get("matrix", buf)
        mats = buf.reshape(n, 4, 4).transpose(0, 2, 1)[pick].astype(np.float64)
        heads[i] = mats[:, :3, 3] @ m[:3, :3].T + m[:3, 3]
        world[i] = np.einsum("ij,bjk->bik", rot, mats[:, :3, :3])
    return dataclasses.replace(res, heads=heads, world=world)


def _retarget(mg, library, plan, scene, copies):
    """The engine's retarget of the same players onto the copies (for the checks)."""
    eng = mg("motion_grammar_addon.retarget.play")
    rt = mg("blender_io.retarget")
    evaluate = mg("motion_grammar_addon.scene.evaluate")
    scene_motion = evaluate.evaluate_plan(plan, library)
    poses = eng.scene_poses(scene_motion)
    rigs = {pid: rt.solve_rig(obj) for pid, obj in copies.items()}
    return eng.retarget_play(poses, rigs, ball=scene_motion.ball), poses


def _copies(plan):
    coll = bpy.data.collections[f"Play: {plan_name(plan)}"]
    return {o["mg_player"]: o for o in coll.all_objects
            if o.get("mg_role") == "rig" and o.get("mg_character_source")}


def plan_name(plan):
    return (plan.get("diagram") or {}).get("name") or plan.get("name") or "Play"


@pytest.mark.parametrize("which", RIGS)
def test_play_on_rig(mg, library, plan, which, rigify_file, shared_mocap):
    rt = mg("blender_io.retarget")
    metrics = mg("motion_grammar_addon.retarget.metrics")
    ball_mod = mg("motion_grammar_addon.retarget.ball")
    scene = bpy.context.scene
    source = _source(mg, which, rigify_file, shared_mocap, library)
    rt.assign(scene, "*", source)
    mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    copies = _copies(plan)
    assert set(copies) == {p["id"] for p in plan["players"]}
    for pid, obj in copies.items():
        assert pid in obj.name
        ad = obj.animation_data
        assert ad.action is not None and ad.action.name == f"{plan_name(plan)}|{pid}"
        assert ad.action_slot is not None
        assert not ad.nla_tracks                                    # one action, no strips
    out, poses = _retarget(mg, library, plan, scene, copies)
    frames = [0, 17, 60, plan["frame_count"] - 1]
    for pid, obj in copies.items():
        res = out.results[pid]
        got, names = _evaluated_heads(obj, [1 + f for f in frames])
        # every solved bone; on the Rigify rig (driven through its controls, the face and
        # fingers following the head and hands by the rig's own constraints) the body's
        keep = [k for k, n in enumerate(names) if n in res.rig.bones
                and (which != "rigify" or res.rig.index(n) in res.roles.values())]
        want = res.heads[frames][:, [res.rig.index(names[k]) for k in keep]]
        assert np.abs(got[:, keep] - want).max() < 1e-3, (pid, np.abs(got[:, keep] - want).max())
        src = out.sources[pid]
        if which == "rigify":
            # the generated rig is driven through its FK controls (IK/FK switched to FK),
            # constraints live: measure through the deform bones Blender evaluates
            assert res.rig.bones == [b for b in res.rig.bones if b.startswith("DEF-")
                                     or b == "root"]
            keyed = _keyed_bones(obj.animation_data.action)
            assert {"torso", "upper_arm_fk.L", "forearm_fk.R", "thigh_fk.L", "shin_fk.R",
                    "head"} <= keyed and not any(b.startswith("DEF-") for b in keyed)
            assert obj.pose.bones["upper_arm_parent.L"]["IK_FK"] == 1.0
            template = bpy.data.objects[obj["mg_character_source"]]
            assert [c.mute for pb in obj.pose.bones for c in pb.constraints] == \
                [c.mute for pb in template.pose.bones for c in pb.constraints]   # as generated
        if which == "rigify-deform":
            # keyed on the deform bones, hung from each other, every constraint muted (as a
            # game export sees the rig); the choice is stored with the assignment
            keyed = _keyed_bones(obj.animation_data.action)
            assert keyed and all(b.startswith("DEF-") or b == "root" for b in keyed)
            assert {"DEF-spine", "DEF-upper_arm.L", "DEF-thigh.R", "DEF-foot.L"} <= keyed
            assert all(c.mute for pb in obj.pose.bones for c in pb.constraints)
            assert not obj.get("mg_rigify_fk")
            for b in obj.data.bones:
                if b.name.startswith("DEF-") and b.parent is not None:
                    assert b.parent.name.startswith("DEF-") or b.parent.parent is None, b.name
            assert rt.assignments(scene)["*"].controls is False
            assert json.loads(scene["mg_characters"])["*"]["controls"] is False
        # every measure on the baked scene: Blender's evaluated bones at every frame
        res = _evaluated_result(obj, res, range(1, plan["frame_count"] + 1))
        free, locked = metrics.direction_errors(src, out.source_names, res)
        assert np.median(free) <= 1.0 and np.percentile(free, 95) <= 3.0 or which == "cmu" \
            and np.median(free) <= 1.0, (which, pid, np.median(free), np.percentile(free, 95))
        root = np.asarray(next(p for p in plan["players"] if p["id"] == pid)["root_path"])
        assert metrics.hips_path_error(res, root) <= 0.01
        drift = metrics.foot_drift(res)
        assert len(drift) and drift.max() <= 0.015, (which, pid, drift.max())   # every contact
        assert metrics.penetration(res.heads, res.roles, res.sole) <= 0.005
    sp, tp = [], []
    for pid, res in out.results.items():
        a, b = ball_mod.source_palms(out.sources[pid], out.source_names), ball_mod.target_palms(res)
        sp.append((a["L"], a["R"]))
        tp.append((b["L"], b["R"]))
    err = metrics.ball_hand_error(out.ball_source, out.ball, sp, tp)
    assert len(err) > 10 and err.max() <= 0.03
    # the ball object in the scene follows the target hands
    ball = next(o for o in bpy.data.collections[f"Play: {plan_name(plan)}"].all_objects
                if o.get("mg_role") == "ball")
    scene.frame_set(1 + 40)
    assert np.linalg.norm(np.array(ball.matrix_world.translation) - out.ball[40]) < 1e-4


def test_update_keeps_characters(mg, library, plan):
    """A second apply (Update, re-synthesis) keeps the assignment and replaces the copies."""
    rt = mg("blender_io.retarget")
    scene = bpy.context.scene
    obj = rs.named_armature("MixamoGuy", "mixamo", seed=1)
    rt.assign(scene, "offense", rt.CharacterSource(object=obj.name))
    play = mg("blender_io.play")
    play.build_play(plan, library, scene, frame_camera=False)
    first = {pid: o.name for pid, o in _copies(plan).items()}
    play.build_play(plan, library, scene, frame_camera=False)
    again = {pid: o.name for pid, o in _copies(plan).items()}
    offense = {p["id"] for p in plan["players"] if p["team"] == "offense"}
    assert set(first) == set(again) == offense
    # a re-synthesised plan of the same play (the defender elsewhere) keeps the characters
    import copy
    other = copy.deepcopy(plan)
    d1 = next(p for p in other["players"] if p["id"] == "D1")
    for c in d1["clips"]:
        c["x"] += 0.6
    for row in d1["root_path"]:
        row[0] += 0.6
    play.build_play(other, library, scene, frame_camera=False)
    assert set(_copies(other)) == offense
    assert len([o for o in bpy.data.objects if o.get("mg_character_source")]) == len(offense)
    # the defender is still the add-on's own mannequin with its NLA track
    coll = bpy.data.collections[f"Play: {plan_name(plan)}"]
    d1 = next(o for o in coll.all_objects if o.get("mg_player") == "D1" and o.get("mg_role") == "rig")
    assert d1.get("mg_character_source") is None and d1.animation_data.nla_tracks
    rt.assign(scene, "offense", None)
    play.build_play(plan, library, scene, frame_camera=False)
    assert not _copies(plan)


def _validate(path: Path) -> dict:
    node = shutil.which("node")
    assert node and (VALIDATOR.parent / "node_modules" / "gltf-validator").is_dir(), \
        "run make setup (installs the Khronos gltf-validator into tools/gltf)"
    res = subprocess.run([node, str(VALIDATOR), str(path)], capture_output=True, text=True,
                         timeout=300)
    return json.loads(res.stdout.splitlines()[-1])


def _take_actions(play: str, players) -> dict[str, list]:
    """player -> the imported actions of its own take or animation (``<play>|<player>``)."""
    return {pid: [a for a in bpy.data.actions if f"{play}|{pid}" in a.name] for pid in players}


def _reimported_heads(path: Path, fmt: str, frames, names_by_player, play: str):
    """Per player the deform joints of its re-imported armature playing its own take."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.context.scene.render.fps = 30
    if fmt == "glb":
        bpy.ops.import_scene.gltf(filepath=str(path))
    else:
        # takes start at time 0; the importer's default offset puts them back at frame 1
        bpy.ops.import_scene.fbx(filepath=str(path))
    arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    takes = _take_actions(play, names_by_player)
    out = {}
    for obj in arms:
        bones = {b.name for b in obj.data.bones}
        pid = next((p for p, names in names_by_player.items() if set(names) <= bones
                    and p in obj.name), None)
        if pid is None:
            continue
        mine = [a for a in takes[pid] if fmt == "glb" or a.name.startswith(obj.name + "|")]
        assert mine, (fmt, obj.name, [a.name for a in bpy.data.actions][:20])
        ad = obj.animation_data or obj.animation_data_create()
        for t in ad.nla_tracks:
            t.mute = True
        ad.action = mine[0]
        if mine[0].slots:
            ad.action_slot = mine[0].slots[0]
        heads = {}
        for f in frames:
            bpy.context.scene.frame_set(int(f))
            ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
            m = np.array(ev.matrix_world)
            heads[f] = np.array([np.array(ev.pose.bones[n].head) for n in names_by_player[pid]]) \
                @ m[:3, :3].T + m[:3, 3]
        out[pid] = heads
    return out, arms


@pytest.mark.parametrize("which", ["rigify", "unreal"])
def test_export_reimport(mg, library, plan, which, rigify_file, shared_mocap, tmp_path):
    rt = mg("blender_io.retarget")
    export = mg("blender_io.export")
    scene = bpy.context.scene
    rt.assign(scene, "*", _source(mg, which, rigify_file, shared_mocap, library))
    play = mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    copies = _copies(plan)
    frames = [1, 30, 75]
    names = {pid: [b.name for b in o.data.bones if b.use_deform] for pid, o in copies.items()}
    baked = {}
    for pid, obj in copies.items():
        heads, all_names = _evaluated_heads(obj, frames)
        pick = [all_names.index(n) for n in names[pid]]
        baked[pid] = {f: heads[i][pick] for i, f in enumerate(frames)}
    files = {fmt: export.export_play(play.play, tmp_path / f"play.{fmt}", fmt, scene)[0]
             for fmt in ("glb", "fbx")}
    report = _validate(files["glb"])
    assert report["errors"] == 0, report
    assert report["animations"] == len(copies)
    for fmt, path in files.items():
        got, arms = _reimported_heads(path, fmt, frames, names, play.play)
        assert set(got) == set(copies), (fmt, [a.name for a in arms])
        for pid in copies:
            worst = max(np.abs(got[pid][f] - baked[pid][f]).max() for f in frames)
            assert worst < 1e-3, (fmt, pid, worst)
        # one animation (glTF) / take (FBX) per player, each named after its action
        takes = {a.name.split("|", 1)[1] if fmt == "fbx" else a.name for a in bpy.data.actions}
        assert {f"{play.play}|{pid}" for pid in copies} <= takes
        assert len({t for t in takes if t.startswith(f"{play.play}|")}) == len(copies), takes


@pytest.mark.parametrize("fmt", ["glb", "fbx"])
def test_export_per_player_files(mg, library, plan, fmt, tmp_path):
    """One file per player, each with that player's rig and its one animation or take."""
    rt = mg("blender_io.retarget")
    export = mg("blender_io.export")
    scene = bpy.context.scene
    rt.assign(scene, "offense", rt.CharacterSource(
        object=rs.named_armature("Mannequin", "unreal", scale=1.1, seed=4).name))
    play = mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    players = [p["id"] for p in plan["players"]]
    files = export.export_play(play.play, tmp_path / f"play.{fmt}", fmt, scene, per_player=True)
    assert sorted(f.name for f in files) == sorted(f"play_{pid}.{fmt}" for pid in players)
    for pid, path in zip(sorted(players), sorted(files)):
        bpy.ops.wm.read_homefile(use_empty=True)
        if fmt == "glb":
            bpy.ops.import_scene.gltf(filepath=str(path))
        else:
            bpy.ops.import_scene.fbx(filepath=str(path))
        arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
        assert len(arms) == 1 and pid in arms[0].name, [a.name for a in arms]
        names = {a.name.split("|", 1)[1] if fmt == "fbx" else a.name for a in bpy.data.actions}
        assert len(names) == 1 and pid in next(iter(names)), names


def test_unmappable_rig_changes_nothing(mg, library, plan):
    rt = mg("blender_io.retarget")
    errors = mg("motion_grammar_addon.retarget")
    scene = bpy.context.scene
    crane = rs.unmappable_armature()
    rt.assign(scene, "*", rt.CharacterSource(object=crane.name))
    before = sorted(o.name for o in bpy.data.objects)
    with pytest.raises(errors.RetargetError) as info:
        mg("blender_io.play").build_play(plan, library, scene, with_court=False,
                                         frame_camera=False)
    text = str(info.value)
    assert "Crane" in text and "hips" in text and "bone map" in text
    assert info.value.report is not None and "hips" in info.value.report.unmapped
    assert sorted(o.name for o in bpy.data.objects) == before
    assert bpy.data.collections.get(f"Play: {plan_name(plan)}") is None


def test_missing_file_and_wrong_object(mg, library, plan, rigify_file, tmp_path):
    rt = mg("blender_io.retarget")
    errors = mg("motion_grammar_addon.retarget")
    scene = bpy.context.scene
    before = len(bpy.data.objects)
    rt.assign(scene, "*", rt.CharacterSource(file=str(tmp_path / "nowhere.fbx")))
    with pytest.raises(errors.RetargetError, match="does not exist"):
        mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    rt.assign(scene, "*", rt.CharacterSource(file=str(rigify_file), object="Nobody"))
    with pytest.raises(errors.RetargetError) as info:
        mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    assert "Nobody" in str(info.value) and "HumanRig" in str(info.value)
    assert len(bpy.data.objects) == before                  # the file's objects went again


def test_bone_map_completes_a_rig(mg, library, plan, tmp_path):
    """A studio rig with its own names is refused, then mapped with a JSON map."""
    rt = mg("blender_io.retarget")
    errors = mg("motion_grammar_addon.retarget")
    obj = rs.named_armature("Studio", "mixamo", seed=5)
    studio = {}
    for b in list(obj.data.bones):
        new = "jnt_" + b.name.split(":")[-1][::-1]
        studio[b.name.split(":")[-1]] = new
        b.name = new
    scene = bpy.context.scene
    rt.assign(scene, "*", rt.CharacterSource(object=obj.name))
    with pytest.raises(errors.RetargetError):
        mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    sys.path.insert(0, str(REPO / "tests"))
    import retarget_rigs
    roles = {r: studio[n] for r, n in retarget_rigs.MIXAMO.items()}
    path = tmp_path / "studio.json"
    path.write_text(json.dumps({"roles": roles}))
    rt.assign(scene, "*", rt.CharacterSource(object=obj.name, map=str(path)))
    mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    assert len(_copies(plan)) == len(plan["players"])


def test_batch_render_rigs_and_exports(library, plan, rigify_file, tmp_path):
    plan_path = tmp_path / "line.plan.json"
    plan_path.write_text(json.dumps(plan))
    out = tmp_path / "out"
    args = [sys.executable, str(REPO / "batch_render.py"), "--plan", str(plan_path),
            "--out", str(out), "--no-video", "--rig", f"offense={rigify_file}:HumanRig",
            "--rig", f"D1={rigify_file}", "--export", "glb", "--export", "fbx",
            "--allow-infeasible"]        # the test plan is not synthesised (idle stretches)
    res = subprocess.run(["timeout", "600", *args], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-1500:] + res.stderr[-2500:]
    assert (out / "line.glb").stat().st_size > 1000 and (out / "line.fbx").stat().st_size > 1000
    assert _validate(out / "line.glb")["errors"] == 0
    bpy.ops.wm.open_mainfile(filepath=str(out / "line.blend"))
    copies = [o.name for o in bpy.data.objects if o.get("mg_character_source")]
    assert sorted(copies) == sorted(f"{p['id']} HumanRig" for p in plan["players"])
    bad = subprocess.run(["timeout", "300", *args[:6], "--rig", str(tmp_path / "missing.glb")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and "missing.glb" in bad.stderr


def test_character_operators(mg, library, plan):
    """The Characters panel's operators: a refused rig stores nothing; an accepted one is
    stored and the stored play is rebuilt on it; Clear puts the mannequins back."""
    assert hasattr(bpy.types, "MOTION_GRAMMAR_OT_character_assign")
    assert hasattr(bpy.types, "MOTIONGRAMMAR_PT_characters")
    rt = mg("blender_io.retarget")
    panel = mg("panels.characters_panel")
    scene = bpy.context.scene
    mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    crane = rs.unmappable_armature()
    with pytest.raises(RuntimeError, match="cannot retarget"):
        bpy.ops.motion_grammar.character_assign(target="*", source='SCENE',
                                                object_name=crane.name)
    assert rt.assignments(scene) == {} and not _copies(plan)
    guy = rs.named_armature("MixamoGuy", "mixamo", seed=2)
    assert bpy.ops.motion_grammar.character_assign(target="A2", source='SCENE',
                                                   object_name=guy.name) == {'FINISHED'}
    assert list(_copies(plan)) == ["A2"]
    assert panel.assignment_lines(scene) == [("A2", "A2: MixamoGuy")]
    assert bpy.ops.motion_grammar.character_clear(target="A2") == {'FINISHED'}
    assert not _copies(plan) and panel.assignment_lines(scene) == []


@pytest.mark.parametrize("fmt", ["fbx", "glb"])
def test_character_from_fbx_and_glb_file(mg, library, plan, fmt, tmp_path):
    """A character downloaded as .fbx or .glb (here: a Mixamo-named rig written by Blender's
    exporters, so the importers' axis and bone-orientation changes apply) is loaded, copied
    per player and retargeted; the evaluated rig equals the engine's retarget."""
    rt = mg("blender_io.retarget")
    metrics = mg("motion_grammar_addon.retarget.metrics")
    obj = rs.named_armature("Downloaded", "mixamo", scale=0.95, seed=7)
    obj.select_set(True)
    path = tmp_path / f"character.{fmt}"
    if fmt == "fbx":
        bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True,
                                 object_types={'ARMATURE'}, add_leaf_bones=False)
    else:
        bpy.ops.export_scene.gltf(filepath=str(path), export_format='GLB', use_selection=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    rt.assign(scene, "offense", rt.CharacterSource(file=str(path)))
    mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    copies = _copies(plan)
    assert set(copies) == {p["id"] for p in plan["players"] if p["team"] == "offense"}
    out, _ = _retarget(mg, library, plan, scene, copies)
    for pid, obj in copies.items():
        res = out.results[pid]
        got, names = _evaluated_heads(obj, [1, 40])
        want = res.heads[[0, 39]][:, [res.rig.index(n) for n in names]]
        assert np.abs(got - want).max() < 1e-3
        free, _ = metrics.direction_errors(out.sources[pid], out.source_names, res)
        assert np.median(free) <= 1.0 and np.percentile(free, 95) <= 3.0


def test_keep_nla_strips_option_survives_update(mg, library, plan):
    """Keep NLA Strips: one strip per player instead of the active action; the choice and the
    assignment survive a rebuild (Update); switching back gives the action again."""
    rt = mg("blender_io.retarget")
    scene = bpy.context.scene
    play = mg("blender_io.play")
    play.build_play(plan, library, scene, frame_camera=False)
    guy = rs.named_armature("MixamoGuy", "mixamo", seed=2)
    assert bpy.ops.motion_grammar.character_assign(target="offense", source='SCENE',
                                                   object_name=guy.name) == {'FINISHED'}
    assert bpy.ops.motion_grammar.character_strips(keep=True) == {'FINISHED'}
    for rebuild in range(2):               # the operator's rebuild, then an Update
        copies = _copies(plan)
        assert set(copies) == {p["id"] for p in plan["players"] if p["team"] == "offense"}
        for pid, obj in copies.items():
            ad = obj.animation_data
            strips = [s for t in ad.nla_tracks for s in t.strips]
            assert ad.action is None and len(strips) == 1
            assert strips[0].action.name == f"{plan_name(plan)}|{pid}"
            assert strips[0].action_slot is not None
        play.build_play(plan, library, scene, frame_camera=False)
    assert rt.keep_strips(scene)
    assert bpy.ops.motion_grammar.character_strips(keep=False) == {'FINISHED'}
    for pid, obj in _copies(plan).items():
        assert obj.animation_data.action.name == f"{plan_name(plan)}|{pid}"
        assert not obj.animation_data.nla_tracks


def test_assigning_a_character_is_one_undo_step(mg, library, plan):
    """Headless bpy runs undo (measured on 4.5 and 5.0: ``ed.undo_push`` and ``ed.undo``
    work in background mode): one undo after Assign Character restores the play as it was."""
    rt = mg("blender_io.retarget")
    scene = bpy.context.scene
    mg("blender_io.play").build_play(plan, library, scene, frame_camera=False)
    guy = rs.named_armature("MixamoGuy", "mixamo", seed=2)
    bpy.ops.ed.undo_push(message="before assigning")
    before = sorted(o.name for o in bpy.data.objects)
    # as a button press does: the operator pushes its one undo step ('EXEC_DEFAULT', undo)
    assert bpy.ops.motion_grammar.character_assign('EXEC_DEFAULT', True, target="*",
                                                   source='SCENE',
                                                   object_name=guy.name) == {'FINISHED'}
    assert len(_copies(plan)) == len(plan["players"])
    assert bpy.ops.ed.undo() == {'FINISHED'}
    scene = bpy.context.scene                      # undo reloads the data: fresh references
    assert sorted(o.name for o in bpy.data.objects) == before
    assert rt.assignments(scene) == {} and not _copies(plan)
    assert bpy.ops.ed.redo() == {'FINISHED'}
    assert len(_copies(plan)) == len(plan["players"])


def test_rigify_solver_copy_evaluates_like_the_rig(mg, rigify_file):
    """The FK solve's pruned copy keeps only what the controls' deform and measured bones
    depend on, and those bones evaluate exactly as on the full rig, in any pose."""
    rt = mg("blender_io.retarget")
    rigify = mg("blender_io.rigify")
    eng = mg("motion_grammar_addon.retarget.rigify")
    scene = bpy.context.scene
    template = rt.load_template(rt.CharacterSource(file=str(rigify_file), object="HumanRig"), scene)
    coll = bpy.data.collections.new("Play: solver")
    scene.collection.children.link(coll)
    obj = rt.make_player(template, "A1", "offense", "solver", coll, "rigify_deform",
                         rigify_fk=True)
    for bone, prop, value in eng.FK_SWITCHES:
        obj.pose.bones[bone][prop] = value
    bpy.context.view_layer.update()
    pairs = eng.fk_pairs([b.name for b in obj.pose.bones])
    controls = [c for _, c, _ in pairs] + ["root"]
    seeds = set(controls) | {b for d, _, m in pairs for b in (d, m)}
    copy = rigify.solver_copy(obj, seeds)
    assert len(copy.pose.bones) < 0.3 * len(obj.pose.bones)
    assert eng.fk_pairs([b.name for b in copy.pose.bones]) == pairs
    rng = np.random.default_rng(7)
    for _ in range(3):
        for rig in (obj, copy):
            for c in controls:
                rig.pose.bones[c].rotation_mode = 'QUATERNION'
        quats = {c: np.r_[1.0, rng.normal(0, 0.25, 3)] for c in controls}
        moves = {c: rng.normal(0, 0.1, 3) for c in ("torso", "root")}
        for rig in (obj, copy):
            for c, q in quats.items():
                rig.pose.bones[c].rotation_quaternion = q / np.linalg.norm(q)
            for c, v in moves.items():
                rig.pose.bones[c].location = v
            rig.update_tag()
        bpy.context.view_layer.update()
        for _, _, m in pairs:
            assert np.abs(np.array(obj.pose.bones[m].matrix)
                          - np.array(copy.pose.bones[m].matrix)).max() < 1e-5, m
    name = copy.name
    rigify.drop_solver_copy(copy)
    assert name not in bpy.data.objects
