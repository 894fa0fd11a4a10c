"""Small vectorised quaternion helpers (w, x, y, z) the scene evaluator needs.

TODO(A): switch to ``motion.rotations`` once its names are stable; these are kept local so the
scene package has no hidden dependency on a half-landed module.
"""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_inv(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion (its conjugate)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def quat_about_z(angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` radians about +z, shape (..., 4)."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector / 2 of unit quaternions (shortest arc), shape (..., 3)."""
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 1.0)
    return v * scale


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Inverse of :func:`quat_log`."""
    a = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(a > 1e-12, np.sin(a) / np.maximum(a, 1e-12), 1.0)
    return np.concatenate([np.cos(a), v * scale], axis=-1)


def quat_nlerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Normalised lerp on the shorter arc; ``t`` broadcasts against (..., 1)."""
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    out = a * (1.0 - t) + b * t
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
