"""Pose and motion algebra of thesis section 2.1 (Hyun 2017).

A pose is ``{p, q_0 .. q_N}``; the displacement between two poses is
``{p_a - p_b, q_b^-1 q_a}``; displacements add (``p + p', q q'``) and scale
(``c p, q^c`` via the quaternion log/exp). Warp adds a displacement faded by a cosine
window; Stitch appends a motion warped so its first pose meets the previous motion's last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fk import forward_kinematics
from .motion import Motion
from .rotations import quat_from_axis_angle, quat_inv, quat_mul, quat_normalize, quat_pow, quat_rotate


@dataclass
class Displacement:
    """Pose displacement: root translation ``(..., 3)`` and joint rotations ``(..., J, 4)``.

    Leading shape ``()`` is one displacement; ``(F,)`` is one per frame.
    """

    translation: np.ndarray
    rotations: np.ndarray

    def __add__(self, other: "Displacement") -> "Displacement":
        return Displacement(self.translation + other.translation,
                            quat_mul(self.rotations, other.rotations))

    def __mul__(self, c: float | np.ndarray) -> "Displacement":
        return scale_displacement(self, c)

    __rmul__ = __mul__


def _pose(motion: Motion, frame: int | None) -> tuple[np.ndarray, np.ndarray]:
    if frame is None:
        return motion.root_positions, motion.rotations
    return motion.root_positions[frame], motion.rotations[frame]


def pose_difference(alpha: Motion, beta: Motion, frame_alpha: int | None = None,
                    frame_beta: int | None = None) -> Displacement:
    """``alpha - beta``: of two poses (frames given) or frame by frame of two motions."""
    pa, qa = _pose(alpha, frame_alpha)
    pb, qb = _pose(beta, frame_beta)
    if qa.shape[-2] != qb.shape[-2]:
        raise ValueError("pose difference needs motions of the same skeleton")
    return Displacement(pa - pb, quat_normalize(quat_mul(quat_inv(qb), qa)))


def scale_displacement(disp: Displacement, c: float | np.ndarray) -> Displacement:
    """``c v`` = ``{c p, q^c}``; ``c`` may be a per-frame array ``(F,)``."""
    c = np.asarray(c, dtype=np.float64)
    trans = disp.translation * (c[..., None] if c.ndim else c)
    rot_c = c[..., None] if c.ndim else c          # broadcast over joints
    return Displacement(trans, quat_pow(disp.rotations, rot_c))


def add_displacement(motion: Motion, disp: Displacement) -> Motion:
    """``m + v`` = ``{p + p_v, q q_v}`` for every frame (``v`` single or per frame)."""
    root = motion.root_positions + disp.translation
    rot = quat_normalize(quat_mul(motion.rotations, disp.rotations))
    return Motion(motion.skeleton, root, rot, motion.fps, motion.joint_translations,
                  name=motion.name)


def cosine_window(num_frames: int, s: float, delta: float) -> np.ndarray:
    """``w(t) = cos(pi/2 (t - s)/delta)`` for ``|t - s| <= delta``, else 0 (thesis 2.1)."""
    t = np.arange(num_frames, dtype=np.float64)
    if delta <= 0:
        return (t == s).astype(np.float64)
    x = (t - s) / delta
    return np.where(np.abs(x) <= 1.0, np.cos(0.5 * np.pi * x), 0.0)


def warp(motion: Motion, target: Motion, s: int, delta: float, target_frame: int = 0) -> Motion:
    """``Warp(m, p, s)(t) = m(t) + w(t) (p - m(s))``: pose ``s`` becomes ``target``'s pose.

    ``delta`` is the half width of the cosine window in frames.
    """
    if not 0 <= s < motion.num_frames:
        raise IndexError(f"warp frame {s} outside 0..{motion.num_frames - 1}")
    disp = pose_difference(target, motion, target_frame, s)
    w = cosine_window(motion.num_frames, s, delta)
    per_frame = Displacement(np.broadcast_to(disp.translation, (motion.num_frames, 3)),
                             np.broadcast_to(disp.rotations,
                                             (motion.num_frames,) + disp.rotations.shape))
    return add_displacement(motion, scale_displacement(per_frame, w))


def rotate_about_up(motion: Motion, angle: float, pivot: np.ndarray,
                    translation: np.ndarray | None = None) -> Motion:
    """Rigid ground-plane move (court frame, Z up): yaw by ``angle`` about ``pivot``, then shift."""
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.asarray(angle))
    pivot = np.asarray(pivot, dtype=np.float64)
    root = quat_rotate(q, motion.root_positions - pivot) + pivot
    if translation is not None:
        root = root + np.asarray(translation, dtype=np.float64)
    rot = motion.rotations.copy()
    rot[:, 0] = quat_mul(q, rot[:, 0])
    jt = None
    if motion.joint_translations is not None:
        jt = motion.joint_translations.copy()
        jt[:, 0] = root
    return Motion(motion.skeleton, root, rot, motion.fps, jt, name=motion.name)


def align_start_to(beta: Motion, alpha: Motion, frame_alpha: int = -1) -> Motion:
    """``beta`` moved on the ground so its first frame's root xy and hip heading match
    ``alpha``'s frame ``frame_alpha`` (court frame, Z up). Heights are left as they are."""
    from .facing import heading_angles
    a = alpha.slice(frame_alpha % alpha.num_frames, frame_alpha % alpha.num_frames)
    b0 = beta.slice(0, 0)
    pa, pb = forward_kinematics(a), forward_kinematics(b0)
    yaw = float(heading_angles(alpha.skeleton, pa)[0] - heading_angles(beta.skeleton, pb)[0])
    pivot = beta.root_positions[0] * np.array([1.0, 1.0, 0.0])
    shift = (a.root_positions[0] - beta.root_positions[0]) * np.array([1.0, 1.0, 0.0])
    return rotate_about_up(beta, yaw, pivot, shift)


def stitch(alpha: Motion, beta: Motion, delta: float | None = None, *,
           align: bool = True) -> Motion:
    """``Stitch(m_a, m_b, s)``: ``alpha`` then ``beta`` warped so ``beta(0) = alpha(s)``.

    ``s`` is alpha's last frame; beta's first frame coincides with it and is dropped. With
    ``align`` (court frame, Z up), beta is first moved on the ground to alpha's end position
    and heading, so the warp only has to absorb the small pose mismatch. ``delta`` (frames)
    defaults to half a second, at most beta's length.
    """
    if alpha.fps != beta.fps:
        raise ValueError(f"stitch needs equal frame rates, got {alpha.fps} and {beta.fps}")
    if not alpha.skeleton.same_structure(beta.skeleton):
        raise ValueError("stitch needs motions of the same skeleton")
    if beta.num_frames < 2:
        return alpha.copy()
    if align:
        beta = align_start_to(beta, alpha)
    if delta is None:
        delta = float(min(beta.num_frames - 1, round(0.5 * beta.fps)))
    warped = warp(beta, alpha, 0, delta, target_frame=alpha.num_frames - 1)
    jt = None
    if alpha.joint_translations is not None or warped.joint_translations is not None:
        jt = np.concatenate([alpha.local_translations(), warped.local_translations()[1:]])
    return Motion(alpha.skeleton,
                  np.concatenate([alpha.root_positions, warped.root_positions[1:]]),
                  np.concatenate([alpha.rotations, warped.rotations[1:]]),
                  alpha.fps, jt, name=alpha.name)
