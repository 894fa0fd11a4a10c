"""Change the frame rate of a motion: slerp for rotations, linear for positions."""

from __future__ import annotations

import numpy as np

from .motion import Motion
from .rotations import quat_slerp


def sample_at(motion: Motion, frame_positions: np.ndarray) -> Motion:
    """Motion evaluated at fractional source frames (clamped to the motion's range)."""
    n = motion.num_frames
    if n == 0:
        raise ValueError("cannot sample an empty motion")
    s = np.clip(np.asarray(frame_positions, dtype=np.float64), 0.0, n - 1)
    i0 = np.floor(s).astype(np.int64)
    i0 = np.minimum(i0, n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    t = s - i0
    root = motion.root_positions[i0] + t[:, None] * (motion.root_positions[i1]
                                                     - motion.root_positions[i0])
    exact = t == 0.0
    if exact.all():                        # whole frames only (120 -> 30 fps): no slerp
        rot = motion.rotations[i0]
    else:
        rot = quat_slerp(motion.rotations[i0], motion.rotations[i1], t[:, None])
        rot[exact] = motion.rotations[i0[exact]]
    jt = None
    if motion.joint_translations is not None:
        a, b = motion.joint_translations[i0], motion.joint_translations[i1]
        jt = a + t[:, None, None] * (b - a)
    return Motion(motion.skeleton, root, rot, motion.fps, jt, name=motion.name)


def resample(motion: Motion, fps: float) -> Motion:
    """The same motion at ``fps``; the duration is kept (last frame at or before the end).

    120 -> 30 fps picks every 4th frame exactly; 30 -> 120 interpolates between frames.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if motion.num_frames == 0:
        return Motion(motion.skeleton, motion.root_positions, motion.rotations, fps,
                      motion.joint_translations, name=motion.name)
    ratio = motion.fps / fps
    count = int(np.floor((motion.num_frames - 1) / ratio + 1e-9)) + 1
    positions = np.arange(count) * ratio
    # Snap to whole source frames when the ratio is (nearly) an integer, so 120 -> 30 is exact.
    nearest = np.round(positions)
    positions = np.where(np.abs(positions - nearest) < 1e-9, nearest, positions)
    sampled = sample_at(motion, positions)
    sampled.fps = float(fps)
    return sampled
