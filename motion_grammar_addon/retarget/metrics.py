"""How faithful a retarget is, measured from its output alone, beside a naive baseline.

* ``direction_errors``: angle between each mapped bone's world direction on the source and
  on the target (legs reported apart while their foot is locked: the IK bends them);
* ``hips_path_error``: the target's hips point against the plan's root path on the floor;
* ``foot_drift``: how far a pinned foot joint moves during each contact;
* ``penetration``: how far a toe or ankle goes below its rest height above the floor;
* ``ball_hand_error``: change of the ball's distance to the holding palm during holds.
``naive_copy`` is the classic baseline: every mapped bone copies the source's world rotation
change from rest, the hips copy the source's position.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import ball as ball_mod
from .ball import HOLD, source_palms, target_palms
from ..motion.rotations import quat_to_matrix
from .geometry import angle_between
from .records import TargetRig, WorldPose
from .roles import BODY_ROLES, SIDES
from .solve import Retargeted, solve_pose


def _target_dir(res: Retargeted, role: str) -> np.ndarray:
    nxt = res.aims[role]
    b = res.roles[role]
    if nxt is not None:
        return res.heads[:, res.roles[nxt]] - res.heads[:, b]
    return res.tip(b) - res.heads[:, b]


def _source_dir(src: WorldPose, names: dict[str, str], role: str,
                aims: dict[str, str | None]) -> np.ndarray:
    nxt = aims[role]
    j = src.index(names[role])
    if nxt is not None:
        return src.positions[:, src.index(names[nxt])] - src.positions[:, j]
    tip = src.tips.get(j)
    if tip is None:
        kids = [k for k, p in enumerate(src.parents) if p == j]
        tip = src.rest_rotations[j].T @ (src.rest_positions[kids[0]] - src.rest_positions[j])
    return src.rotations[:, j] @ tip


def locked_frames(res: Retargeted, side: str, frames: int) -> np.ndarray:
    mask = np.zeros(frames, dtype=bool)
    for a, b, _ in res.contacts.get(side, []):
        mask[a:b + 1] = True
    return mask


def direction_errors(src: WorldPose, names: dict[str, str], res: Retargeted):
    """(free (N,) degrees over all bones and frames, locked legs (M,) degrees)."""
    both = set(res.roles)
    free, locked = [], []
    F = src.num_frames
    for role in BODY_ROLES:
        if role not in both:
            continue
        err = np.degrees(angle_between(_source_dir(src, names, role, res.aims),
                                       _target_dir(res, role)))
        side = role[-1] if role[:-2] in ("thigh", "shin") else None
        if side is not None:
            mask = locked_frames(res, side, F)
            free.append(err[~mask])
            locked.append(err[mask])
        else:
            free.append(err)
    return np.concatenate(free), (np.concatenate(locked) if locked else np.zeros(0))


def baked(res: Retargeted) -> Retargeted:
    """``res`` with its heads and rotations recomputed from the channels it keys alone, as
    Blender evaluates them (``pose_bone.matrix = parent.matrix @ parent.rest^-1 @ rest @
    basis``, unkeyed bones at rest, the object matrix on top): measures taken on this are
    measures of the baked output, in the target's world space."""
    rig = res.rig
    F, n = res.quaternions.shape[0], len(rig.bones)
    basis = np.tile(np.eye(4), (F, n, 1, 1))
    keyed = np.tile(np.eye(4), res.quaternions.shape[:2] + (1, 1))
    keyed[..., :3, :3] = quat_to_matrix(res.quaternions)
    keyed[..., :3, 3] = np.where(res.moving[None, :, None], res.locations, 0.0)
    basis[:, np.asarray(res.keyed)] = keyed
    inv = np.linalg.inv(rig.rest)
    arm = np.empty((F, n, 4, 4))
    for j, p in enumerate(rig.parents):
        base = rig.rest[j] if p < 0 else arm[:, p] @ (inv[p] @ rig.rest[j])
        arm[:, j] = base @ basis[:, j]
    m = rig.matrix_world
    rot = m[:3, :3] / np.cbrt(abs(np.linalg.det(m[:3, :3])))
    heads = arm[:, :, :3, 3] @ m[:3, :3].T + m[:3, 3]
    hips = heads[:, res.roles["hips"]]
    # the hips point keeps its offset from the hips head (a rigid point of the pelvis)
    off = np.einsum("fji,fj->fi", res.world[:, res.roles["hips"]], res.hips_point
                    - res.heads[:, res.roles["hips"]])
    world = np.einsum("ij,fbjk->fbik", rot, arm[:, :, :3, :3])
    point = hips + np.einsum("fij,fj->fi", world[:, res.roles["hips"]], off)
    return dataclasses.replace(res, heads=heads, world=world, hips_point=point)


def hips_path_error(res: Retargeted, root_path: np.ndarray) -> float:
    """RMS (m) of the target's hips point against the plan's root path on the floor."""
    d = res.hips_point[:, :2] - np.asarray(root_path)[:, :2]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def foot_drift(res: Retargeted) -> np.ndarray:
    """Per contact (m): the largest distance of the pinned joint from where it stands."""
    out = []
    for s in SIDES:
        toe = res.roles.get(f"toe.{s}", res.roles[f"foot.{s}"])
        for a, b, mode in res.contacts.get(s, []):
            p = res.heads[a:b + 1, toe if mode == "toe" else res.roles[f"foot.{s}"], :2]
            out.append(float(np.max(np.linalg.norm(p - p.mean(axis=0), axis=1))) * 2.0
                       if len(p) > 1 else 0.0)
    return np.asarray(out)


