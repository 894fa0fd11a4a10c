"""Per-clip features synthesis needs, computed for all clips at once from the frame arrays.

Each clip gets its own frame: origin at its first root position on the floor, +x along its
first heading. In that frame we keep the root path ``[x, y, heading]`` per frame, the end
displacement and heading change, and the boundary pose/velocity at both ends with the root's
heading removed (so transition costs do not depend on where a clip is placed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion.rotations import quat_inv, quat_log, quat_mul, quat_normalize


@dataclass
class ClipFeatures:
    local_path_rows: np.ndarray    # (N, 3)
    displacement: np.ndarray       # (C, 2)
    heading_change: np.ndarray     # (C,)
    boundary_pose: np.ndarray      # (C, 2, J, 4)
    boundary_velocity: np.ndarray  # (C, 2, J, 3)
    boundary_root: np.ndarray      # (C, 2, 5)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles mapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


def yaw_quat(angle: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by ``angle`` about +Z."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def rotate_xy(xy: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate 2-vectors counter-clockwise by ``angle`` (broadcasting)."""
    c, s = np.cos(angle), np.sin(angle)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def compute_features(root_positions: np.ndarray, rotations: np.ndarray | None,
                     headings: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, *,
                     boundary_rotations: np.ndarray | None = None) -> ClipFeatures:
    """Features of clips laid out as row ranges ``[offsets[c], offsets[c] + lengths[c])``.

    Every clip must have at least 2 frames (velocities need two). Only the boundary rows of
    ``rotations`` are read: a caller without all rows in one array passes them instead as
    ``boundary_rotations (C, 4, J, 4)``, rows first, first + 1, last - 1 and last of each clip.
    """
    root = np.asarray(root_positions, dtype=np.float64)
    if boundary_rotations is None:
        rotations = np.asarray(rotations)
    head = np.asarray(headings, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    n = root.shape[0]
    if len(offsets) and (offsets[0] != 0 or np.any(offsets[1:] != np.cumsum(lengths)[:-1])
                         or lengths.sum() != n):
        raise ValueError("clips must cover the frame rows back to back, in order")
    clip_of_row = np.repeat(np.arange(len(offsets)), lengths)
    first = offsets[clip_of_row]

    # Local root path: translate to the clip's first root xy, rotate by -first heading.
    h0 = head[offsets]
    rel_xy = rotate_xy(root[:, :2] - root[first, :2], -h0[clip_of_row])
    step = np.zeros(n)
    step[1:] = wrap_angle(np.diff(head))
    step[offsets] = 0.0                        # no step across a clip boundary
    cum = np.cumsum(step)
    rel_heading = cum - cum[first]
    local = np.concatenate([rel_xy, rel_heading[:, None]], axis=1)
    last = offsets + lengths - 1
    displacement = local[last, :2]
    heading_change = local[last, 2]

    # Boundary frames: rows (first, second) and (second-to-last, last) of every clip; only
    # those rows are normalised (row by row, so the values are those of normalising all).
    def frame_pose(rows: np.ndarray, which: int) -> np.ndarray:
        quats = rotations[rows] if boundary_rotations is None else \
            np.ascontiguousarray(boundary_rotations[:, which], dtype=np.float64)
        pose = quat_normalize(quats)
        pose[:, 0] = quat_mul(yaw_quat(-head[rows]), pose[:, 0])   # root without heading
        return pose

    def frame_velocity(a: np.ndarray, b: np.ndarray,
                       which: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        pa, pb = frame_pose(a, which[0]), frame_pose(b, which[1])
        ang = 2.0 * quat_log(quat_mul(quat_inv(pa), pb))          # per-frame rotation vector
        lin = root[b] - root[a]
        lin_local = np.concatenate([rotate_xy(lin[:, :2], -head[a]), lin[:, 2:]], axis=1)
        yaw_rate = wrap_angle(head[b] - head[a])
        return ang, np.concatenate([lin_local, yaw_rate[:, None]], axis=1)

    start_a, start_b = offsets, offsets + 1
    end_a, end_b = last - 1, last
    pose = np.stack([frame_pose(offsets, 0), frame_pose(last, 3)], axis=1)
    ang_s, root_s = frame_velocity(start_a, start_b, (0, 1))
    ang_e, root_e = frame_velocity(end_a, end_b, (2, 3))
    velocity = np.stack([ang_s, ang_e], axis=1)
    boundary_root = np.stack([
        np.concatenate([root[offsets, 2:3], root_s], axis=1),
        np.concatenate([root[last, 2:3], root_e], axis=1)], axis=1)
    return ClipFeatures(local_path_rows=local.astype(np.float32),
                        displacement=displacement.astype(np.float32),
                        heading_change=heading_change.astype(np.float32),
                        boundary_pose=pose.astype(np.float32),
                        boundary_velocity=velocity.astype(np.float32),
                        boundary_root=boundary_root.astype(np.float32))
