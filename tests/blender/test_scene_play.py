"""Plans on rigged characters in real bpy: NLA strips, root on root_path, re-apply, bake, ball,
the Synthesize operator in background mode, and a tiny render that is looked at by the tests
(feet on the floor, ball in a hand)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "engine"))
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"


@pytest.fixture(scope="module")
def plan(mg, library):
    """A real plan from the synthesiser (short run) for the shipped Pass and Shoot play."""
    diagram = mg("motion_grammar_addon.tactics").load_diagram(PLAYS / "pass_and_shoot.json")
    synth = mg("motion_grammar_addon.synthesis")
    return synth.synthesize(diagram, library, "basketball", seed=3, time_limit=2.0,
                            chains=1).plan


@pytest.fixture(scope="module")
def line_plan(library):
    import scene_support
    return scene_support.line_plan(library)


def _rigs():
    return {o["mg_player"]: o for o in bpy.data.objects if o.get("mg_role") == "rig"}


def _evaluated(rig, names):
    ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
    world = np.array(ev.matrix_world)
    heads = np.array([np.array(ev.pose.bones[n].head) for n in names])
    return heads @ world[:3, :3].T + world[:3, 3]


@pytest.mark.parametrize("which", ["plan", "line_plan"])
def test_root_follows_root_path_and_matches_engine(mg, library, which, request):
    p = request.getfixturevalue(which)
    play = mg("blender_io.play")
    scene_poses = mg("motion_grammar_addon.scene.poses")
    result = play.build_play(p, library)
    engine_pos = scene_poses.world_poses(p, library)
    names = list(library.skeleton.names)
    rigs = _rigs()
    assert set(rigs) == {q["id"] for q in p["players"]}
    worst_root, worst_joint = 0.0, 0.0
    scene = bpy.context.scene
    for f in range(p["frame_count"]):
        scene.frame_set(result.frame_start + f)
        for q in p["players"]:
            pos = _evaluated(rigs[q["id"]], names)
            worst_root = max(worst_root, float(np.linalg.norm(pos[0, :2] - q["root_path"][f][:2])))
            worst_joint = max(worst_joint, float(np.abs(pos - engine_pos[q["id"]][f]).max()))
    print(f"{which}: root vs root_path max {worst_root * 100:.2f} cm, "
          f"Blender vs engine joints max {worst_joint * 1000:.3f} mm")
    assert worst_root < 0.05
    assert worst_joint < 0.001


def test_strips_one_track_per_player_named_and_explicit(mg, library, plan):
    mg("blender_io.play").build_play(plan, library)
    for q in plan["players"]:
        rig = _rigs()[q["id"]]
        tracks = [t for t in rig.animation_data.nla_tracks if t.name.startswith("MG ")]
        assert [t.name for t in tracks] == [f"MG {q['id']}"]
        strips = list(tracks[0].strips)
        assert len(strips) == len(q["clips"])
        for s, c in zip(strips, q["clips"]):
            assert s.name.split("|")[0] == c["terminal"]
            assert s.name.split("|")[1].split(":")[0] in c["clip_id"]
            assert s.frame_start == c["start_frame"] + 1
            assert s.blend_type == 'REPLACE' and s.action_slot is not None
            assert s.extrapolation in ('HOLD', 'HOLD_FORWARD')
        assert rig.name == q["id"]
        body = [o for o in rig.children if o.get("mg_role") == "body"]
        assert body and body[0].modifiers["Armature"].object == rig
        team = bpy.data.materials[f"MG Jersey {q['team']}"]
        assert team.name in [m.name for m in body[0].data.materials]
    assert bpy.data.collections.get("Play: Pass and Shoot") is not None or \
        any(c.name.startswith("Play: ") for c in bpy.data.collections)


def test_apply_again_replaces_tracks(mg, library, plan, line_plan):
    play = mg("blender_io.play")
    play.build_play(plan, library)
    counts = (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.meshes))
    play.build_play(plan, library)
    assert (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.meshes)) == counts
    for rig in _rigs().values():
        assert len([t for t in rig.animation_data.nla_tracks if t.name.startswith("MG ")]) == 1


def test_bake_play_gives_one_action_with_the_same_motion(mg, library, plan):
    play = mg("blender_io.play")
    nla = mg("blender_io.nla")
    result = play.build_play(plan, library)
    names = list(library.skeleton.names)
    scene = bpy.context.scene
    probe = [result.frame_start, result.frame_start + 17, result.frame_end]
    before = {}
    for f in probe:
        scene.frame_set(f)
        before[f] = {pid: _evaluated(r, names) for pid, r in _rigs().items()}
    baked = nla.bake_play(result.play, scene)
    assert set(baked) == set(_rigs())
    for pid, rig in _rigs().items():
        ad = rig.animation_data
        assert ad.action is not None and ad.action.name == baked[pid]
        assert ad.action_slot is not None
        assert all(t.mute for t in ad.nla_tracks if t.name.startswith("MG "))
    for f in probe:
        scene.frame_set(f)
        for pid, r in _rigs().items():
            assert np.abs(_evaluated(r, names) - before[f][pid]).max() < 1e-3


def test_ball_is_keyed_from_the_plan(mg, library, plan):
    result = mg("blender_io.play").build_play(plan, library)
    ball = bpy.data.objects[result.ball]
    scene = bpy.context.scene
    for f in (0, plan["frame_count"] // 2, plan["frame_count"] - 1):
        scene.frame_set(result.frame_start + f)
        assert np.allclose(np.array(ball.matrix_world.translation), plan["ball"][f], atol=1e-3)


def test_synthesize_operator_background_from_file(addon, mg):
    props = bpy.context.scene.motion_grammar_synthesis
    props.source = 'FILE'
    props.diagram_file = str(PLAYS / "pass_and_shoot.json")
    props.time_limit = 1.5
    props.chains = 1
    assert bpy.ops.motion_grammar.synthesize() == {'FINISHED'}
    nla = mg("blender_io.nla")
    plan = nla.stored_plan(bpy.context.scene)
    assert plan is not None and plan["format"] == "motion-grammar/plan@1"
    assert set(_rigs()) == {q["id"] for q in plan["players"]}
    assert "players" in props.status
    # Update: re-synthesise from the stored plan; tracks are replaced, not stacked
    n_objects = len(bpy.data.objects)
    assert bpy.ops.motion_grammar.synthesize_update() == {'FINISHED'}
    assert len(bpy.data.objects) == n_objects
    for rig in _rigs().values():
        assert len([t for t in rig.animation_data.nla_tracks if t.name.startswith("MG ")]) == 1
    assert bpy.ops.motion_grammar.bake_play() == {'FINISHED'}


def test_failed_synthesis_leaves_the_scene_unchanged(addon, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "motion-grammar/diagram@1", "name": "bad",
                               "court": "fiba-half", "players": [], "elements": [],
                               "typo": 1}))
    props = bpy.context.scene.motion_grammar_synthesis
    props.source = 'FILE'
    props.diagram_file = str(bad)
    before = (len(bpy.data.objects), len(bpy.data.actions))
    # an operator that reports an error raises in background mode, with the message
    with pytest.raises(RuntimeError, match="unknown key 'typo'"):
        bpy.ops.motion_grammar.synthesize()
    assert (len(bpy.data.objects), len(bpy.data.actions)) == before
    props.source = 'SKETCH'            # no Tactics board at all
    with pytest.raises(RuntimeError, match="Tactics"):
        bpy.ops.motion_grammar.synthesize()
    assert (len(bpy.data.objects), len(bpy.data.actions)) == before
    with pytest.raises(RuntimeError, match="press Synthesize first"):
        bpy.ops.motion_grammar.synthesize_update()
    assert (len(bpy.data.objects), len(bpy.data.actions)) == before
    assert bpy.context.scene.motion_grammar_synthesis.running is False


def test_cancelled_job_is_not_applied(mg, library):
    job_mod = mg("blender_io.synthesis_job")
    diagram = mg("motion_grammar_addon.tactics").load_diagram(PLAYS / "give_and_go.json")
    job = job_mod.SynthesisJob(job_mod.JobInputs(diagram=diagram, library=library,
                                                 time_limit=30.0, chains=1)).start()
    job.cancel()
    assert job.wait() == "cancelled"
    assert job.progress.elapsed < 10.0
    assert not _rigs()


def test_tiny_render_shows_players_on_the_floor(mg, library, plan, tmp_path):
    play = mg("blender_io.play")
    render = mg("blender_io.render")
    result = play.build_play(plan, library)
    scene = bpy.context.scene
    render.configure(scene, render.RenderOptions("workbench", (160, 90)))
    frames = render.render_frames(scene, tmp_path, "tiny", [result.frame_start, result.frame_end])
    assert all(f.is_file() and f.stat().st_size > 1000 for f in frames)
    # what the render shows: bodies stand on the floor (never sink into it; jumps are allowed)
    dg = bpy.context.evaluated_depsgraph_get()
    lowest: dict[str, list[float]] = {}
    highest: dict[str, list[float]] = {}
    for f in np.linspace(result.frame_start, result.frame_end, 9).astype(int):
        scene.frame_set(int(f))
        for body in (o for o in bpy.data.objects if o.get("mg_role") == "body"):
            ev = body.evaluated_get(dg)
            mesh = ev.to_mesh()
            co = np.empty(len(mesh.vertices) * 3)
            mesh.vertices.foreach_get("co", co)
            ev.to_mesh_clear()
            world = np.array(ev.matrix_world)
            z = (co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3])[:, 2]
            lowest.setdefault(body.name, []).append(float(z.min()))
            highest.setdefault(body.name, []).append(float(z.max()))
    for name in lowest:
        assert min(lowest[name]) > -0.12, (name, lowest[name])
        assert -0.08 < float(np.median(lowest[name])) < 0.12, (name, lowest[name])
        assert 1.0 < float(np.median(highest[name])) < 2.3, (name, highest[name])


def test_play_camera_keeps_every_player_and_the_ball_in_view(mg, library, plan):
    """The play camera is aimed from the evaluated scene (SceneMotion): every player's hips
    and the ball stay inside the frame on every frame, seen from the rigs Blender evaluates."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    result = mg("blender_io.play").build_play(plan, library)
    scene = bpy.context.scene
    cam = scene.camera
    assert cam is not None and cam.name == mg("blender_io.render").PLAY_CAMERA
    ball = bpy.data.objects[result.ball]
    worst = 0.0
    for f in range(result.frame_start, result.frame_end + 1, 3):
        scene.frame_set(f)
        points = [_evaluated(r, [r.pose.bones[0].name])[0] for r in _rigs().values()]
        points.append(np.array(ball.matrix_world.translation))
        for point in points:
            co = world_to_camera_view(scene, cam, Vector(point.tolist()))
            assert co.z > 0 and 0.0 <= co.x <= 1.0 and 0.0 <= co.y <= 1.0, (f, tuple(co))
            worst = max(worst, abs(co.x - 0.5), abs(co.y - 0.5))
    assert worst > 0.15          # framed, not a camera so far away that the play is a dot


