"""Foot locking around seams: keep a foot that is planted in the capture planted in the scene.

Stitching spreads a seam's pose difference over a few frames, which slides a foot that the
capture had planted. Every contact run in the unstitched clips (toe within 7 cm of the floor,
moving < 3.5 cm per frame) that touches a seam's window is locked over its whole length: the
ankle starts where it was when the contact began and then moves exactly as the capture's toe
does (the jump between the two placed clips taken out), with an analytic two-bone IK on
hip-knee-ankle (the knee bends the way the animated leg bends, the foot keeps its world
orientation). IK weights ramp in and out over ``RAMP`` frames so locking itself never pops.
Within the window the ankle's height follows the capture's, with the seam's height jump
stitched on the ankle itself, so the stitch does not drag a swinging foot along the floor.
"""

from __future__ import annotations

import numpy as np

from ..motion.rotations import quat_inv, quat_mul
from ._quat import quat_nlerp
from .kinematics import forward_positions, joint_index
LOCK_HEIGHT = 0.07    # m: a toe this low in the capture near a seam counts as (nearly) planted
LOCK_STEP = 0.035     # m/frame: ... when it moves less than this (a bit looser than the skate
                      # metric's 5 cm / 2.5 cm, so slow capture slides next to seams get pinned too)
RAMP = 6      # frames over which a lock fades in before and out after a contact


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest-arc quaternions (F, 4) turning directions a (F, 3) onto b (F, 3)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    w = 1.0 + np.sum(a * b, axis=-1, keepdims=True)
    q = np.concatenate([w, np.cross(a, b)], axis=-1)
    bad = w[:, 0] < 1e-8                      # opposite: any perpendicular axis
    if bad.any():
        perp = np.cross(a[bad], np.array([1.0, 0.0, 0.0]))
        perp[np.linalg.norm(perp, axis=1) < 1e-6] = [0.0, 1.0, 0.0]
        q[bad] = np.concatenate([np.zeros((bad.sum(), 1)), perp], axis=1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _legs(skeleton) -> list[tuple[int, int, int, int]]:
    out = []
    for side in ("Left", "Right"):
        ids = [joint_index(skeleton, f"{side}UpLeg"), joint_index(skeleton, f"{side}Leg"),
               joint_index(skeleton, f"{side}Foot"),
               joint_index(skeleton, f"{side}Toe", f"{side}ToeBase")]
        if all(i is not None for i in ids):
            out.append(tuple(ids))
    return out


def contact_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive [start, end] runs of True in a boolean array."""
    runs, f = [], 0
    while f < len(mask):
        if mask[f]:
            g = f
            while g + 1 < len(mask) and mask[g + 1]:
                g += 1
            runs.append((f, g))
            f = g + 1
        else:
            f += 1
    return runs


def lock_feet(skeleton, root: np.ndarray, rot: np.ndarray, raw_positions: np.ndarray,
              seams: list[int], radius: int) -> np.ndarray:
    """Return rotations with planted feet pinned near ``seams`` (root is left untouched)."""
    legs = _legs(skeleton)
    if not legs or not seams:
        return rot
    frames = len(root)
    window = np.zeros(frames, dtype=bool)
    for s in seams:
        window[max(0, s - radius - 1):min(frames, s + radius + 1)] = True
    parents = np.asarray(skeleton.parents)
    rot = rot.copy()
    for hip, knee, ankle, toe in legs:
        toe_raw = raw_positions[:, toe]
        step = np.zeros((frames, 2))              # step[f]: the capture's toe move f-1 -> f
        step[1:] = np.diff(toe_raw[:, :2], axis=0)
        for s in seams:                           # the jump between two placed clips is not
            if 0 < s < frames:                    # capture motion: neither a slide to keep
                step[s] = step[s + 1] if s + 1 < frames else 0.0  # nor a contact break
        speed = np.linalg.norm(step, axis=1)
        speed[0] = speed[1] if frames > 1 else 0.0
        track = np.cumsum(step, axis=0)           # the capture's own toe path, seams removed
        planted = (toe_raw[:, 2] < LOCK_HEIGHT) & (speed < LOCK_STEP)
        # a contact that touches the seam window is locked over its whole run, so the lock
        # never lets go of a foot that is still on the floor
        runs = [r for r in contact_runs(planted) if r[1] > r[0] and window[r[0]:r[1] + 1].any()]
        if not runs:
            continue
        pos, world = forward_positions(skeleton, root, rot, with_rotations=True)
        # each contact run pins the ankle xy (and the foot's angle) to where it began; around
        # the run the correction at its first/last frame fades out as an offset, so a foot in
        # swing keeps its own motion (no lag, no catch-up snap)
        weight = np.zeros(frames)
        acc_xy = np.zeros((frames, 2))
        acc_q = np.zeros((frames, 4))
        acc_w = np.zeros(frames)
        ramp = 1.0 - np.arange(1, RAMP + 1) / (RAMP + 1)
        for a, b in runs:
            anchor = pos[a, ankle, :2]
            anchor_q = world[a, ankle]
            corr = np.zeros((frames, 2))
            corr_q = np.tile(world[:, ankle][:1] * 0, (frames, 1))
            w_run = np.zeros(frames)
            w_run[a:b + 1] = 1.0
            # the pinned foot moves exactly as the capture's foot does (slow pivots and
            # shuffles are kept); only what the stitch added is taken out
            corr[a:b + 1] = anchor + (track[a:b + 1] - track[a]) - pos[a:b + 1, ankle, :2]
            # rotation offsets that take the foot to its anchor angle
            offs = quat_mul(anchor_q[None], quat_inv(world[:, ankle]))
            corr_q[a:b + 1] = offs[a:b + 1]
            for edge, side in ((a, np.arange(a - 1, a - RAMP - 1, -1)),
                               (b, np.arange(b + 1, b + RAMP + 1))):
                ok = (side >= 0) & (side < frames)
                frames_ok, w_ok = side[ok], ramp[ok]
                better = w_ok > w_run[frames_ok]
                frames_ok, w_ok = frames_ok[better], w_ok[better]
                w_run[frames_ok] = w_ok
                corr[frames_ok] = corr[edge]
                corr_q[frames_ok] = offs[edge]
            acc_xy += w_run[:, None] * corr
            acc_q += w_run[:, None] * corr_q * np.where(corr_q[:, :1] < 0, -1.0, 1.0)
            acc_w += w_run
            weight = np.maximum(weight, w_run)
        has = acc_w > 0
        target = pos[:, ankle].copy()
        # the ankle's height follows the capture's, its seam jump stitched on the foot itself:
        # stitching the joints otherwise drags a swinging foot down to the floor
        target[window, 2] = _stitched_height(raw_positions[:, ankle, 2], seams, radius)[window]
        weight_ik = np.where(window, 1.0, weight)
        # weight-normalised correction times the strongest weight: overlapping runs blend
        mean_corr = np.zeros((frames, 2))
        mean_corr[has] = acc_xy[has] / acc_w[has, None]
        target[:, :2] += mean_corr * weight[:, None]
        off_q = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (frames, 1))
        off_q[has] = acc_q[has] / np.linalg.norm(acc_q[has], axis=1, keepdims=True)
        ident = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (frames, 1))
        off_q = quat_nlerp(ident, off_q, weight[:, None])
        foot_q = quat_mul(off_q, world[:, ankle])
        idx = np.flatnonzero(weight_ik > 0)
        if not idx.size:
            continue
        H, K, A = pos[idx, hip], pos[idx, knee], pos[idx, ankle]
        T = target[idx]
        l1 = np.linalg.norm(K - H, axis=1)
        l2 = np.linalg.norm(A - K, axis=1)
        d_vec = T - H
        d = np.clip(np.linalg.norm(d_vec, axis=1), np.abs(l1 - l2) + 1e-4, l1 + l2 - 1e-4)
        axis = d_vec / np.linalg.norm(d_vec, axis=1, keepdims=True)
        # the knee bends the way the animated leg bends: its offset from the animated
        # hip-ankle line (well defined while the leg is bent, unlike its offset from the new
        # hip-target line, which flips when the target passes under the knee)
        old_axis = (A - H) / np.linalg.norm(A - H, axis=1, keepdims=True)
        bend = (K - H) - np.sum((K - H) * old_axis, axis=1, keepdims=True) * old_axis
        pole = bend - np.sum(bend * axis, axis=1, keepdims=True) * axis
        pole_n = np.linalg.norm(pole, axis=1, keepdims=True)
        fallback = np.cross(axis, np.array([0.0, 0.0, 1.0]))
        pole = np.where(pole_n > 1e-6, pole / np.maximum(pole_n, 1e-9), fallback)
        cos_h = np.clip((l1 ** 2 + d ** 2 - l2 ** 2) / (2 * l1 * d), -1.0, 1.0)
        K_new = H + axis * (l1 * cos_h)[:, None] + pole * (l1 * np.sqrt(1 - cos_h ** 2))[:, None]
        r1 = _rotation_between(K - H, K_new - H)
        A_after = K_new + _rotate(r1, A - K)
        r2 = _rotation_between(A_after - K_new, T - K_new)
        w_hip_parent = world[idx, parents[hip]]
        w_up = world[idx, hip]
        w_leg = world[idx, knee]
        w_foot = foot_q[idx]                     # a planted foot keeps its angle
        w_up_new = quat_mul(r1, w_up)
        w_leg_new = quat_mul(r2, quat_mul(r1, w_leg))
        rot[idx, hip] = quat_mul(quat_inv(w_hip_parent), w_up_new)
        rot[idx, knee] = quat_mul(quat_inv(w_up_new), w_leg_new)
        rot[idx, ankle] = quat_mul(quat_inv(w_leg_new), w_foot)
    return rot


def _stitched_height(z: np.ndarray, seams: list[int], radius: int) -> np.ndarray:
    """Heights z (F,) with each seam's jump split and faded out on both sides (the thesis's
    Stitch, applied to one joint's height instead of to the joint rotations)."""
    out = np.asarray(z, dtype=np.float64).copy()
    frames = len(out)
    fade = np.cos(0.5 * np.pi * np.arange(radius + 1) / max(radius, 1))   # 0 at the window's ends
    for s in seams:
        if not 2 <= s < frames:
            continue
        jump = z[s] - (2.0 * z[s - 1] - z[s - 2])
        before = np.arange(s - 1, s - radius - 2, -1)
        after = np.arange(s, s + radius + 1)
        ok_b, ok_a = before >= 0, after < frames
        out[before[ok_b]] += 0.5 * jump * fade[ok_b]
        out[after[ok_a]] -= 0.5 * jump * fade[ok_a]
    return out


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    from ..motion.rotations import quat_rotate
    return quat_rotate(q, v)
