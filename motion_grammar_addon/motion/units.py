"""File units and axes -> engine units and axes (metres, Z up, court frame).

BVH is Y-up; the engine is Z-up. The change is a +90 degree rotation about X,
``(x, y, z) -> (x, -z, y)``: offsets and root positions are rotated, and every local joint
rotation is conjugated by it, so each world pose rotates rigidly with the change of axes.
"""

from __future__ import annotations

import numpy as np

from .fk import rest_positions
from .motion import Motion
from .rotations import quat_conj, quat_mul
from .skeleton import Skeleton

UNIT_SCALE: dict[str, float] = {"cm": 0.01, "cmu": 0.05644, "m": 1.0, "mm": 0.001,
                                "inch": 0.0254}

# +90 degrees about X as a matrix and a quaternion (w, x, y, z).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_Q_Y_UP_TO_Z_UP = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])


def resolve_unit_scale(unit_scale: float | str) -> float:
    """Metres per file unit from a number or a key of :data:`UNIT_SCALE`."""
    if isinstance(unit_scale, str):
        try:
            return UNIT_SCALE[unit_scale.lower()]
        except KeyError:
            raise ValueError(f"unknown unit {unit_scale!r}; use one of {sorted(UNIT_SCALE)} "
                             f"or metres per unit as a number") from None
    value = float(unit_scale)
    if not value > 0:
        raise ValueError(f"unit scale must be positive, got {unit_scale}")
    return value


def guess_unit(skeleton: Skeleton) -> str:
    """Best guess of the file unit from the rest pose's largest extent (a person's span is
    about 1.4-2 m; the SNU rest pose is not upright, so no axis is assumed)."""
    if skeleton.num_joints < 2:
        return "cm"
    extent = float(np.ptp(rest_positions(skeleton), axis=0).max())
    for unit, lo, hi in (("m", 0.8, 3.0), ("cmu", 15.0, 50.0), ("inch", 50.0, 100.0),
                         ("cm", 100.0, 300.0), ("mm", 1000.0, 3000.0)):
        if lo <= extent <= hi:
            return unit
    return "cm"


def _transform_skeleton(skeleton: Skeleton, matrix: np.ndarray, scale: float) -> Skeleton:
    m = matrix * scale
    return Skeleton(list(skeleton.names), skeleton.parents.copy(), skeleton.offsets @ m.T,
                    list(skeleton.channels),
                    {k: m @ v for k, v in skeleton.end_sites.items()})


def _transform_motion(motion: Motion, q: np.ndarray, matrix: np.ndarray, scale: float) -> Motion:
    m = matrix * scale
    rotations = quat_mul(quat_mul(q, motion.rotations), quat_conj(q))
    jt = None if motion.joint_translations is None else motion.joint_translations @ m.T
    return Motion(_transform_skeleton(motion.skeleton, matrix, scale),
                  motion.root_positions @ m.T, rotations, motion.fps, jt, name=motion.name)


def to_court_frame(motion: Motion, unit_scale: float | str) -> Motion:
    """File units, Y up -> metres, Z up. ``unit_scale`` is metres per unit or a unit name."""
    return _transform_motion(motion, _Q_Y_UP_TO_Z_UP, Y_UP_TO_Z_UP, resolve_unit_scale(unit_scale))


def from_court_frame(motion: Motion, unit_scale: float | str) -> Motion:
    """Inverse of :func:`to_court_frame` (for writing BVH in a file's own units and axes)."""
    return _transform_motion(motion, quat_conj(_Q_Y_UP_TO_Z_UP), Y_UP_TO_Z_UP.T,
                             1.0 / resolve_unit_scale(unit_scale))


def skeleton_to_court_frame(skeleton: Skeleton, unit_scale: float | str) -> Skeleton:
    """The skeleton part of :func:`to_court_frame`."""
    return _transform_skeleton(skeleton, Y_UP_TO_Z_UP, resolve_unit_scale(unit_scale))
