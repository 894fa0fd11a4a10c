"""Quaternion helpers (w, x, y, z) for the scene evaluator: A's rotations plus two extras."""

from __future__ import annotations

import numpy as np

from ..motion.rotations import quat_exp, quat_inv, quat_log, quat_mul, quat_to_matrix

__all__ = ["quat_exp", "quat_inv", "quat_log", "quat_mul", "quat_to_matrix", "quat_about_z",
           "quat_nlerp"]


def quat_about_z(angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` radians about +z, shape (..., 4)."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def quat_nlerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Normalised lerp on the shorter arc; ``t`` broadcasts against (..., 1)."""
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    out = a * (1.0 - t) + b * t
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
