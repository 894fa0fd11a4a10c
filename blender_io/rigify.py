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

from ..motion_grammar_addon.motion.rotations import matrix_to_quat
from ..motion_grammar_addon.progress import Progress, ProgressFn
from ..motion_grammar_addon.retarget.rigify import (AIM_CONTROLS, FK_SWITCHES, MOVING_CONTROLS,
                                                    control_parents, fk_pairs, fk_step,
                                                    pose_errors)

log = logging.getLogger(__name__)

MAX_STEPS = 8        # correction steps per frame at most (warm-started from the frame before)
TOL_DEG = 0.05       # a frame is done when every measured bone is this close ...
TOL_M = 0.0002       # ... and its head this close (m)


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


def _pose_matrices(obj, picks: np.ndarray) -> np.ndarray:
    n = len(obj.pose.bones)
    buf = np.empty(n * 16, dtype=np.float32)
    obj.pose.bones.foreach_get("matrix", buf)
    return buf.reshape(n, 4, 4).transpose(0, 2, 1)[picks].astype(np.float64)


class _RigState:
    """One rig under solve: its controls, their deform bones and the targets per frame."""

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
        self.result = result
        self.basis = np.tile(np.eye(4), (len(self.controls), 1, 1))
        self.q_out = np.empty((F, len(self.controls), 4))
        self.l_out = np.empty((F, len(self.controls), 3))
        self.worst = (0.0, 0.0)
        self.worst_at: tuple[str, int] | None = None      # (control, frame) of the worst miss
        self.last = (0.0, 0.0, "")                         # miss of the last evaluation
        self.best = None            # (score, basis, miss): the best evaluation of this frame
        for pb_name, prop, value in FK_SWITCHES:
            pb = obj.pose.bones.get(pb_name)
            if pb is not None and prop in pb.keys():
                pb[prop] = value
        for c in self.controls + [n for n, _ in self.direct]:
            obj.pose.bones[c].rotation_mode = 'QUATERNION'

    def set_frame_direct(self, f: int) -> None:
        for name, k in self.direct:
            pb = self.obj.pose.bones[name]
            pb.rotation_quaternion = self.result.quaternions[f, k]
            pb.location = self.result.locations[f, k]
        self.obj.update_tag()

    def write_basis(self) -> None:
        bones = self.obj.pose.bones
        q = matrix_to_quat(self.basis[:, :3, :3])
        for k, c in enumerate(self.controls):
            bones[c].rotation_quaternion = q[k]
            bones[c].location = self.basis[k, :3, 3] if self.moving[k] else (0.0, 0.0, 0.0)
        self.obj.update_tag()       # pose writes alone do not always re-run the rig's drivers

    def step(self, f: int) -> bool:
        """One correction from the last evaluation; False when it was already within
        tolerance (nothing changed)."""
        pose_c = _pose_matrices(self.obj, self.pc)
        pose_d = _pose_matrices(self.obj, self.pd)
        rot, pos = pose_errors(pose_d, self.target[f], self.aim)
        miss = (float(rot.max()), float(pos.max()), self.controls[int(np.argmax(rot))])
        score = miss[0] + 1000.0 * miss[1]           # degrees + millimetres
        if self.best is not None and score > self.best[0]:
            # the last step made it worse (the rig's constraints couple the controls more
            # than one step assumes): go back to the best pose of this frame and stop
            _, self.basis, self.last = self.best
            self.write_basis()
            return False
        self.best = (score, self.basis.copy(), miss)
        self.last = miss
        if miss[0] <= TOL_DEG and miss[1] <= TOL_M:
            return False
        self.basis = fk_step(self.basis, pose_c, pose_d, self.target[f], self.up, self.moving,
                             self.aim)
        self.write_basis()
        return True

    def step_check(self, f: int) -> bool:
        """Only measure the last evaluation (no more steps this frame); keep the best."""
        rot, pos = pose_errors(_pose_matrices(self.obj, self.pd), self.target[f], self.aim)
        miss = (float(rot.max()), float(pos.max()), self.controls[int(np.argmax(rot))])
        if self.best is not None and miss[0] + 1000.0 * miss[1] > self.best[0]:
            _, self.basis, miss = self.best
            self.write_basis()
        self.last = miss
        return False

    def measure(self, f: int) -> None:
        """Keep the worst miss of the last evaluation (after the last step of a frame)."""
        rot, pos, control = self.last
        if rot > self.worst[0]:
            self.worst_at = (control, f)
        self.worst = (max(self.worst[0], rot), max(self.worst[1], pos))

    def record(self, f: int) -> None:
        q = matrix_to_quat(self.basis[:, :3, :3])
        if f > 0:                                # hemisphere continuity
            flip = np.sum(q * self.q_out[f - 1], axis=-1) < 0.0
            q[flip] *= -1.0
        self.q_out[f] = q
        self.l_out[f] = np.where(self.moving[:, None], self.basis[:, :3, 3], 0.0)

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
    them at the last frame's pose); keys nothing. Each frame starts from the frame before
    and steps until every measured bone is within ``TOL_DEG`` / ``TOL_M`` as Blender
    evaluates it, or ``max_steps`` (the worst miss is logged and kept on the channels)."""
    states = {pid: _RigState(obj, res) for pid, (obj, res) in items.items()}
    if not states:
        return {}
    for st in states.values():
        if st.obj.animation_data is not None:
            st.obj.animation_data.action = None
    F = next(iter(states.values())).target.shape[0]
    view_layer = bpy.context.view_layer
    for f in range(F):
        for st in states.values():
            st.set_frame_direct(f)
            st.best = None
            if f == 0:
                st.write_basis()
        busy = dict(states)
        for k in range(max_steps + 1):
            view_layer.update()
            last = k == max_steps
            busy = {pid: st for pid, st in busy.items()
                    if (st.step(f) if not last else st.step_check(f))}
            if not busy:
                break
        for st in states.values():
            st.measure(f)
            st.record(f)
        if progress and f % 30 == 0:
            progress(Progress(f"posing Rigify controls, frame {f + 1}/{F}", f / F, "rigify"))
    out = {pid: st.channels() for pid, st in states.items()}
    for pid, ch in out.items():
        log.info("Rigify FK %s: worst miss %.3f deg / %.2f mm at %s", pid,
                 ch.max_error_deg, 1000 * ch.max_error_m, states[pid].worst_at)
    return out
