"""Engine ``Motion`` -> slotted Blender Action, keys written in bulk.

One Action per clip with one ``OBJECT`` slot, one layer, one keyframe strip and a channelbag
holding, per bone, ``rotation_quaternion`` (4 curves) and, for the root and any joint with
translation channels, ``location`` (3 curves). Keys are added with ``keyframe_points.add`` and
filled with ``foreach_set`` (no per-key Python), so this works the same on 4.5 and on 5.0,
where ``Action.fcurves`` is gone. The conversion from the engine's local quaternions is exact
(see ``armature.py``): ``p_j = C_j^-1 q_j C_j``, ``l_j = C_j^-1 (t_j - offset_j)``.
For the many clips of a library, ``write_library_actions`` converts their frames block by
block straight into key tables, and every clip's Action is a copy of one template Action
holding the curves and groups.
What remains per key is Blender's: ``keyframe_points.add`` and ``foreach_set("co")`` go item
by item through RNA (45-75 ns a key on 4.5); ``interpolation`` is copied from a uint8 buffer
(about 4 ns a key).

``placed_motion_arrays`` lets the NLA side (``nla.py``) put a clip at a court position and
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


def _conjugation_matrices(c: np.ndarray) -> np.ndarray:
    """``(J, 4, 4)``: the linear maps ``q -> c_j^-1 q c_j`` of unit quaternions ``c (J, 4)``
    (columns = the images of the basis quaternions), so one batched matrix product converts
    every frame of every joint."""
    basis = np.eye(4)
    return np.stack([quat_mul(quat_mul(quat_conj(c), basis[b][None]), c) for b in range(4)],
                    axis=-1)


def pose_channels(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
                  joint_translations: np.ndarray | None = None,
                  frames: armature_mod.RestFrames | None = None, *,
                  normalize: bool = False) -> PoseChannels:
    """Convert engine arrays (court frame, metres) to pose-bone channels, vectorised.

    ``p_j = C_j^-1 q_j C_j`` is one 4x4 matrix per joint applied to all frames at once
    (the same values as two quaternion products, to rounding), and only keyed joints get a
    location (``l_j = C_j^-1 (t_j - offset_j)``; the other rows are zero). ``normalize``
    is for quaternions that are not exactly unit (the library's float32 ones): the map keeps
    norms, so they are normalised on its output, where that is cheapest.
    """
    frames = frames or armature_mod.rest_frames(skeleton)
    rot = np.asarray(rotations, dtype=np.float64)
    num_frames, num_joints = rot.shape[:2]
    conj = _conjugation_matrices(matrix_to_quat(frames.rotations))        # (J, 4, 4)
    by_joint = np.matmul(conj, rot.transpose(1, 2, 0))                     # (J, 4, F)
    if normalize:
        by_joint /= np.sqrt(np.einsum("jkf,jkf->jf", by_joint, by_joint))[:, None, :]
    # hemisphere continuity so sub-frame interpolation never takes the long way round
    if num_frames > 1:
        flip = np.einsum("jkf,jkf->jf", by_joint[:, :, 1:], by_joint[:, :, :-1]) < 0.0
        if flip.any():
            sign = np.ones((num_joints, num_frames))
            sign[:, 1:] = np.cumprod(np.where(flip, -1.0, 1.0), axis=1)
            by_joint *= sign[:, None, :]
    quats = by_joint.transpose(2, 0, 1)                                    # (F, J, 4) view
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    has = np.zeros(num_joints, dtype=bool)        # joints whose translation channels move
    jt = None
    if joint_translations is not None:
        jt = np.asarray(joint_translations, dtype=np.float64)
        has = ~np.all(np.isclose(jt, offsets[None]), axis=(0, 2))
    roots = np.flatnonzero(parents < 0)
    moving = has.copy()
    moving[roots] = True
    locations = np.zeros((num_frames, num_joints, 3))
    for j in np.flatnonzero(moving):
        if j == roots[0]:                                                  # engine: one root
            trans = np.asarray(root_positions, dtype=np.float64)
        elif has[j]:
            trans = jt[:, j]
        else:
            continue                                                       # at rest: zero
        locations[:, j] = (trans - offsets[j]) @ frames.rotations[j]      # C_j^T @ delta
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


def _curve_specs(skeleton, moving: np.ndarray) -> tuple[list[tuple[int, str, int]],
                                                       np.ndarray, np.ndarray]:
    """Every F-Curve to write as ``(joint, data path, array index)``, with the joint and the
    channel (0-3 quaternion w, x, y, z; 4-6 location x, y, z) of each."""
    specs: list[tuple[int, str, int]] = []
    for j, joint in enumerate(skeleton.names):
        base = f'pose.bones["{bpy.utils.escape_identifier(joint)}"]'
        specs += [(j, base + ".rotation_quaternion", k) for k in range(4)]
        if moving[j]:
            specs += [(j, base + ".location", k) for k in range(3)]
    joint_index = np.array([j for j, path, _k in specs], dtype=np.int64)
    component = np.array([k + (4 if path.endswith("location") else 0) for _j, path, k in specs],
                         dtype=np.int64)
    return specs, joint_index, component


def _curve_values(channels: PoseChannels, joint_index: np.ndarray,
                  component: np.ndarray) -> np.ndarray:
    """Key values ``(K, F)`` float32 of the curves ``(joint_index, component)``: one gather per
    channel kind from the frame-last views (contiguous rows for ``pose_channels`` output)."""
    quats = np.moveaxis(channels.quaternions, 0, -1)          # (J, 4, F)
    locs = np.moveaxis(channels.locations, 0, -1)             # (J, 3, F)
    out = np.empty((len(joint_index), quats.shape[-1]), dtype=np.float32)
    rot = component < 4
    out[rot] = quats[joint_index[rot], component[rot]]
    if not rot.all():
        out[~rot] = locs[joint_index[~rot], component[~rot] - 4]
    return out


def _curve_table(skeleton, channels: PoseChannels) -> tuple[list[tuple[int, str, int]], np.ndarray]:
    """Every F-Curve to write as ``(joint, data path, array index)`` and its values (K, F)."""
    specs, joint_index, component = _curve_specs(skeleton, channels.moving)
    return specs, _curve_values(channels, joint_index, component)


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


def write_channels(skeleton, channels: PoseChannels, name: str, *, frame_start: int = 1,
                   interpolation: str = "LINEAR", slot_name: str = "Motion",
                   signature: str | None = None):
    """``write_action`` for pose channels that are already converted (see ``pose_channels``)."""
    num_frames = channels.quaternions.shape[0]
    specs, values = _curve_table(skeleton, channels)
    co = np.empty((len(specs), num_frames, 2), dtype=np.float32)
    co[:, :, 0] = frame_start + np.arange(num_frames, dtype=np.float32)
    co[:, :, 1] = values
    return _write_curves(skeleton, specs, co, name, interpolation=interpolation,
                         slot_name=slot_name,
                         signature=signature or armature_mod.skeleton_signature(skeleton))


def write_library_actions(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
                          clips: list[tuple[str, slice]], *,
                          frames: armature_mod.RestFrames | None = None, frame_start: int = 1,
                          interpolation: str = "LINEAR", slot_name: str = "Motion",
                          signature: str | None = None):
    """One Action per ``(name, rows)`` of a library's frame arrays (a root position and
    unit-ish quaternions per frame, no joint translations): the keys ``write_channels`` writes
    for ``pose_channels(skeleton, root_positions[rows], rotations[rows], frames=frames,
    normalize=True)``. Returns an iterator of ``(action, slot)``: each Action is written when
    the iterator reaches it (so a caller can report progress between clips).

    The conversion runs over blocks of at least ``_BLOCK_FRAMES`` frames (cut at clip ends)
    in row order, the hemisphere signs carried from block to block, and writes each joint's
    channels straight into the block's key table, whose clips are then written: no full
    size temporaries (fresh memory costs about 1 ns a byte here), the same values.
    """
    frames = frames or armature_mod.rest_frames(skeleton)
    signature = signature or armature_mod.skeleton_signature(skeleton)
    keys = _LibraryKeys(skeleton, root_positions, rotations, frames)
    return _streamed_actions(skeleton, keys, clips, frame_start=frame_start,
                             interpolation=interpolation, slot_name=slot_name,
                             signature=signature)


#: frames per block of ``write_library_actions`` (a few MB: the block stays in cache)
_BLOCK_FRAMES = 4096


class _LibraryKeys:
    """The key table of a library's frames, block by block: the values of
    ``_curve_values(pose_channels(..., normalize=True), ...)``, op for op (the matrix products
    and dot products of a block give the values of the whole array's, row by row; the
    hemisphere signs of a block continue from the previous block's last row)."""

    def __init__(self, skeleton, root_positions, rotations, frames) -> None:
        self.rotations = rotations
        self.num_frames, self.num_joints = rotations.shape[:2]
        self.conj = _conjugation_matrices(matrix_to_quat(frames.rotations))   # (J, 4, 4)
        parents = np.asarray(skeleton.parents)
        self.moving = np.zeros(self.num_joints, dtype=bool)
        self.moving[np.flatnonzero(parents < 0)] = True
        self.specs = _curve_specs(skeleton, self.moving)[0]
        root = int(np.flatnonzero(parents < 0)[0])
        offsets = np.asarray(skeleton.offsets, dtype=np.float64)
        trans = np.asarray(root_positions, dtype=np.float64)
        self.root = root
        self.root_channels = ((trans - offsets[root]) @ frames.rotations[root]).T   # (3, F)
        self.carry = None            # sign and channels of the last row of the previous block
        self.next_row = 0

    def block(self, lo: int, hi: int) -> np.ndarray:
        """Key table ``(K, hi - lo, 2)`` of rows ``[lo, hi)`` (values; frames unset). Blocks
        come in row order, back to back."""
        assert lo == self.next_row
        first = lo - 1 if lo else lo                      # with the previous block's last row
        rot = np.asarray(self.rotations[first:hi], dtype=np.float64)
        by_joint = np.matmul(self.conj, rot.transpose(1, 2, 0))         # (J, 4, n)
        by_joint /= np.sqrt(np.einsum("jkf,jkf->jf", by_joint, by_joint))[:, None, :]
        n = hi - first
        flip = np.einsum("jkf,jkf->jf", by_joint[:, :, 1:], by_joint[:, :, :-1]) < 0.0 \
            if n > 1 else np.zeros((self.num_joints, 0), dtype=bool)
        flipping = flip.any(axis=1)
        carry = self.carry if lo else np.ones(self.num_joints)
        skip = lo - first
        co = np.empty((len(self.specs), hi - lo, 2), dtype=np.float32)
        k = 0
        for j in range(self.num_joints):            # specs: 4 quaternion curves, then location
            if flipping[j]:                          # hemisphere signs: products of +-1, exact
                sign = np.ones(n)
                sign[1:] = np.cumprod(np.where(flip[j], -1.0, 1.0))
                sign *= carry[j]
                carry[j] = sign[-1]
                np.multiply(by_joint[j, :, skip:], sign[skip:], out=co[k:k + 4, :, 1],
                            casting="unsafe")
            else:
                np.multiply(by_joint[j, :, skip:], carry[j], out=co[k:k + 4, :, 1],
                            casting="unsafe")
            k += 4
            if self.moving[j]:
                co[k:k + 3, :, 1] = self.root_channels[:, lo:hi] if j == self.root else 0.0
                k += 3
        self.carry = carry
        self.next_row = hi
        return co


def _blocks(clips: list[tuple[str, slice]], num_rows: int):
    """``(lo, hi, [(name, start, stop)])``: back-to-back row blocks from row 0, each ending at
    the end of a clip to write, at least ``_BLOCK_FRAMES`` long (or all rows up to the last
    such clip), each clip inside one block."""
    spans = [(name, *rows.indices(num_rows)[:2]) for name, rows in clips]
    blocks, lo, current = [], 0, []
    for name, start, stop in spans:
        current.append((name, start, stop))
        if stop - lo >= _BLOCK_FRAMES:
            blocks.append([lo, stop, current])
            lo, current = stop, []
    if current:
        if blocks:                                   # a short tail joins the last block
            blocks[-1][1] = current[-1][2]
            blocks[-1][2] += current
        else:
            blocks.append([lo, current[-1][2], current])
    return blocks


def _streamed_actions(skeleton, keys: _LibraryKeys, clips: list[tuple[str, slice]], *,
                      frame_start: int, interpolation: str, slot_name: str, signature: str):
    """The iterator of :func:`write_library_actions`."""
    spans = [rows.indices(keys.num_frames)[:2] for _name, rows in clips]
    in_order = all(b <= c for (_a, b), (c, _d) in zip(spans, spans[1:])) and \
        all(0 <= a < b for a, b in spans)
    if not in_order:                                 # any order: one block of all rows
        co = keys.block(0, keys.num_frames)
        yield from _written_actions(skeleton, keys.specs, co, clips, frame_start=frame_start,
                                    interpolation=interpolation, slot_name=slot_name,
                                    signature=signature)
        return
    template = _new_action(skeleton, keys.specs, _TEMPLATE_NAME, slot_name=slot_name,
                           signature=signature)[0]
    try:
        for lo, hi, block_clips in _blocks(clips, keys.num_frames):
            co = keys.block(lo, hi)
            for name, start, stop in block_clips:
                rows = slice(start - lo, stop - lo)
                co[:, rows, 0] = frame_start + np.arange(stop - start, dtype=np.float32)
                yield _copy_with_keys(template, name, co[:, rows], interpolation)
    finally:
        bpy.data.actions.remove(template)


def _copy_with_keys(template, name: str, co: np.ndarray, interpolation: str):
    """A copy of ``template`` named ``name`` with keys ``co``: ``(action, slot)``."""
    action = template.copy()
    action.name = name
    slot = action.slots[0]
    # channelbag(slot), not channelbags[0]: keys written through curves reached that way
    # cost about 4x more per key (RNA looks for the owner item by item)
    bag = action.layers[0].strips[0].channelbag(slot)
    write_keys(bag.fcurves, co, interpolation)
    return action, slot


def _written_actions(skeleton, specs, co: np.ndarray, clips: list[tuple[str, slice]], *,
                     frame_start: int, interpolation: str, slot_name: str, signature: str):
    """The ``(action, slot)`` iterator of :func:`write_library_actions` over a filled key
    table ``co``."""
    num_rows = co.shape[1]
    # every clip's Action has the same curves: they are made once, in a template Action that
    # each clip copies (one C-level copy instead of a curve and a group per channel; the
    # copies equal Actions made one by one), then only the keys are written
    template = _new_action(skeleton, specs, _TEMPLATE_NAME, slot_name=slot_name,
                           signature=signature)[0]
    try:
        for name, rows in clips:
            count = len(range(*rows.indices(num_rows)))
            co[:, rows, 0] = frame_start + np.arange(count, dtype=np.float32)
            yield _copy_with_keys(template, name, co[:, rows], interpolation)
    finally:
        bpy.data.actions.remove(template)


#: name of the short-lived Action that ``_written_actions`` copies for each clip
_TEMPLATE_NAME = "MG:~template"


def _new_action(skeleton, specs: list[tuple[int, str, int]], name: str, *, slot_name: str,
                signature: str):
    """A new Action with one ``OBJECT`` slot, a layer, a keyframe strip and the curves
    ``specs`` (grouped by bone) without keys: ``(action, slot, curves)``."""
    action = bpy.data.actions.new(name)
    slot = action.slots.new(id_type='OBJECT', name=slot_name)
    bag = action.layers.new("Layer").strips.new(type='KEYFRAME').channelbag(slot, ensure=True)
    new = bag.fcurves.new
    names = skeleton.names
    if _NEW_TAKES_GROUP:   # 5.0: one call makes the curve inside its bone's group
        curves = [new(path, index=index, group_name=names[j]) for j, path, index in specs]
    else:
        new_group = bag.groups.new
        groups = {}
        curves = []
        for j, path, index in specs:
            group = groups.get(j)
            if group is None:
                group = groups[j] = new_group(names[j])
            fc = new(path, index=index)
            fc.group = group
            curves.append(fc)
    action["mg_skeleton_signature"] = signature
    return action, slot, curves


def write_keys(curves, co: np.ndarray, interpolation: str = "LINEAR") -> None:
    """Keys ``co (K, F, 2)`` (frame, value) float32 into the K ``curves``, in bulk: the one
    key writer of the Blender side (clips, baked plays, the ball)."""
    num_frames = co.shape[1]
    # uint8, the type of BezTriple.ipo: foreach_set then copies the buffer straight into the
    # keys (about 4 ns a key; any other type goes item by item through RNA, 14-50 ns)
    interp = np.full(num_frames, _INTERPOLATION[interpolation], dtype=np.uint8)
    bezier = interpolation == "BEZIER"
    for fc, curve_co in zip(curves, co):
        kps = fc.keyframe_points
        kps.add(num_frames)
        kps.foreach_set("co", curve_co.ravel())
        kps.foreach_set("interpolation", interp)
        if bezier:
            fc.update()


def key_curves(bag, path: str, frames: np.ndarray, values: np.ndarray, *, group=None,
               interpolation: str = "LINEAR") -> list:
    """New curves ``path[0..C-1]`` in channelbag ``bag`` keyed with ``values (F, C)`` at
    ``frames (F,)``; returns them."""
    values = np.asarray(values).reshape(len(frames), -1)
    curves = []
    for index in range(values.shape[1]):
        fc = bag.fcurves.new(path, index=index)
        if group is not None:
            fc.group = group
        curves.append(fc)
    co = np.empty((values.shape[1], len(frames), 2), dtype=np.float32)
    co[:, :, 0] = frames
    co[:, :, 1] = values.T
    write_keys(curves, co, interpolation)
    return curves


def write_channel_keys(action, slot, names: list[str], frames: np.ndarray,
                        quats: np.ndarray, locs: np.ndarray, keyed_loc: np.ndarray) -> None:
    """Pose-bone quaternion ``(F, J, 4)`` and, where ``keyed_loc``, location ``(F, J, 3)`` keys
    (pose-channel space) of bones ``names`` at ``frames`` into a new layer of ``action``:
    baked plays and retargeted rigs."""
    bag = action.layers.new("Layer").strips.new(type='KEYFRAME').channelbag(slot, ensure=True)
    for j, name in enumerate(names):
        group = bag.groups.new(name)
        base = f'pose.bones["{bpy.utils.escape_identifier(name)}"]'
        key_curves(bag, base + ".rotation_quaternion", frames, quats[:, j], group=group)
        if keyed_loc[j]:
            key_curves(bag, base + ".location", frames, locs[:, j], group=group)


def _write_curves(skeleton, specs: list[tuple[int, str, int]], co: np.ndarray, name: str, *,
                  interpolation: str, slot_name: str, signature: str):
    """The Action of curves ``specs`` with keys ``co (K, F, 2)`` (frame, value) float32."""
    action, slot, curves = _new_action(skeleton, specs, name, slot_name=slot_name,
                                       signature=signature)
    write_keys(curves, co, interpolation)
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
