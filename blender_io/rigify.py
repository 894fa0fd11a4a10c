"""Drive a generated Rigify rig's FK controls so its deform bones follow a retarget.

The engine solves the deform bones (``retarget.rigify.deform_rig``); here Blender evaluates
the whole rig, constraints and drivers live, frame by frame, and ``retarget.rigify.fk_step``
turns the controls until the deform bones sit where the solve put them. The limbs are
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
        for pb_name, prop, value in FK_SWITCHES:
            pb = obj.pose.bones.get(pb_name)
            if pb is not None and prop in pb.keys():
                pb[prop] = value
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
    controls' channels that put the deform bones on the retarget. Poses the rigs (leaves
    them at the last frame's pose); keys nothing.

    Blender evaluates the rigs (every Rigify player in one depsgraph update) about once a
    frame: each frame's correction starts from the last evaluation of the frame before,
    carried along with the root, which is exact for the FK chains and leaves the spine's
    stretch and follow couplings a small residue that the next frame's step takes up. A
    frame whose miss is still above ``TOL_DEG`` / ``TOL_M`` gets further steps, up to
    ``max_steps`` evaluations (the worst miss is logged and kept on the channels)."""
    states = {pid: _RigState(obj, res) for pid, (obj, res) in items.items()}
    if not states:
        return {}
    for st in states.values():
        if st.obj.animation_data is not None:
            st.obj.animation_data.action = None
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
    for st in states.values():                   # leave the rigs at the last frame's pose
        st.write_basis()
    out = {pid: st.channels() for pid, st in states.items()}
    log.info("Rigify FK: %d players x %d frames, %d depsgraph updates (%.2f a frame)",
             len(states), F, updates, updates / max(F, 1))
    for pid, ch in out.items():
        log.info("Rigify FK %s: worst miss %.3f deg / %.2f mm at %s", pid,
                 ch.max_error_deg, 1000 * ch.max_error_m, states[pid].worst_at)
    return out
