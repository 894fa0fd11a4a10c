"""Foot locking around seams: keep a foot that is planted in the capture planted in the scene.

Stitching spreads a seam's pose difference over a few frames, which slides a foot that the
capture had planted and drags a swinging one along (or into) the floor. Around every seam
each leg gets a target for its whole foot (toe position and foot orientation), reached with
an analytic IK on hip-knee-ankle that keeps the knee the capture's hinge:

* contacts (``contact_steps``): runs of frame steps in which the capture's toe is low and
  still (toe held), or its ankle is (heel down, toe up: heel held), grown over the slower
  touch-down and push-off steps next to them. Every contact that touches a seam's window is
  pinned over its whole length: a held toe stays where it is (it follows only the
  capture's own still steps, below ``CORE_STEP``: a slow pivot or creep), a held heel keeps
  the ankle so while the foot turns about it. The anchor is the mean of the stitched foot
  over the contact, so a contact across a seam lands between the two clips' planted
  positions, where the stitched body can reach it;
* orientation and height: the capture's own (the foot rolls, pivots and sets down as in the
  capture), the seam's jump split between the clips as the Stitch splits the joints' jumps;
  a joint held on one side of a seam only keeps the capture's own height and angle there,
  and its side of the jump goes to the frames where the foot is free;
* between contacts and out to ``RAMP`` frames beyond them the corrections are interpolated
  along the distance the capture's foot travels: a seam's jump and a pinned foot's catch-up
  happen while the foot swings, never while it stands.

Only hip, knee and ankle rotations are rewritten; the root never changes. Where the stitched
body cannot reach a pinned toe with the knee bent at least as much as ``REACH`` allows, the
heel comes up (up to ``HEEL_RAISE``, the foot no steeper than ``FOOT_PITCH``), and beyond
that the foot slides (it is not lifted). That happens at seams whose clips plant the same
foot far apart (e.g. a run cycle followed by itself): without moving the root, only a step
the capture does not have could keep such a foot still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion.fk import pose_kinematics
from ..motion.rotations import quat_exp, quat_inv, quat_log, quat_mul, quat_rotate
from ..motion.skeleton import find_joint
from .stitch import STITCH_FRAMES, stitch_all

LOCK_HEIGHT = 0.07    # m: a toe this low in the capture can be planted ...
HEEL_HEIGHT = 0.13    # m: ... or an ankle this low (heel down, toe up; the ankle is ~10 cm up)
CORE_STEP = 0.025     # m/frame: ... when it moves less than this from one frame to the next
LOCK_STEP = 0.06      # m/frame: a contact grows over steps slower than this (touch-down and
EXTEND = 2            # push-off) by up to EXTEND steps on each side
MERGE_GAP = 2         # frame steps: a foot that stays low between two contacts stays pinned
MIN_SWING = 2         # frames: chosen contacts closer than this are pinned as one
RAMP = 6              # frames over which position and angle corrections fade beyond a contact
Z_RAMP = 3            # frames over which height corrections do (a foot lifts off, sets down)
TRAVEL_EPS = 0.002    # m/frame added to the foot's travel so a still foot still ramps
REACH = 0.985         # of the leg's length: the IK never straightens a knee further ...
HEEL_RAISE = np.radians(45.0)  # ... a toe beyond reach raises the heel by up to this,
FOOT_PITCH = np.radians(70.0)  # to a foot pitched down by this at most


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
        ids = [find_joint(skeleton, f"{side}UpLeg"), find_joint(skeleton, f"{side}Leg"),
               find_joint(skeleton, f"{side}Foot"),
               find_joint(skeleton, f"{side}Toe", f"{side}ToeBase")]
        if all(i is not None for i in ids):
            out.append(tuple(ids))
    return out


def contact_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive [start, end] runs of True in a boolean array."""
    m = np.asarray(mask, dtype=bool)
    if not m.size:
        return []
    edges = np.diff(np.r_[0, m.astype(np.int8), 0])
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _capture_steps(p: np.ndarray, seams: list[int]) -> np.ndarray:
    """Steps (F-1, k) of a capture track, the cut at every seam (step s-1 -> s) replaced by
    the mean of its neighbours: the jump between two placed clips is not capture motion."""
    d = np.diff(p, axis=0)
    n = len(d)
    for s in seams:
        c = s - 1
        if 0 <= c < n:
            nb = [i for i in (c - 1, c + 1) if 0 <= i < n and i + 1 not in seams]
            d[c] = np.mean(d[nb], axis=0) if nb else 0.0
    return d