def test_the_animators_own_camera_is_kept(mg, library, plan):
    """Synthesize frames the play only through a camera of its own: an animator's camera stays
    the scene camera, untouched, and the court is still built."""
    render = mg("blender_io.render")
    scene = bpy.context.scene
    own = bpy.data.objects.new("Animator Camera", bpy.data.cameras.new("Animator Camera"))
    scene.collection.objects.link(own)
    own.location = (1.0, -20.0, 4.0)
    scene.camera = own
    assert render.animator_camera(scene) == own
    mg("blender_io.play").build_play(plan, library, scene,
                                     frame_camera=render.animator_camera(scene) is None)
    assert scene.camera == own and tuple(own.location) == (1.0, -20.0, 4.0)
    assert bpy.data.objects.get(render.PLAY_CAMERA) is None
    assert mg("blender_io.court").court_object("broadcast_camera", scene) is not None


def test_synthesis_panel_and_operators_are_registered(addon, mg):
    for idname in ("MOTION_GRAMMAR_OT_synthesize", "MOTION_GRAMMAR_OT_synthesize_update",
                   "MOTION_GRAMMAR_OT_synthesize_cancel", "MOTION_GRAMMAR_OT_bake_play",
                   "MOTIONGRAMMAR_PT_synthesis"):
        assert hasattr(bpy.types, idname), idname
    panel = mg("panels.synthesis_panel")
    props = bpy.context.scene.motion_grammar_synthesis
    props.running, props.iteration, props.best_neg_log_p, props.elapsed = True, 120, 42.5, 3.0
    assert panel.status_lines(props) == ["Iteration 120", "Best -log P 42.5", "Elapsed 3.0 s"]
    props.running = False
    props.status = "done"
    assert panel.status_lines(props) == ["done"]
    # the Cancel operator only polls while a run is going
    assert not bpy.ops.motion_grammar.synthesize_cancel.poll()


