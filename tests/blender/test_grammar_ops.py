"""Grammar operators on a real armature: Validate Sequence, Suggest Next Action, Append Action.

The rig and the library clips are made from real SNU capture; strips carry terminals in their
names (``terminal|clip``) exactly as the NLA writer names them.
"""

from __future__ import annotations

import math
from importlib import import_module

import bpy
import pytest


@pytest.fixture()
def rig_with_library(engine, mg, mocap_files):
    armature, actions = mg("blender_io.armature"), mg("blender_io.actions")
    units = import_module(engine.__name__ + ".motion.units")
    path, unit = mocap_files["snu"]
    motion = units.to_court_frame(engine.motion.read_bvh(path), unit)
    rig = armature.build_armature(motion.skeleton, "Player_A1")
    scene = bpy.context.scene
    lib = scene.motion_grammar_library
    for k, terminal in enumerate(["run", "catch", "dribble", "dribble", "shoot", "guard"]):
        clip_motion = motion.slice(10 * k, 10 * k + 11)
        action, _slot = actions.write_motion_action(clip_motion, f"clip_{k}", frame_start=1)
        clip = lib.clips.add()
        clip.name = f"s_003_1_1:{10 * k}-{10 * k + 11}"
        clip.terminal = terminal
        clip.length = 12
        clip.action = action
    bpy.context.view_layer.objects.active = rig
    rig.select_set(True)
    return rig


def _strip_names(mg, rig):
    return [s.name for s in mg("blender_io.sequence").strip_sequence(rig)]


def test_append_validate_and_suggest(rig_with_library, mg):
    ops = mg("operators.grammar_ops")
    rig = rig_with_library
    scene = bpy.context.scene
    gp = scene.motion_grammar_grammar
    assert bpy.ops.motion_grammar.append_action(terminal="run") == {'FINISHED'}
    assert bpy.ops.motion_grammar.append_action(terminal="catch") == {'FINISHED'}
    assert mg("blender_io.sequence").action_string(rig) == ["run", "catch"]
    strips = mg("blender_io.sequence").strip_sequence(rig)
    assert strips[1].frame_start == strips[0].frame_end + 1
    assert all(s.action_slot is not None for s in strips)

    # the thesis appendix wants a pass or a shot after a catch; the shipped grammar lets a
    # player's part end with the ball held
    gp.grammar = "basketball_appendix"
    assert bpy.ops.motion_grammar.validate_sequence() == {'FINISHED'}
    assert not gp.valid and gp.fail_index == 2 and "incomplete" in gp.message
    gp.grammar = "basketball"
    assert bpy.ops.motion_grammar.validate_sequence() == {'FINISHED'}
    assert gp.valid and gp.complete and gp.checked_sequence == "run catch"
    assert bpy.ops.motion_grammar.suggest_next() == {'FINISHED'}
    suggested = {s.name: s.clips for s in gp.suggestions}
    assert set(suggested) == {"pivot_left", "pivot_right", "dribble", "pass", "shoot", "layup"}
    assert suggested["dribble"] == 2 and suggested["shoot"] == 1 and suggested["pass"] == 0

    assert bpy.ops.motion_grammar.append_action(terminal="dribble") == {'FINISHED'}
    assert bpy.ops.motion_grammar.append_action(terminal="dribble") == {'FINISHED'}
    names = _strip_names(mg, rig)
    assert names[2] != names[3]  # a second dribble uses the other dribble clip
    assert bpy.ops.motion_grammar.append_action(terminal="shoot") == {'FINISHED'}
    assert bpy.ops.motion_grammar.validate_sequence() == {'FINISHED'}
    assert gp.valid and gp.complete and gp.checked_sequence == "run catch dribble dribble shoot"
    assert bpy.ops.motion_grammar.suggest_next() == {'FINISHED'}
    # the shipped grammar lets the shooter move on after the shot (Attacks -> Ball Shoot Moves),
    # but no ball action may follow it; the thesis appendix allows nothing at all
    assert {s.name for s in gp.suggestions} == {"idle", "run", "screen", "walk"}
    gp.grammar = "basketball_appendix"
    assert bpy.ops.motion_grammar.suggest_next() == {'FINISHED'}
    assert len(gp.suggestions) == 0


