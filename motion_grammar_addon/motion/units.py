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


def court_quaternion_planes(planes: np.ndarray) -> np.ndarray:
    """:func:`to_court_frame`'s change of axes of local quaternions given component-major,
    ``(4, ...)`` (w, x, y, z planes), bit for bit the values of
    ``quat_mul(quat_mul(q, r), quat_conj(q))`` with q the +90 degree turn about X.

    With q = (c, c, 0, 0) that product is ``((cw - cx)c + (cx + cw)c, (cx + cw)c - (cw - cx)c,
    (cy - cz)c - (cz + cy)c, (cy - cz)c + (cz + cy)c)`` plus products with q's zero
    components, which change no result but a zero's sign: sixteen operations on contiguous
    planes instead of two general products. Where a result is zero, :func:`_court_exact`
    (those products term by term) gives it, so even the signs of zeros are the same.
    """
    planes = np.asarray(planes, dtype=np.float64)
    c = _Q_Y_UP_TO_Z_UP[0]
    w, x, y, z = planes
    out = np.empty_like(planes)
    o0, o1, o2, o3 = out                          # scratch first, the result at the end
    np.multiply(c, w, out=o0)
    np.multiply(c, x, out=o1)
    a0 = np.subtract(o0, o1)                      # cw - cx
    a1 = np.add(o1, o0, out=o1)                   # cx + cw
    np.multiply(c, y, out=o2)
    np.multiply(c, z, out=o3)
    a2 = np.subtract(o2, o3)                      # cy - cz
    a3 = np.add(o3, o2, out=o3)                   # cz + cy
    for a in (a0, a1, a2, a3):
        a *= c
    np.add(a0, a1, out=o0)
    np.subtract(a1, a0, out=o1)
    np.subtract(a2, a3, out=o2)
    np.add(a2, a3, out=o3)
    zero = (out == 0.0).any(axis=0)
    if zero.ndim == 2 and zero.shape[1]:
        # joints that are mostly zero (channels left at 0) as whole rows, the rest one by one
        rows = np.flatnonzero(zero.mean(axis=1) > 0.5)
        if rows.size:
            out[:, rows] = _court_exact(planes[:, rows])
            zero[rows] = False
    where = np.nonzero(zero)
    if where[0].size:
        index = (slice(None),) + where
        out[index] = _court_exact(planes[index])
    return out


def _court_exact(planes: np.ndarray) -> np.ndarray:
    """``quat_mul(quat_mul(q, r), quat_conj(q))`` on component planes, term by term in
    ``quat_mul``'s order (the products with q's zeros included)."""
    c, zero = _Q_Y_UP_TO_Z_UP[0], _Q_Y_UP_TO_Z_UP[2]
    w, x, y, z = planes
    zw, zx, zy, zz = zero * w, zero * x, zero * y, zero * z
    cw, cx, cy, cz = c * w, c * x, c * y, c * z
    a0 = ((cw - cx) - zy) - zz                  # q * r
    a1 = ((cx + cw) + zz) - zy
    a2 = ((cy - cz) + zw) + zx
    a3 = ((cz + cy) - zx) + zw
    bx, by = -c, -zero                           # quat_conj(q) = (c, -c, -0, -0)
    n0, n1, n2, n3 = a0 * by, a1 * by, a2 * by, a3 * by
    out = np.empty_like(planes)
    out[0] = ((a0 * c - a1 * bx) - n2) - n3     # (q * r) * conj(q)
    out[1] = ((a0 * bx + a1 * c) + n2) - n3
    out[2] = ((n0 - n1) + a2 * c) + a3 * bx
    out[3] = ((n0 + n1) - a2 * bx) + a3 * c
    return out


def court_positions(positions: np.ndarray, unit_scale: float | str) -> np.ndarray:
    """:func:`to_court_frame` of root positions ``(F, 3)`` (or joint translations)."""
    return positions @ (Y_UP_TO_Z_UP * resolve_unit_scale(unit_scale)).T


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
