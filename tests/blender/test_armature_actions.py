"""Engine FK and the Blender armature agree on real capture from each data set (< 1 mm)."""

from __future__ import annotations

import bpy
import numpy as np
import pytest

DATASETS = ("snu", "cmu_mb2", "cmu16")


def _court_motion(engine, path, unit):
    from importlib import import_module

    units = import_module(engine.__name__ + ".motion.units")
    return units.to_court_frame(engine.motion.read_bvh(path), unit)


@pytest.mark.parametrize("dataset", DATASETS)
def test_blender_pose_matches_engine_fk(dataset, mocap_files, engine, mg):
    armature, actions = mg("blender_io.armature"), mg("blender_io.actions")
    fk = mg("motion_grammar_addon.motion.fk")
    path, unit = mocap_files[dataset]
    motion = _court_motion(engine, path, unit)
    rig = armature.build_armature(motion.skeleton, f"Rig_{dataset}")
    action, slot = actions.write_motion_action(motion, f"clip_{dataset}", frame_start=1)
    actions.assign_action(rig, action, slot)

    expected = fk.forward_kinematics(motion)
    frames = np.unique(np.linspace(0, motion.num_frames - 1, 7).astype(int))
    worst = 0.0
    for f in frames:
        bpy.context.scene.frame_set(int(f) + 1)
        got = armature.evaluated_joint_positions(rig)
        worst = max(worst, float(np.abs(got - expected[f]).max()))
    assert worst < 1e-3, f"{dataset}: max joint error {worst * 1000:.3f} mm"
    # the motion really moves: a rest-pose rig would be far off
    assert np.abs(expected[frames[-1]] - expected[frames[0]]).max() > 0.05


def test_action_is_slotted_with_bulk_keys(mocap_files, engine, mg):
    armature, actions, compat = mg("blender_io.armature"), mg("blender_io.actions"), mg("blender_io.compat")
    motion = _court_motion(engine, *mocap_files["snu"]).slice(0, 59)
    rig = armature.build_armature(motion.skeleton)
    action, slot = actions.write_motion_action(motion, "snu60", frame_start=10)
    assert slot.target_id_type == 'OBJECT'
    curves = compat.action_fcurves(action, slot)
    # 4 quaternion curves per joint + 3 root location curves
    assert len(curves) == 4 * motion.skeleton.num_joints + 3
    assert all(len(fc.keyframe_points) == 60 for fc in curves)
    assert tuple(action.frame_range) == (10.0, 69.0)
    assert {kp.interpolation for kp in curves[0].keyframe_points} == {'LINEAR'}
    # one channel group per bone, every curve in its bone's group
    for fc in curves:
        assert fc.group is not None and f'pose.bones["{fc.group.name}"]' in fc.data_path
    # slot fits an NLA strip on the rig (needs an evaluated rig: build_armature updated it)
    ad = rig.animation_data_create()
    strip = ad.nla_tracks.new().strips.new("snu60", 10, action)
    strip.action_slot = slot
    assert strip.action_slot == slot


def test_rig_rest_pose_and_rolls(mocap_files, engine, mg):
    armature = mg("blender_io.armature")
    for dataset in DATASETS:
        motion = _court_motion(engine, *mocap_files[dataset])
        rig = armature.build_armature(motion.skeleton, f"Rest_{dataset}")
        frames = armature.rest_frames(motion.skeleton)
        back = armature.armature_rest_frames(rig)
        np.testing.assert_allclose(back.heads, frames.heads, atol=1e-5)
        np.testing.assert_allclose(back.rotations, frames.rotations, atol=1e-5)
        # every bone has a length and its Z axis is never pointing down (roll toward up/front)
        lengths = np.linalg.norm(back.tails - back.heads, axis=1)
        assert lengths.min() > 1e-3
        z_axes = back.rotations[:, :, 2]
        assert np.all(z_axes[:, 2] > -1e-6) or np.all(z_axes @ np.array([0, -1.0, 1.0]) > -1e-6)
        # bones with one child point at that child
        for j in range(motion.skeleton.num_joints):
            kids = motion.skeleton.children(j)
            if len(kids) == 1 and np.linalg.norm(motion.skeleton.offsets[kids[0]]) > 1e-3:
                d = frames.heads[kids[0]] - frames.heads[j]
                y = frames.rotations[j][:, 1]
                assert np.dot(d / np.linalg.norm(d), y) > 0.999


def test_placed_motion_starts_at_target(mocap_files, engine, mg):
    armature, actions = mg("blender_io.armature"), mg("blender_io.actions")
    fk = mg("motion_grammar_addon.motion.fk")
    facing = mg("motion_grammar_addon.motion.facing")
    motion = _court_motion(engine, *mocap_files["snu"]).slice(100, 160)
    rig = armature.build_armature(motion.skeleton)
    action, slot = actions.write_motion_action(motion, "placed", place=(2.0, -3.0, np.pi / 2))
    actions.assign_action(rig, action, slot)
    bpy.context.scene.frame_set(1)
    got = armature.evaluated_joint_positions(rig)
    assert np.allclose(got[0, :2], (2.0, -3.0), atol=1e-4)
    heading = facing.heading_angles(motion.skeleton, got[None])[0]
    assert abs(np.angle(np.exp(1j * (heading - np.pi / 2)))) < 1e-3
    # the shape of the pose is unchanged: pairwise joint distances as in the engine FK
    ref = fk.forward_kinematics(motion)[0]
    dist = lambda p: np.linalg.norm(p[:, None] - p[None], axis=-1)  # noqa: E731
    assert np.abs(dist(got) - dist(ref)).max() < 1e-3