def test_modal_poll_reports_progress_then_applies(addon, mg, library):
    """What the modal timer does, driven by hand (timers and modal handlers never run headless)."""
    ops = mg("operators.synthesis_ops")
    job_mod = mg("blender_io.synthesis_job")
    diagram = mg("motion_grammar_addon.tactics").load_diagram(PLAYS / "double_team.json")
    job = job_mod.SynthesisJob(job_mod.JobInputs(diagram=diagram, library=library,
                                                 time_limit=3.0, chains=2)).start()
    props = bpy.context.scene.motion_grammar_synthesis
    import time
    seen = []
    while True:
        state, text = ops.poll_into(job, props)
        seen.append((props.iteration, props.elapsed, text))
        if state != "running":
            break
        time.sleep(0.2)
    assert state in ("done", "cancelled") and job.result is not None
    assert seen[-1][1] > 0 and "iteration" in seen[-1][2] and "best -log P" in seen[-1][2]
    assert not _rigs()                                  # nothing applied while running
    summary = ops.apply_result(bpy.context, job)        # the main-thread apply step
    assert "players" in summary and set(_rigs()) == {p.id for p in diagram.players}


def test_synthesize_from_the_sketch_of_the_sample_blend(addon, mg):
    """The viewport road: the Tactics Grease Pencil sketch of the shipped sample .blend."""
    sample = REPO / "sample_blends" / "pass_and_shoot.blend"
    bpy.ops.wm.open_mainfile(filepath=str(sample))
    props = bpy.context.scene.motion_grammar_synthesis
    props.source = 'SKETCH'
    props.time_limit, props.chains = 1.5, 1
    assert bpy.ops.motion_grammar.synthesize() == {'FINISHED'}
    plan = mg("blender_io.nla").stored_plan(bpy.context.scene)
    assert {p["id"] for p in plan["players"]} == set(_rigs())
    assert bpy.context.scene.camera.name == "MG Play Camera"   # the court camera was replaced
    bpy.ops.wm.read_homefile(use_empty=True)
