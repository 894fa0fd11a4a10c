"""Engine ``Motion`` -> slotted Blender Action, keys written in bulk.

One Action per clip with one ``OBJECT`` slot, one layer, one keyframe strip and a channelbag
holding, per bone, ``rotation_quaternion`` (4 curves) and, for the root and any joint with
translation channels, ``location`` (3 curves). Keys are added with ``keyframe_points.add`` and
filled with ``foreach_set`` (no per-key Python), so this works the same on 4.5 and on 5.0,
where ``Action.fcurves`` is gone. The conversion from the engine's local quaternions is exact
(see ``armature.py``): ``p_j = C_j^-1 q_j C_j``, ``l_j = C_j^-1 (t_j - offset_j)``.

``placed_motion_arrays`` lets the NLA side (helper H) put a clip at a court position and
heading before writing it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import bpy
import numpy as np

from ..motion_grammar_addon.motion.rotations import matrix_to_quat, quat_conj, quat_mul
from . import armature as armature_mod

log = logging.getLogger(__name__)

_INTERPOLATION = {"CONSTANT": 0, "LINEAR": 1, "BEZIER": 2}
#: ``ActionChannelbagFCurves.new`` accepts ``group_name`` (Blender 5.0; not 4.5).
_NEW_TAKES_GROUP = "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions["new"].parameters


@dataclass(frozen=True)
class PoseChannels:
    """Blender pose channels of a motion: per-frame pose-bone quaternions and locations."""

    quaternions: np.ndarray          # (F, J, 4) w, x, y, z in each bone's rest frame
    locations: np.ndarray            # (F, J, 3) in each bone's rest frame
    moving: np.ndarray               # (J,) bool: joints whose location is keyed


def pose_channels(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
                  joint_translations: np.ndarray | None = None,
                  frames: armature_mod.RestFrames | None = None) -> PoseChannels:
    """Convert engine arrays (court frame, metres) to pose-bone channels, vectorised."""
    frames = frames or armature_mod.rest_frames(skeleton)
    rot = np.asarray(rotations, dtype=np.float64)
    num_frames, num_joints = rot.shape[:2]
    c = matrix_to_quat(frames.rotations)                       # (J, 4)
    quats = quat_mul(quat_mul(quat_conj(c)[None], rot), c[None])
    # hemisphere continuity so sub-frame interpolation never takes the long way round
    flip = np.einsum("fjk,fjk->fj", quats[1:], quats[:-1]) < 0.0
    sign = np.ones((num_frames, num_joints))
    if num_frames > 1:
        sign[1:] = np.cumprod(np.where(flip, -1.0, 1.0), axis=0)
    quats *= sign[..., None]
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    trans = np.broadcast_to(offsets, (num_frames, num_joints, 3)).copy()
    moving = np.zeros(num_joints, dtype=bool)
    if joint_translations is not None:
        jt = np.asarray(joint_translations, dtype=np.float64)
        has = ~np.all(np.isclose(jt, offsets[None]), axis=(0, 2))
        trans[:, has] = jt[:, has]
        moving |= has
    roots = np.flatnonzero(parents < 0)
    trans[:, roots[0]] = np.asarray(root_positions, dtype=np.float64)   # engine: one root
    moving[roots] = True
    delta = trans - offsets[None]
    locations = np.einsum("jba,fjb->fja", frames.rotations, delta)   # C_j^T @ delta
    return PoseChannels(quaternions=quats, locations=locations, moving=moving)


def placed_motion_arrays(motion, target_xy: tuple[float, float], target_heading: float,
                         start_heading: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Root positions and rotations of ``motion`` moved so its first frame stands at
    ``target_xy`` (metres, court frame) facing ``target_heading`` (radians, CCW from +x).

    ``start_heading`` is the clip's own heading at frame 0; when omitted it is derived from
    the hips with the engine's ``motion.facing`` (the root's axes are not the facing).
    """
    if start_heading is None:
        from ..motion_grammar_addon.motion import facing, fk

        world = fk.forward_kinematics(motion.slice(0, 0))
        world = world[0] if isinstance(world, tuple) else world
        start_heading = float(facing.heading_angles(motion.skeleton, world)[0])
    turn = float(target_heading) - float(start_heading)
    cos, sin = math.cos(turn), math.sin(turn)
    rz = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    qz = np.array([math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)])
    root = np.asarray(motion.root_positions, dtype=np.float64)
    start = np.array([root[0, 0], root[0, 1], 0.0])
    placed_root = (root - start) @ rz.T + np.array([target_xy[0], target_xy[1], 0.0])
    rotations = np.array(motion.rotations, dtype=np.float64, copy=True)
    roots = np.flatnonzero(np.asarray(motion.skeleton.parents) < 0)
    rotations[:, roots] = quat_mul(qz, rotations[:, roots])
    return placed_root, rotations


