"""Drive a generated Rigify rig's FK controls so its deform bones follow a retarget.

The engine solves the deform bones (``retarget.rigify.deform_rig``); here Blender evaluates
the rig, constraints and drivers live, frame by frame (about once a frame, on a copy pruned
to the bones the controls' deform bones depend on: ``solver_copy``), and
``retarget.rigify.fk_step`` turns the controls until the deform bones sit where the solve
put them. The limbs are
switched to FK (``IK_FK`` = 1). The result is per rig the controls' channels to key, so an
animator edits the controls Rigify gives them, not deform bones with constraints muted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import bpy
import numpy as np

from ..motion_grammar_addon.motion.rotations import matrix_to_quat, quat_to_matrix
from ..motion_grammar_addon.progress import Progress, ProgressFn
from ..motion_grammar_addon.retarget.rigify import (AIM_CONTROLS, FK_SWITCHES, MOVING_CONTROLS,
                                                    control_parents, fk_pairs, fk_step,
                                                    pose_errors)

log = logging.getLogger(__name__)

MAX_STEPS = 4        # evaluations per frame at most (the first one usually suffices)
TOL_DEG = 0.25       # a frame gets another step only while a measured bone misses by more ...
TOL_M = 0.0005       # ... or its head by more than this (m)


@dataclass
class Channels:
    """Pose-bone channels to key: ``names`` (K), quaternions (F, K, 4), locations (F, K, 3),
    ``moving`` (K,) location keyed."""

    names: list[str]
    quaternions: np.ndarray
    locations: np.ndarray
    moving: np.ndarray
    max_error_deg: float = 0.0       # worst deform bone rotation miss after the last step
    max_error_m: float = 0.0


def _pose_matrices(obj) -> np.ndarray:
    """Armature-space matrices (B, 4, 4) of every pose bone as last evaluated."""
    n = len(obj.pose.bones)
    buf = np.empty(n * 16, dtype=np.float32)
    obj.pose.bones.foreach_get("matrix", buf)
    return buf.reshape(n, 4, 4).transpose(0, 2, 1).astype(np.float64)


def repoint_rig(obj, template) -> None:
    """A rig copy that keeps working as a rig: its drivers (Rigify's IK/FK switches and
    follow options, on the object and on its armature data) and constraints (Armature
    constraints' targets too: Rigify's parent switches) read the copy, not the template."""
    for owner in (obj, obj.data):
        ad = owner.animation_data
        for fc in (ad.drivers if ad is not None else []):
            for var in fc.driver.variables:
                for t in var.targets:
                    if t.id == template:
                        t.id = obj
    for pb in obj.pose.bones:
        for con in pb.constraints:
            if getattr(con, "target", None) == template:
                con.target = obj
            for t in getattr(con, "targets", []):
                if t.target == template:
                    t.target = obj


def _rotation_follows(obj, controls: list[str], up: list[int]) -> list[tuple[int, float]]:
    """Per control (index, influence) of the control whose rotation a bone between it and
    its control ancestor copies (Copy Rotation, not muted), or (-1, 0.0)."""
    pos = {c: k for k, c in enumerate(controls)}
    out = []
    for k, c in enumerate(controls):
        stop = controls[up[k]] if up[k] >= 0 else None
        found = (-1, 0.0)
        pb = obj.pose.bones[c].parent
        while pb is not None and pb.name != stop and pb.name not in pos:
            for con in pb.constraints:
                if con.type == 'COPY_ROTATION' and not con.mute and con.target == obj \
                        and con.subtarget in pos and con.influence > 0.0:
                    found = (pos[con.subtarget], float(con.influence))
            pb = pb.parent
        out.append(found)
    return out


def _bone_of(path: str) -> str | None:
    """The pose bone a data path names (``pose.bones["X"]...``), or None."""
    if not path.startswith('pose.bones["'):
        return None
    return path[len('pose.bones["'):].split('"]', 1)[0]


def _needed_bones(obj, seeds: set[str]) -> set[str]:
    """The bones the seeds' evaluated matrices depend on: parents, live constraints'
    targets and the bones whose properties drive those constraints or bones, to a fixed
    point. A constraint at influence 0 as last evaluated (the IK chain's, with the limbs
    switched to FK) does not count: the solve keeps the switches as they are."""
    drivers: dict[str, list[str]] = {}
    ad = obj.animation_data
    for fc in (ad.drivers if ad is not None else []):
        owner = _bone_of(fc.data_path)
        if owner is None:
            continue
        for var in fc.driver.variables:
            for t in var.targets:
                if t.id == obj:
                    b = t.bone_target or _bone_of(t.data_path or "")
                    if b:
                        drivers.setdefault(owner, []).append(b)
    bones = obj.pose.bones
    keep: set[str] = set()
    todo = list(seeds)
    while todo:
        name = todo.pop()
        if name in keep or name not in bones:
            continue
        keep.add(name)
        pb = bones[name]
        if pb.parent is not None:
            todo.append(pb.parent.name)
        todo += drivers.get(name, [])
        for con in pb.constraints:
            if con.mute or con.influence <= 0.0:
                continue
            for attr in ("subtarget", "pole_subtarget"):
                if getattr(con, attr, "") and getattr(con, "target", None) == obj:
                    todo.append(getattr(con, attr))
            for t in getattr(con, "targets", []):
                if getattr(t, "target", None) == obj and getattr(t, "subtarget", ""):
                    todo.append(t.subtarget)
    return keep


def solver_copy(obj, seeds: set[str]):
    """A copy of a Rigify player rig holding only the bones ``seeds`` depend on (no face,
    fingers or IK chains), for the FK solve: Blender evaluates it several times faster, and
    the kept bones evaluate exactly as on the full rig. Linked to the scene's collection;
    remove it with ``drop_solver_copy``."""
    keep = _needed_bones(obj, seeds)
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = copy.data.name = f"{obj.name} (FK solve)"
    bpy.context.scene.collection.objects.link(copy)
    repoint_rig(copy, obj)
    view_layer = bpy.context.view_layer
    active = view_layer.objects.active
    view_layer.objects.active = copy
    # what will go is unhooked first, so no evaluation ever sees a dangling target
    for pb in copy.pose.bones:
        if pb.name in keep:
            for con in [c for c in pb.constraints if _lost_target(copy, c, keep)]:
                pb.constraints.remove(con)
    for owner in (copy, copy.data):
        ad = owner.animation_data
        if ad is not None:
            for fc in [fc for fc in ad.drivers if _lost_driver(owner, copy, fc, keep)]:
                ad.drivers.remove(fc)
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        ebs = copy.data.edit_bones
        for eb in [eb for eb in ebs if eb.name not in keep]:
            ebs.remove(eb)
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
        view_layer.objects.active = active
    copy.matrix_world = obj.matrix_world.copy()
    return copy


def _lost_target(obj, con, keep: set[str]) -> bool:
    names = [getattr(con, a, "") for a in ("subtarget", "pole_subtarget")
             if getattr(con, "target", None) == obj]
    names += [t.subtarget for t in getattr(con, "targets", []) if t.target == obj]
    return any(n and n not in keep for n in names)


def _lost_driver(owner, obj, fc, keep: set[str]) -> bool:
    """A driver of a bone that goes (or of a removed constraint), or reading one."""
    path = fc.data_path
    bone = _bone_of(path) or (path[len('bones["'):].split('"]', 1)[0]
                              if path.startswith('bones["') else None)
    if bone is not None and bone not in keep:
        return True
    try:
        owner.path_resolve(path)
    except ValueError:
        return True
    for var in fc.driver.variables:
        for t in var.targets:
            if t.id == obj:
                b = t.bone_target or _bone_of(t.data_path or "")
                if b and b not in keep:
                    return True
    return False


def drop_solver_copy(copy) -> None:
    data = copy.data
    bpy.data.objects.remove(copy, do_unlink=True)
    if data.users == 0:
        bpy.data.armatures.remove(data)


class _RigState:
    """One rig under solve: its controls, their deform bones, the targets per frame and the
    last evaluation (which the next frame's step starts from)."""

    def __init__(self, obj, result) -> None:
        self.obj = obj
        names = [b.name for b in obj.pose.bones]
        index = {n: k for k, n in enumerate(names)}
        pairs = fk_pairs(names)
        self.controls = [c for _, c, _ in pairs]
        self.pc = np.array([index[c] for c in self.controls])
        self.pd = np.array([index[m] for _, _, m in pairs])       # measured bones
        parents = np.array([index[b.parent.name] if b.parent else -1 for b in obj.pose.bones])
        self.up = control_parents(self.controls, names, parents)
        self.follow = _rotation_follows(obj, self.controls, self.up)
        self.moving = np.array([c in MOVING_CONTROLS for c in self.controls])
        self.aim = np.array([c in AIM_CONTROLS for c in self.controls])
        # the retarget's deform bone matrices in armature space, (F, C, 4, 4)
        m = np.array(obj.matrix_world)
        scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
        inv = np.linalg.inv(m)
        rig = result.rig
        di = [rig.index(d) for d, _, _ in pairs]
        F = result.heads.shape[0]
        t = np.tile(np.eye(4), (F, len(di), 1, 1))
        t[:, :, :3, :3] = np.einsum("ji,fcjk->fcik", m[:3, :3] / scale, result.world[:, di])
        t[:, :, :3, 3] = result.heads[:, di] @ inv[:3, :3].T + inv[:3, 3]
        self.target = t
        # channels the engine keys directly (the root bone): not controls of the solve
        self.direct = [(rig.bones[b], k) for k, b in enumerate(result.keyed)
                       if rig.bones[b] in index and not rig.bones[b].startswith("DEF-")]
        self.direct_index = np.array([index[n] for n, _ in self.direct], dtype=int)
        self.direct_rest = np.array([np.array(obj.data.bones[n].matrix_local)
                                     for n, _ in self.direct]).reshape(-1, 4, 4)
        self.direct_tops = all(obj.pose.bones[n].parent is None for n, _ in self.direct)
        self.result = result
        self.basis = np.tile(np.eye(4), (len(self.controls), 1, 1))
        n = len(names)
        self.quat_all = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.loc_all = np.zeros((n, 3))
        self.q_out = np.empty((F, len(self.controls), 4))
        self.l_out = np.empty((F, len(self.controls), 3))
        self.worst = (0.0, 0.0)
        self.worst_at: tuple[str, int] | None = None      # (control, frame) of the worst miss
        self.pose: np.ndarray | None = None                # last evaluation (B, 4, 4)
        self.best = None            # (score, basis, pose, miss): this frame's best evaluation
        self.errors = (np.zeros(0), np.zeros(0))   # per measured bone: miss (deg, m) ...
        self.before = self.errors                   # ... and before the last step
        self.evaluations = 0
        _switch_to_fk(obj)
        for c in self.controls + [n for n, _ in self.direct]:
            obj.pose.bones[c].rotation_mode = 'QUATERNION'

    def _direct_matrices(self, f: int) -> np.ndarray:
        """Armature-space matrices (D, 4, 4) of the directly keyed top bones at frame f."""
        ks = [k for _, k in self.direct]
        b = np.tile(np.eye(4), (len(ks), 1, 1))
        b[:, :3, :3] = quat_to_matrix(self.result.quaternions[f, ks])
        b[:, :3, 3] = self.result.locations[f, ks]
        return self.direct_rest @ b

    def set_frame_direct(self, f: int) -> None:
        """Pose the directly keyed bones (the root) for frame f. The last evaluation is
        carried along: every bone hangs from the root, so it moves with it rigidly."""
        ks = [k for _, k in self.direct]
        if self.pose is not None and f > 0 and self.direct_tops and len(ks) == 1:
            carry = self._direct_matrices(f)[0] @ np.linalg.inv(self._direct_matrices(f - 1)[0])
            self.pose = carry @ self.pose
        self.quat_all[self.direct_index] = self.result.quaternions[f, ks]
        self.loc_all[self.direct_index] = self.result.locations[f, ks]

    def write_basis(self) -> None:
        """All channels of the rig in two calls (controls and direct bones)."""
        self.quat_all[self.pc] = matrix_to_quat(self.basis[:, :3, :3])
        self.loc_all[self.pc] = np.where(self.moving[:, None], self.basis[:, :3, 3], 0.0)
        bones = self.obj.pose.bones
        bones.foreach_set("rotation_quaternion", self.quat_all.ravel())
        bones.foreach_set("location", self.loc_all.ravel())
        self.obj.update_tag()       # pose writes alone do not always re-run the rig's drivers

    def _miss(self, pose: np.ndarray, f: int) -> tuple[float, tuple[float, float, str]]:
        rot, pos = pose_errors(pose[self.pd], self.target[f], self.aim)
        miss = (float(rot.max()), float(pos.max()), self.controls[int(np.argmax(rot))])
        self.errors = (rot, pos)
        return miss[0] + 1000.0 * miss[1], miss          # degrees + millimetres

    def correct(self, f: int) -> None:
        """One correction toward frame f's targets from the last evaluation, written."""
        if self.best is None:        # the frame starts from the carried last evaluation
            score, miss = self._miss(self.pose, f)
            self.best = (score, self.basis.copy(), self.pose, miss)
        self.before = self.errors
        self.basis = fk_step(self.basis, self.pose[self.pc], self.pose[self.pd],
                             self.target[f], self.up, self.moving, self.aim, self.follow)
        self.write_basis()

    def evaluated(self, f: int) -> bool:
        """Read Blender's evaluation; True when another step is worth it this frame: a bone
        still above tolerance whose miss this step at least halved (the spine's stretch
        leaves some bones a miss no step changes). A step that made the frame worse is
        undone (the rig's constraints couple the controls more than a step assumes)."""
        self.evaluations += 1
        pose = _pose_matrices(self.obj)
        score, miss = self._miss(pose, f)
        if score >= self.best[0]:
            _, self.basis, self.pose, _ = self.best
            self.write_basis()
            return False
        self.pose = pose
        self.best = (score, self.basis.copy(), pose, miss)
        (rot0, pos0), (rot, pos) = self.before, self.errors
        return bool(np.any((rot > TOL_DEG) & (rot < 0.5 * rot0))
                    or np.any((pos > TOL_M) & (pos < 0.5 * pos0)))

    def finish_frame(self, f: int) -> None:
        """Keep the frame's best evaluation: its miss, and its channels to key."""
        _, basis, _, (rot, pos, control) = self.best
        if rot > self.worst[0]:
            self.worst_at = (control, f)
        self.worst = (max(self.worst[0], rot), max(self.worst[1], pos))
        q = matrix_to_quat(basis[:, :3, :3])
        if f > 0:                                # hemisphere continuity
            flip = np.sum(q * self.q_out[f - 1], axis=-1) < 0.0
            q[flip] *= -1.0
        self.q_out[f] = q
        self.l_out[f] = np.where(self.moving[:, None], basis[:, :3, 3], 0.0)
        self.best = None

    def channels(self) -> Channels:
        names = self.controls + [n for n, _ in self.direct]
        ks = [k for _, k in self.direct]
        quats = np.concatenate([self.q_out, self.result.quaternions[:, ks]], axis=1)
        locs = np.concatenate([self.l_out, self.result.locations[:, ks]], axis=1)
        moving = np.concatenate([self.moving, self.result.moving[ks]])
        return Channels(names, quats, locs, moving, *self.worst)


def drive_fk(items: dict[str, tuple], *, max_steps: int = MAX_STEPS,
             progress: ProgressFn | None = None) -> dict[str, Channels]:
    """Per player (``items``: player -> (rig object, its deform ``Retargeted``)) the FK
    controls' channels that put the deform bones on the retarget. Switches the rigs' limbs
    to FK and keys nothing; the solve runs on pruned copies of the rigs (``solver_copy``),
    removed again.

    Blender evaluates the rigs (every Rigify player in one depsgraph update) about once a
    frame: each frame's correction starts from the last evaluation of the frame before,
    carried along with the root, which is exact for the FK chains and leaves the spine's
    stretch and follow couplings a small residue that the next frame's step takes up. A
    frame whose miss is still above ``TOL_DEG`` / ``TOL_M`` gets further steps, up to
    ``max_steps`` evaluations (the worst miss is logged and kept on the channels)."""
    if not items:
        return {}
    for obj, res in items.values():
        if obj.animation_data is not None:
            obj.animation_data.action = None
        _switch_to_fk(obj)
        for name in _seeds(obj, res, controls_only=True):
            obj.pose.bones[name].rotation_mode = 'QUATERNION'     # what the keys drive
    bpy.context.view_layer.update()          # the switches' drivers set the influences
    copies = {pid: solver_copy(obj, _seeds(obj, res)) for pid, (obj, res) in items.items()}
    for pid, copy in copies.items():     # the pruned copy solves every control of the rig
        full = fk_pairs([b.name for b in items[pid][0].pose.bones])
        if fk_pairs([b.name for b in copy.pose.bones]) != full:
            for c in copies.values():
                drop_solver_copy(c)
            raise RuntimeError(f"Rigify FK solve: the pruned copy of {pid} lost controls")
    try:
        return _solve(copies, {pid: res for pid, (_, res) in items.items()}, max_steps,
                      progress)
    finally:
        for copy in copies.values():
            drop_solver_copy(copy)


def _switch_to_fk(obj) -> None:
    for pb_name, prop, value in FK_SWITCHES:
        pb = obj.pose.bones.get(pb_name)
        if pb is not None and prop in pb.keys():
            pb[prop] = value


def _seeds(obj, result, controls_only: bool = False) -> set[str]:
    """The bones the solve writes (controls, directly keyed ones) and reads (measured bones;
    the deform bones name the pairs, ``fk_pairs``)."""
    names = [b.name for b in obj.pose.bones]
    pairs = fk_pairs(names)
    direct = {result.rig.bones[b] for b in result.keyed if result.rig.bones[b] in set(names)
              and not result.rig.bones[b].startswith("DEF-")}
    written = {c for _, c, _ in pairs} | direct
    return written if controls_only else written | {b for d, _, m in pairs for b in (d, m)}


def _solve(copies: dict, results: dict, max_steps: int,
           progress: ProgressFn | None) -> dict[str, Channels]:
    states = {pid: _RigState(copies[pid], res) for pid, res in results.items()}
    F = next(iter(states.values())).target.shape[0]
    view_layer = bpy.context.view_layer
    for st in states.values():                   # the first frame starts from the rest pose
        st.set_frame_direct(0)
        st.write_basis()
    view_layer.update()
    for st in states.values():
        st.pose = _pose_matrices(st.obj)
    updates = 1
    for f in range(F):
        busy = list(states.values())
        for st in busy:
            st.set_frame_direct(f)
        for _ in range(max_steps):
            for st in busy:
                st.correct(f)
            view_layer.update()
            updates += 1
            busy = [st for st in busy if st.evaluated(f)]
            if not busy:
                break
        for st in states.values():
            st.finish_frame(f)
        if progress and f % 30 == 0:
            progress(Progress(f"posing Rigify controls, frame {f + 1}/{F}", f / F, "rigify"))
    out = {pid: st.channels() for pid, st in states.items()}
    log.info("Rigify FK: %d players x %d frames, %d depsgraph updates (%.2f a frame)",
             len(states), F, updates, updates / max(F, 1))
    for pid, ch in out.items():
        log.info("Rigify FK %s: worst miss %.3f deg / %.2f mm at %s", pid,
                 ch.max_error_deg, 1000 * ch.max_error_m, states[pid].worst_at)
    return out