def test_validate_names_the_breaking_strip(rig_with_library, mg):
    ops = mg("operators.grammar_ops")
    rig = rig_with_library
    gp = bpy.context.scene.motion_grammar_grammar
    for t in ("run", "catch", "guard"):
        assert bpy.ops.motion_grammar.append_action(terminal=t) == {'FINISHED'}
    assert bpy.ops.motion_grammar.validate_sequence() == {'FINISHED'}
    assert not gp.valid and gp.fail_index == 2 and "action 3 'guard'" in gp.message
    selected = [s.select for s in mg("blender_io.sequence").strip_sequence(rig)]
    assert selected == [False, False, True]
    assert bpy.ops.motion_grammar.suggest_next() == {'FINISHED'}
    assert len(gp.suggestions) == 0
    # the same strips are a valid defense string once the rig says it is a defender
    mg("blender_io.sequence").strip_sequence(rig)[1].mute = True  # catch no longer counts
    rig["mg_team"] = "defense"
    assert bpy.ops.motion_grammar.validate_sequence() == {'FINISHED'}
    assert gp.valid and gp.message.startswith("S_D")


def test_bad_input_is_reported_and_changes_nothing(rig_with_library, mg):
    ops = mg("operators.grammar_ops")
    assert hasattr(bpy.types, "MOTIONGRAMMAR_PT_grammar")  # the sidebar panel is registered
    rig = rig_with_library
    gp = bpy.context.scene.motion_grammar_grammar
    with pytest.raises(RuntimeError, match="no clip of 'pass'"):
        bpy.ops.motion_grammar.append_action(terminal="pass")
    with pytest.raises(RuntimeError, match="not a terminal"):
        bpy.ops.motion_grammar.append_action(terminal="dunk")
    assert mg("blender_io.sequence").action_string(rig) == []
    gp.grammar = "volleyball"
    with pytest.raises(RuntimeError, match="shipped grammars"):
        bpy.ops.motion_grammar.validate_sequence()
    gp.grammar = "carry"
    gp.role = "actor"
    assert bpy.ops.motion_grammar.suggest_next() == {'FINISHED'}
    assert {s.name for s in gp.suggestions} == {"walk", "pickup"}


@pytest.fixture()
def rig_with_shipped_library(engine, mg):
    """A rig and four real clips of the shipped sample library (file set as the library)."""
    armature, actions = mg("blender_io.armature"), mg("blender_io.actions")
    library_pkg = import_module(engine.__name__ + ".library")
    path = library_pkg.default_library_path()
    library = library_pkg.load_library(path)
    rig = armature.build_armature(library.skeleton, "Player_A2")
    scene = bpy.context.scene
    lib = scene.motion_grammar_library
    lib.library_file = str(path)
    for terminal in ("run", "catch", "dribble", "shoot"):
        index = int(library.clips_of(terminal)[0])
        clip = library.clips[index]
        action, _slot = actions.write_motion_action(library.motion(index), clip.clip_id)
        item = lib.clips.add()
        item.name = clip.clip_id
        item.terminal = terminal
        item.length = clip.length
        item.action = action
    bpy.context.view_layer.objects.active = rig
    return rig, library


def test_appended_clips_continue_where_the_rig_stands(rig_with_shipped_library, mg):
    import numpy as np

    ops, armature, nla = mg("operators.grammar_ops"), mg("blender_io.armature"), mg("blender_io.nla")
    facing = mg("motion_grammar_addon.motion.facing")
    rig, library = rig_with_shipped_library
    scene = bpy.context.scene
    root = int(np.flatnonzero(np.asarray(library.skeleton.parents) < 0)[0])

    def stance(frame):
        scene.frame_set(frame)
        pos = armature.evaluated_joint_positions(rig)
        return pos[root, :2].copy(), float(facing.heading_angles(library.skeleton, pos[None])[0])

    for terminal in ("run", "catch", "dribble", "shoot"):
        assert bpy.ops.motion_grammar.append_action(terminal=terminal) == {'FINISHED'}
    strips = mg("blender_io.sequence").strip_sequence(rig)
    assert mg("blender_io.sequence").action_string(rig) == ["run", "catch", "dribble", "shoot"]
    assert scene.motion_grammar_grammar.valid
    assert strips[0].action == scene.motion_grammar_library.clips[0].action  # first: as captured
    for prev, nxt in zip(strips, strips[1:]):
        terminal, clip_id = nla.strip_clip(nxt)                       # a placed copy
        assert nxt.action is not prev.action and clip_id and nxt.name.startswith(terminal)
        end_xy, end_heading = stance(int(prev.frame_end))
        start_xy, start_heading = stance(int(nxt.frame_start))
        assert np.linalg.norm(end_xy - start_xy) < 0.02
        assert abs(math.remainder(end_heading - start_heading, math.tau)) < math.radians(3)
    # the scene range grows to show the appended strips
    assert scene.frame_end >= int(strips[-1].frame_end)