def _curve_table(skeleton, channels: PoseChannels) -> tuple[list[tuple[int, str, int]], np.ndarray]:
    """Every F-Curve to write as ``(joint, data path, array index)`` and its values (K, F)."""
    specs: list[tuple[int, str, int]] = []
    joint_index: list[int] = []
    component: list[int] = []                 # 0-3 quaternion w, x, y, z; 4-6 location x, y, z
    for j, joint in enumerate(skeleton.names):
        base = f'pose.bones["{bpy.utils.escape_identifier(joint)}"]'
        for k in range(4):
            specs.append((j, base + ".rotation_quaternion", k))
            joint_index.append(j)
            component.append(k)
        if channels.moving[j]:
            for k in range(3):
                specs.append((j, base + ".location", k))
                joint_index.append(j)
                component.append(4 + k)
    pose = np.concatenate([channels.quaternions, channels.locations], axis=2)   # (F, J, 7)
    return specs, pose[:, joint_index, component].T      # one gather instead of K slices


def write_action(skeleton, root_positions: np.ndarray, rotations: np.ndarray, name: str, *,
                 joint_translations: np.ndarray | None = None, frame_start: int = 1,
                 interpolation: str = "LINEAR", slot_name: str = "Motion",
                 frames: armature_mod.RestFrames | None = None):
    """Create an Action holding the motion as keys at frames ``frame_start + i``.

    Returns ``(action, slot)``; the slot is an ``OBJECT`` slot that fits any armature built
    from this skeleton by ``build_armature``. Always assign the slot explicitly.
    Keys are written with one ``keyframe_points.add`` and ``foreach_set`` per curve; they are
    already sorted, and LINEAR/CONSTANT keys need no handles, so no ``FCurve.update()``.
    """
    channels = pose_channels(skeleton, root_positions, rotations, joint_translations, frames)
    return write_channels(skeleton, channels, name, frame_start=frame_start,
                          interpolation=interpolation, slot_name=slot_name)


def slice_channels(channels: PoseChannels, rows: slice) -> PoseChannels:
    """Frames ``rows`` of pose channels computed once for many clips (one numpy pass)."""
    return PoseChannels(quaternions=channels.quaternions[rows],
                        locations=channels.locations[rows], moving=channels.moving)


def write_channels(skeleton, channels: PoseChannels, name: str, *, frame_start: int = 1,
                   interpolation: str = "LINEAR", slot_name: str = "Motion",
                   signature: str | None = None):
    """``write_action`` for pose channels that are already converted (see ``pose_channels``)."""
    num_frames = channels.quaternions.shape[0]
    specs, values = _curve_table(skeleton, channels)
    co = np.empty((len(specs), num_frames, 2), dtype=np.float32)
    co[:, :, 0] = frame_start + np.arange(num_frames, dtype=np.float32)
    co[:, :, 1] = values
    # a list: foreach_set on an enum takes Python ints fastest (numpy int32 is slower here)
    interp = [_INTERPOLATION[interpolation]] * num_frames
    bezier = interpolation == "BEZIER"

    action = bpy.data.actions.new(name)
    slot = action.slots.new(id_type='OBJECT', name=slot_name)
    bag = action.layers.new("Layer").strips.new(type='KEYFRAME').channelbag(slot, ensure=True)
    groups = {}
    for (j, path, index), curve_co in zip(specs, co):
        if _NEW_TAKES_GROUP:   # 5.0: one call makes the curve inside its bone's group
            fc = bag.fcurves.new(path, index=index, group_name=skeleton.names[j])
        else:
            group = groups.get(j)
            if group is None:
                group = groups[j] = bag.groups.new(skeleton.names[j])
            fc = bag.fcurves.new(path, index=index)
            fc.group = group
        kps = fc.keyframe_points
        kps.add(num_frames)
        kps.foreach_set("co", curve_co.ravel())
        kps.foreach_set("interpolation", interp)
        if bezier:
            fc.update()
    action["mg_skeleton_signature"] = signature or armature_mod.skeleton_signature(skeleton)
    return action, slot


def write_motion_action(motion, name: str, *, frame_start: int = 1, place=None, **kwargs):
    """``write_action`` for an engine ``Motion``; ``place=(x, y, heading)`` moves it first."""
    if place is not None:
        root, rot = placed_motion_arrays(motion, (place[0], place[1]), place[2],
                                         kwargs.pop("start_heading", None))
    else:
        root, rot = motion.root_positions, motion.rotations
    return write_action(motion.skeleton, root, rot, name,
                        joint_translations=getattr(motion, "joint_translations", None),
                        frame_start=frame_start, **kwargs)


def assign_action(obj: bpy.types.Object, action, slot) -> None:
    """Make ``action``/``slot`` the object's active action (slot set explicitly)."""
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    ad.action_slot = slot