def contact_slide(res: Retargeted) -> np.ndarray:
    """Per contact (m): the largest distance between any two floor positions of the pinned
    joint (how far the foot slides; ``foot_drift``'s twice-the-largest-distance-from-the-mean
    bounds it from above)."""
    out = []
    for s in SIDES:
        toe = res.roles.get(f"toe.{s}", res.roles[f"foot.{s}"])
        for a, b, mode in res.contacts.get(s, []):
            p = res.heads[a:b + 1, toe if mode == "toe" else res.roles[f"foot.{s}"], :2]
            out.append(float(np.max(np.linalg.norm(p[:, None] - p[None], axis=2))))
    return np.asarray(out)


def contact_drift(heads: np.ndarray, roles: dict[str, int], contacts) -> np.ndarray:
    """``foot_drift`` on any heads array with the contacts of a retarget (for the baseline)."""
    out = []
    for s in SIDES:
        toe = roles.get(f"toe.{s}", roles[f"foot.{s}"])
        for a, b, mode in contacts.get(s, []):
            p = heads[a:b + 1, toe if mode == "toe" else roles[f"foot.{s}"], :2]
            out.append(float(np.max(np.linalg.norm(p - p.mean(axis=0), axis=1))) * 2.0
                       if len(p) > 1 else 0.0)
    return np.asarray(out)


def penetration(heads: np.ndarray, roles: dict[str, int], sole: dict[str, float],
                floor: float = 0.0) -> float:
    """Deepest (m) a toe or ankle joint goes below its rest height above the floor."""
    worst = 0.0
    for s in SIDES:
        for role, key in ((f"foot.{s}", "ankle"), (f"toe.{s}", "toe")):
            if role in roles:
                worst = max(worst, float(np.max(floor + sole[key] - heads[:, roles[role], 2])))
    return max(worst, 0.0)


def ball_hand_error(ball_s: np.ndarray, ball_t: np.ndarray,
                    src_hands: list[tuple[np.ndarray, np.ndarray]],
                    tgt_hands: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Per held frame (m): change of the ball's distance to what holds it: the nearest source
    palm within ``HOLD``, or the midpoint of a player's two palms when both are (a two-hand
    hold). ``*_hands`` are (left palm, right palm) per player, source and target alike."""
    def refs(hands):
        out = []
        for left, right in hands:
            out += [left, right, 0.5 * (left + right)]
        return np.stack(out)                                   # (3P, F, 3)

    rs, rt = refs(src_hands), refs(tgt_hands)
    d_s = np.linalg.norm(rs - ball_s[None], axis=2)
    d_t = np.linalg.norm(rt - ball_t[None], axis=2)
    f = np.arange(len(ball_s))
    palms = d_s.reshape(-1, 3, len(f))[:, :2]                  # (P, 2, F)
    two = (palms < ball_mod.TWO_HAND).all(axis=1)              # (P, F)
    d_pick = d_s.copy()
    d_pick.reshape(-1, 3, len(f))[:, 2][~two] = np.inf         # midpoint only for two hands
    d_pick.reshape(-1, 3, len(f))[:, :2][np.repeat(two[:, None], 2, axis=1)] = np.inf
    k = np.argmin(d_pick, axis=0)
    held = palms.min(axis=1).min(axis=0) < HOLD
    return np.abs(d_t[k, f] - d_s[k, f])[held]


@dataclass
class Naive:
    """Heads of the naive rotation copy (``naive_copy``)."""

    heads: np.ndarray
    roles: dict[str, int]
    hips_point: np.ndarray


def naive_copy(src: WorldPose, names: dict[str, str], res: Retargeted) -> Naive:
    """The classic baseline on the same rig and map: world rotation change from rest copied
    bone for bone, the hips placed at the source's hips."""
    rig: TargetRig = res.rig
    _, T0, _ = rig.world_rest()
    W = {}
    for role, b in res.roles.items():
        j = src.index(names[role])
        W[role] = src.rotations[:, j] @ src.rest_rotations[j].T @ T0[b]
    hips = src.positions[:, src.index(names["hips"])]
    heads, _ = solve_pose(rig, W, res.roles, hips)
    return Naive(heads=heads, roles=res.roles, hips_point=heads[:, res.roles["hips"]])


def naive_direction_errors(src: WorldPose, names: dict[str, str], res: Retargeted,
                           naive: Naive) -> np.ndarray:
    both = set(res.roles)
    out = []
    for role in BODY_ROLES:
        if role not in both:
            continue
        nxt = res.aims[role]
        b = res.roles[role]
        if nxt is None:
            continue
        d_t = naive.heads[:, res.roles[nxt]] - naive.heads[:, b]
        out.append(np.degrees(angle_between(_source_dir(src, names, role, res.aims), d_t)))
    return np.concatenate(out)


__all__ = ["baked", "contact_slide", "direction_errors", "hips_path_error", "foot_drift", "contact_drift", "penetration",
           "ball_hand_error", "naive_copy", "naive_direction_errors", "source_palms",
           "target_palms"]