def _interp_keys(travel: np.ndarray, keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Values (F, k) known at ``keys`` (bool F), linearly interpolated along ``travel``."""
    out = np.zeros_like(values)
    if not keys.any():
        return out
    xp = travel[keys]
    for c in range(values.shape[1]):
        out[:, c] = np.interp(travel, xp, values[keys, c])
    return out


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    if radius <= 0 or not mask.any():
        return mask.copy()
    c = np.cumsum(np.r_[0, mask.astype(np.int64)])
    n = len(mask)
    i = np.arange(n)
    lo = np.maximum(i - radius, 0)
    hi = np.minimum(i + radius + 1, n)
    return (c[hi] - c[lo]) > 0


def contact_steps(raw_pos: np.ndarray, toe: int, ankle: int, seams: list[int]):
    """Planted frame steps of one leg in the capture: (planted (F-1,), toe_mode (F-1,)).

    A contact is a run of steps in which the toe is low at both ends and moves less than
    ``CORE_STEP`` (toe mode: the toe stays put), or the ankle does (heel mode: the ankle stays
    put, the foot turns about it). It grows by up to ``EXTEND`` steps on each side while the
    foot is low and moves less than ``LOCK_STEP`` (a foot settling or leaving: the touch-down
    and push-off slides of the capture), and two contacts up to ``MERGE_GAP`` steps apart
    with the foot low in between become one.
    """
    toe_p, ank_p = raw_pos[:, toe], raw_pos[:, ankle]
    toe_v = np.linalg.norm(_capture_steps(toe_p[:, :2], seams), axis=1)
    ank_v = np.linalg.norm(_capture_steps(ank_p[:, :2], seams), axis=1)
    toe_low = toe_p[:, 2] < LOCK_HEIGHT
    heel_low = ank_p[:, 2] < HEEL_HEIGHT
    toe_both = toe_low[:-1] & toe_low[1:]
    heel_both = heel_low[:-1] & heel_low[1:]
    toe_core = toe_both & (toe_v < CORE_STEP)
    heel_core = heel_both & (ank_v < CORE_STEP)
    toe_step = toe_both & (toe_v < LOCK_STEP)
    heel_step = heel_both & (ank_v < LOCK_STEP)
    planted = toe_core | heel_core
    grow = toe_step | heel_step
    for _ in range(EXTEND):
        near = np.zeros_like(planted)
        near[1:] |= planted[:-1]
        near[:-1] |= planted[1:]
        planted |= near & grow
    low_step = toe_both | heel_both
    runs = contact_runs(planted)
    for (a0, b0), (a1, _b1) in zip(runs[:-1], runs[1:]):
        if a1 - b0 - 1 <= MERGE_GAP and low_step[b0 + 1:a1].all():
            planted[b0 + 1:a1] = True
    # the toe holds the foot while it is low and slow, or low where the heel is not holding
    toe_mode = planted & toe_both & (toe_step | ~heel_step)
    return planted, toe_mode


def lock_feet(skeleton, root: np.ndarray, rot: np.ndarray, raw_root: np.ndarray,
              raw_rot: np.ndarray, bounds: list[int], delta: int = STITCH_FRAMES) -> np.ndarray:
    """Return rotations with planted feet pinned near seams (the root is left untouched).

    ``root``/``rot``: the stitched motion; ``raw_root``/``raw_rot``: the placed clips before
    stitching (the capture); ``bounds`` = [0, seam_1, ..., seam_n, F] as for the stitch.
    Per leg: its contacts (``_leg_contacts``), then the foot's target orientation, height and
    floor position, then the two-bone IK over the frames that change.
    """
    legs = _legs(skeleton)
    frames = len(root)
    seams = [int(s) for s in bounds[1:-1] if 0 < s < frames]
    if not legs or not seams or frames < 3:
        return rot
    window = np.zeros(frames, dtype=bool)     # where the stitch changes the motion
    for s in seams:
        window[max(0, s - delta - 1):min(frames, s + delta + 1)] = True
    parents = np.asarray(skeleton.parents)
    pos, world = pose_kinematics(skeleton, root, rot, with_rotations=True)
    raw_pos, raw_world = pose_kinematics(skeleton, raw_root, raw_rot, with_rotations=True)
    rot = rot.copy()
    for hip, knee, ankle, toe in legs:
        toe_off = np.asarray(skeleton.offsets[toe], dtype=np.float64)
        c = _leg_contacts(raw_pos, toe, ankle, seams, window)
        # the capture's foot travel (seam cut removed): corrections move along it
        travel = np.r_[0.0, np.cumsum(np.linalg.norm(
            _capture_steps(raw_pos[:, toe], seams), axis=1) + TRAVEL_EPS)]
        q_foot = _foot_orientation(raw_world[:, ankle], c, travel, bounds, delta)
        foot_vec = quat_rotate(q_foot, np.broadcast_to(toe_off, (frames, 3)))   # ankle -> toe
        z_target = _foot_height(raw_pos, toe, ankle, c, travel, foot_vec, bounds, delta)
        xy_target = _foot_floor_position(raw_pos, pos, toe, ankle, c, travel, foot_vec, seams,
                                         window)
        target = np.column_stack([xy_target, z_target])
        changed = window | (np.abs(target - pos[:, toe]).max(axis=1) > 1e-9)
        idx = np.flatnonzero(changed)
        if not idx.size:
            continue
        raise_weight = _heel_raise_weight(c.toe_frame)
        rot[idx] = _leg_ik(rot[idx], pos[idx], world[idx], parents, hip, knee, ankle,
                           target[idx], q_foot[idx], toe_off, skeleton.offsets[knee],
                           skeleton.offsets[ankle], knee_hinge(skeleton, rot, knee),
                           raise_weight[idx])
    return rot


@dataclass
class _LegContacts:
    """One leg's contacts around the seams, as frame masks (F,) unless noted."""

    planted: np.ndarray      # (F-1,) planted steps, chosen contacts merged
    toe_mode: np.ndarray     # (F-1,) steps the toe holds (else the heel)
    chosen: list[tuple[int, int]]   # frame runs pinned (they touch a seam's window)
    in_run: np.ndarray       # frames of chosen contacts
    other: np.ndarray        # frames of contacts left as captured
    toe_frame: np.ndarray    # the toe holds the foot
    heel_frame: np.ndarray   # the heel does
    own_toe: np.ndarray      # the toe holds it on one side of a seam only (keeps the capture's)
    own_heel: np.ndarray
    far: np.ndarray          # corrections are zero here (position and angle) ...
    far_z: np.ndarray        # ... and height


def _leg_contacts(raw_pos: np.ndarray, toe: int, ankle: int, seams: list[int],
                  window: np.ndarray) -> _LegContacts:
    """Which contacts of one leg are pinned, which joint holds the foot on each frame, and
    where its corrections are known to be zero."""
    frames = len(window)
    planted, toe_mode = contact_steps(raw_pos, toe, ankle, seams)
    # frame runs [a, b] of the contacts (a planted step t joins frames t and t + 1)
    runs = [(a, b + 1) for a, b in contact_runs(planted)]
    chosen = [r for r in runs if window[r[0]:r[1] + 1].any()]
    # contacts with (almost) no frame between them, e.g. one ending at a seam and one
    # beginning there, are one contact: the foot cannot jump from one anchor to the other
    merged = []
    for a, b in chosen:
        if merged and a - merged[-1][1] <= MIN_SWING:
            planted[merged[-1][1]:a] = True
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    chosen = merged
    runs = [r for r in runs if not any(c[0] <= r[0] and r[1] <= c[1] for c in chosen)] + chosen
    in_run = np.zeros(frames, dtype=bool)
    other = np.zeros(frames, dtype=bool)
    for a, b in runs:
        (in_run if (a, b) in chosen else other)[a:b + 1] = True
    # which joint holds the foot: the toe (toe-mode steps), else the heel
    step_in = in_run[:-1] & in_run[1:] & planted
    toe_frame = np.zeros(frames, dtype=bool)
    toe_frame[:-1] |= step_in & toe_mode
    toe_frame[1:] |= step_in & toe_mode
    heel_frame = in_run & ~toe_frame
    # a joint held on both sides of a seam gets the seam's jump split (thesis Stitch, the
    # two clips' planted heights meet halfway); held on one side only it keeps the
    # capture's own height and angle there, and the jump goes to the frames it is free
    straddle = {}
    for name, mode in (("toe", step_in & toe_mode), ("heel", step_in & ~toe_mode)):
        mask = np.zeros(frames, dtype=bool)
        for a, b in contact_runs(mode):
            if any(a < s <= b for s in seams):
                mask[a:b + 2] = True
        straddle[name] = mask
    # corrections are known where a joint holds the foot and are zero far from chosen
    # contacts and on other contacts (those stay as captured); in between they are
    # interpolated along the foot's travel
    return _LegContacts(planted=planted, toe_mode=toe_mode, chosen=chosen, in_run=in_run,
                        other=other, toe_frame=toe_frame, heel_frame=heel_frame,
                        own_toe=toe_frame & ~straddle["toe"],
                        own_heel=heel_frame & ~straddle["heel"],
                        far=other | ~_dilate(in_run, RAMP),
                        far_z=other | ~_dilate(in_run, Z_RAMP))


def _foot_orientation(q_capture: np.ndarray, c: _LegContacts, travel: np.ndarray,
                      bounds: list[int], delta: int) -> np.ndarray:
    """World foot orientation (F, 4): the capture's, seam jump stitched; where the toe holds
    the foot on one side of a seam, unstitched (the foot turns about the heel in its free
    frames)."""
    q_stitched = q_capture.copy()
    stitch_all(None, q_stitched, bounds, delta)
    # a heel-held foot near the toe-held part of its contact turns between the two
    heel_keyed = c.heel_frame & ~_dilate(c.toe_frame, Z_RAMP)
    own_q = c.own_toe | (c.own_heel & heel_keyed)
    q_key = np.zeros((len(q_capture), 3))
    q_key[own_q] = quat_log(quat_mul(quat_inv(q_stitched[own_q]), q_capture[own_q]))
    return quat_mul(q_stitched, quat_exp(_interp_keys(travel, c.far | c.toe_frame | heel_keyed,
                                                      q_key)))


def _foot_height(raw_pos: np.ndarray, toe: int, ankle: int, c: _LegContacts,
                 travel: np.ndarray, foot_vec: np.ndarray, bounds: list[int],
                 delta: int) -> np.ndarray:
    """Target toe height (F,): the capture's, seam jump stitched, of the toe or, while only
    the heel is down, of the ankle (the toe then follows the foot's angle)."""
    frames = len(raw_pos)
    heights = []
    for joint, held, own in ((toe, c.toe_frame, c.own_toe), (ankle, c.heel_frame, c.own_heel)):
        z_capture = raw_pos[:, joint, 2]
        z_stitched = z_capture.copy()
        stitch_all(z_stitched, None, bounds, delta)
        z_key = np.zeros((frames, 1))
        z_key[own, 0] = z_capture[own] - z_stitched[own]
        heights.append(z_stitched + _interp_keys(travel, c.far_z | held, z_key)[:, 0])
    z_target = np.where(c.heel_frame, heights[1] + foot_vec[:, 2], heights[0])
    # never below the floor (nor below the capture's own toe, where that is lower): a
    # stitched jump can push a foot that sets down by itself into the floor
    return np.maximum(z_target, np.minimum(raw_pos[:, toe, 2], 0.0))


def _foot_floor_position(raw_pos: np.ndarray, pos: np.ndarray, toe: int, ankle: int,
                         c: _LegContacts, travel: np.ndarray, foot_vec: np.ndarray,
                         seams: list[int], window: np.ndarray) -> np.ndarray:
    """Target toe position on the floor (F, 2).

    The capture's toe path with the seams' cuts taken out (``track``) differs from the placed
    clips by a constant per clip; far from seams the foot is where its clip puts it, over a
    chosen contact it stays put (at the mean of the stitched foot over the contact, the
    stitched body's own choice), and in between the offset is interpolated along the foot's
    travel: the seam's jump is absorbed while the foot swings, never while it stands."""
    raw_xy = raw_pos[:, toe, :2]
    track = raw_xy[0] + np.vstack([np.zeros((1, 2)), np.cumsum(
        _capture_steps(raw_xy, seams), axis=0)])
    xy_key = raw_xy - track
    xy_keys = c.other | ~(_dilate(c.in_run, RAMP) | window)
    # a held toe moves as the capture's does over its still steps (a slow pivot or creep
    # is kept; the touch-down and push-off slides and the stitch's drift are taken out);
    # a held heel likewise, the toe turning about it with the foot
    toe_step = _capture_steps(raw_xy, seams)
    ank_step = _capture_steps(raw_pos[:, ankle, :2], seams)
    toe_inc = np.where(np.linalg.norm(toe_step, axis=1, keepdims=True) < CORE_STEP,
                       toe_step, 0.0)
    heel_inc = np.diff(foot_vec[:, :2], axis=0) + np.where(
        np.linalg.norm(ank_step, axis=1, keepdims=True) < CORE_STEP, ank_step, 0.0)
    base = pos[:, toe, :2]
    for a, b in c.chosen:
        inc = np.where(c.toe_mode[a:b, None], toe_inc[a:b], heel_inc[a:b])
        d = np.vstack([np.zeros((1, 2)), np.cumsum(inc, axis=0)])
        anchor = np.mean(base[a:b + 1] - d, axis=0)
        xy_key[a:b + 1] = anchor + d - track[a:b + 1]
    xy_keys |= c.in_run
    return track + _interp_keys(travel, xy_keys, xy_key)


def _heel_raise_weight(toe_frame: np.ndarray) -> np.ndarray:
    """How far the heel may come up (F,): fully for a held toe, fading out over Z_RAMP frames
    after it lets go; not for a foot in the air that merely cannot reach its path."""
    held = np.where(toe_frame, 0, Z_RAMP + 1).astype(np.float64)
    for shift in range(1, Z_RAMP + 1):
        held[shift:] = np.minimum(held[shift:], held[:-shift] + shift)
        held[:-shift] = np.minimum(held[:-shift], held[shift:] + shift)
    return np.clip(1.0 - held / (Z_RAMP + 1), 0.0, 1.0)


def _heel_raise(P: np.ndarray, v: np.ndarray, d_max: np.ndarray,
                weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest angle phi >= 0 turning the foot about its toe, heel up, so the ankle
    ``toe - R(phi) v`` comes within ``d_max`` of the hip (P = toe - hip, v = ankle to toe),
    at most ``weight`` x HEEL_RAISE and FOOT_PITCH allow (that much where even it is not
    enough)."""
    n = np.cross(v, np.array([0.0, 0.0, 1.0]))
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    w = np.cross(n, v)                       # v turned 90 degrees up about n
    b = np.sum(P * v, axis=1)
    c = np.sum(P * w, axis=1)
    g = 0.5 * (np.sum(P * P, axis=1) + np.sum(v * v, axis=1) - d_max ** 2)
    rho = np.maximum(np.hypot(b, c), 1e-9)
    beta = np.arctan2(c, b)                  # |A - H|^2 = ... - 2 rho cos(phi + beta)
    gamma = np.arccos(np.clip(g / rho, -1.0, 1.0))
    phi = np.where(g <= b, 0.0, np.mod(-beta - gamma, 2 * np.pi))
    phi = np.where(phi > np.pi, 0.0, phi)    # reachable only by turning the heel down
    # never steeper than FOOT_PITCH (ankle-to-toe below the horizontal; about 37 degrees
    # standing, under 55 in 90% of the capture's low-toe frames)
    pitch = np.arcsin(np.clip(-v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-9), -1, 1))
    most = np.clip(FOOT_PITCH - pitch, 0.0, HEEL_RAISE * weight)
    return np.where(g / rho > 1.0, most, np.minimum(phi, most)), n


def knee_hinge(skeleton, rot: np.ndarray, knee: int) -> np.ndarray:
    """The knee's hinge axis in its parent's (the thigh's) frame, flexion positive about it:
    the mean direction of the knee's rotations in ``rot`` (a capture's knee turns about one
    axis); without a bent knee to learn from, the axis normal to the bone and to +x."""
    v = np.sum(quat_log(rot[:, knee]), axis=0)
    if np.linalg.norm(v) > 1e-3:
        return v / np.linalg.norm(v)
    n = np.cross(np.asarray(skeleton.offsets[knee], dtype=np.float64), [0.0, 0.0, 1.0])
    return n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-9 else np.array([0.0, 1.0, 0.0])


def _reachable(p: np.ndarray, reach: np.ndarray, lateral: float = 0.05) -> np.ndarray:
    """The point on the sphere |q| = reach nearest to p (N, 3), heights weighing 1/lateral
    times more than horizontal distances: an ankle out of reach comes in horizontally (the
    foot slides rather than lifts) while it can, and still moves continuously where the
    height itself is out of reach."""
    h2 = np.sum(p[:, :2] ** 2, axis=1)
    z2 = p[:, 2] ** 2
    lo = np.full(len(p), -30.0)                # log of the Lagrange multiplier
    hi = np.full(len(p), 10.0)
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        mu = np.exp(mid)
        f = h2 * (lateral / (lateral + mu)) ** 2 + z2 / (1.0 + mu) ** 2 - reach ** 2
        lo, hi = np.where(f > 0, mid, lo), np.where(f > 0, hi, mid)
    mu = np.exp(hi)[:, None]
    return np.concatenate([p[:, :2] * lateral / (lateral + mu), p[:, 2:] / (1.0 + mu)], axis=1)


def _leg_ik(rot, pos, world, parents, hip, knee, ankle, toe_target, q_foot, toe_off,
            knee_off, ankle_off, hinge, raise_weight):
    """Hip, knee and ankle rotations that put the toe at ``toe_target`` with the foot at world
    orientation ``q_foot``.

    The knee stays a hinge (``hinge``, flexion >= 0, as in the capture): its flexion gives the
    hip-ankle distance, then the thigh turns by the shortest arc from its animated direction
    to the target, so the knee keeps pointing the way the animated knee points.
    Reach: the knee never straightens beyond the animated leg or ``REACH`` of the leg's
    length. A toe beyond that keeps its place and the heel comes up instead (the foot turns
    about the toe by up to ``HEEL_RAISE``, as a foot left behind does); beyond even that the
    ankle comes in horizontally (``_reachable``): the foot slides rather than lifts.
    """
    H, A = pos[:, hip], pos[:, ankle]
    n = len(H)
    # ankle in the thigh's frame for a knee flexion theta: k + R(theta) v (Rodrigues)
    k = np.asarray(knee_off, dtype=np.float64)
    v = np.asarray(ankle_off, dtype=np.float64)
    v_par = np.dot(v, hinge) * hinge
    v_perp = v - v_par
    v_side = np.cross(hinge, v)
    base = np.dot(k, k) + np.dot(v, v) + 2.0 * np.dot(k, v_par)
    b, c = 2.0 * np.dot(k, v_perp), 2.0 * np.dot(k, v_side)   # d^2 = base + b cos + c sin
    rho = max(np.hypot(b, c), 1e-12)
    beta = np.arctan2(c, b)
    full = np.sqrt(base + rho)                                # the straight leg
    d_max = np.maximum(np.linalg.norm(A - H, axis=1), REACH * full)
    foot_v = quat_rotate(q_foot, np.broadcast_to(toe_off, (n, 3)))
    target = toe_target - foot_v
    far = np.linalg.norm(target - H, axis=1) > d_max
    if far.any():
        phi, axis = _heel_raise(toe_target[far] - H[far], foot_v[far], d_max[far],
                                raise_weight[far])
        turn = np.concatenate([np.cos(0.5 * phi)[:, None],
                               -np.sin(0.5 * phi)[:, None] * axis], axis=1)
        q_foot = q_foot.copy()
        q_foot[far] = quat_mul(turn, q_foot[far])
        foot_v[far] = quat_rotate(q_foot[far], np.broadcast_to(toe_off, (int(far.sum()), 3)))
        target[far] = toe_target[far] - foot_v[far]
    d_vec = target - H
    far = np.linalg.norm(d_vec, axis=1) > d_max
    if far.any():
        d_vec[far] = _reachable(d_vec[far], d_max[far])
    d = np.minimum(np.linalg.norm(d_vec, axis=1), d_max)
    # flexion: cos(theta - beta) = (d^2 - base) / rho, the branch with theta >= 0
    gamma = np.arccos(np.clip((d ** 2 - base) / rho, -1.0, 1.0))
    theta = np.mod(beta + gamma + np.pi, 2 * np.pi) - np.pi
    other = np.mod(beta - gamma + np.pi, 2 * np.pi) - np.pi
    theta = np.where((theta < 0) & (other >= 0), other, theta)
    q_knee = np.concatenate([np.cos(0.5 * theta)[:, None],
                             np.sin(0.5 * theta)[:, None] * hinge[None]], axis=1)
    a_local = k + quat_rotate(q_knee, np.broadcast_to(v, (n, 3)))
    w_up = world[:, hip]
    turn = _rotation_between(quat_rotate(w_up, a_local), d_vec)
    w_up_new = quat_mul(turn, w_up)
    w_leg_new = quat_mul(w_up_new, q_knee)
    rot = rot.copy()
    rot[:, hip] = quat_mul(quat_inv(world[:, parents[hip]]), w_up_new)
    rot[:, knee] = q_knee
    rot[:, ankle] = quat_mul(quat_inv(w_leg_new), q_foot)
    return rot
