"""Rotation conversions on numpy arrays, vectorised over any leading shape.

Quaternions are ``(..., 4)`` arrays ordered **(w, x, y, z)**. Euler angles follow the BVH
convention: the order string lists the axes in channel order and the rotations are *intrinsic*,
so ``"ZXY"`` means ``R = Rz(a0) @ Rx(a1) @ Ry(a2)`` (the matrix that maps child to parent).
"""

from __future__ import annotations

import numpy as np

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
_EPS = 1e-12


def _check_order(order: str) -> tuple[int, ...]:
    order = order.upper()
    if not order or any(c not in _AXIS_INDEX for c in order):
        raise ValueError(f"rotation order {order!r} must be made of the letters X, Y, Z")
    return tuple(_AXIS_INDEX[c] for c in order)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / np.maximum(n, _EPS)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_inv(q: np.ndarray) -> np.ndarray:
    """Inverse; for unit quaternions this is the conjugate."""
    q = np.asarray(q, dtype=np.float64)
    return quat_conj(q) / np.maximum(np.sum(q * q, axis=-1, keepdims=True), _EPS)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_canonical(q: np.ndarray) -> np.ndarray:
    """Same rotation with ``w >= 0`` (q and -q are the same rotation)."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), _EPS)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def euler_to_quat(angles_deg: np.ndarray, order: str, *, degrees: bool = True) -> np.ndarray:
    """Intrinsic Euler angles ``(..., len(order))`` in channel order -> quaternions.

    ``order`` may have one to three axes (a BVH joint may carry fewer than three rotation
    channels); the rotations are composed left to right as the channels are listed.
    """
    angles = np.asarray(angles_deg, dtype=np.float64)
    components = euler_components_to_quat(np.moveaxis(angles, -1, 0), order, degrees=degrees)
    return np.ascontiguousarray(np.moveaxis(components, 0, -1))


def euler_components_to_quat(angles: np.ndarray, order: str, *,
                             degrees: bool = True, out: np.ndarray | None = None) -> np.ndarray:
    """Component-major form of :func:`euler_to_quat`: ``(len(order), ...) -> (4, ...)``.

    Working on contiguous per-axis planes is what makes BVH reading fast; the reader gathers
    each rotation order's columns straight into this layout. ``out`` (4, ...) receives the
    result when given (for three distinct axes it is written in place).
    """
    axes = _check_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[0] != len(axes):
        raise ValueError(f"{angles.shape[0]} angles given for rotation order {order!r}")
    half = angles * (np.pi / 360.0 if degrees else 0.5)
    c = np.cos(half)
    s = np.sin(half, out=half)
    if len(axes) == 3 and len(set(axes)) == 3:
        return _tait_bryan_quat(c, s, axes, out)
    result = None
    for k, axis in enumerate(axes):
        q = np.zeros((4,) + angles.shape[1:])
        q[0] = c[k]
        q[1 + axis] = s[k]
        result = q if result is None else np.moveaxis(
            quat_mul(np.moveaxis(result, 0, -1), np.moveaxis(q, 0, -1)), -1, 0)
    if out is not None:
        out[...] = result
        return out
    return result


def _tait_bryan_quat(c: np.ndarray, s: np.ndarray, axes: tuple[int, ...],
                     out: np.ndarray | None = None) -> np.ndarray:
    """Closed form of ``q_i(a) q_j(b) q_k(c)`` for distinct axes, component-major.

    ``w = c1 c2 c3 - sigma s1 s2 s3`` etc. (``sigma`` = +-1, ``e_i x e_j = sigma e_k``) with
    ``sigma`` applied as the sign of the operation: ``a - (-1 b) c == a + b c`` exactly, so
    this is the product form's values bit for bit. Overwrites ``c`` and ``s`` (scratch).
    """
    if c.ndim < 2:                                   # one set of angles: (3,) planes
        q = _tait_bryan_quat(c.reshape(3, 1), s.reshape(3, 1), axes).reshape(4)
        if out is None:
            return q
        out[...] = q
        return out
    i, j, k = axes
    plus = (j - i) % 3 == 1                          # sigma = +1
    c1, c2, c3 = c
    s1, s2, s3 = s
    s1c2 = s1 * c2
    c1c2 = np.multiply(c1, c2, out=c2)
    c1s2 = np.multiply(c1, s2, out=c1)
    s1s2 = np.multiply(s1, s2, out=s1)
    tmp = s2                                        # free from here on
    out = np.empty((4,) + c.shape[1:]) if out is None else out
    minus_sigma, plus_sigma = (np.subtract, np.add) if plus else (np.add, np.subtract)
    np.multiply(c1c2, c3, out=out[0])
    minus_sigma(out[0], np.multiply(s1s2, s3, out=tmp), out=out[0])
    np.multiply(s1c2, c3, out=out[1 + i])
    plus_sigma(out[1 + i], np.multiply(c1s2, s3, out=tmp), out=out[1 + i])
    np.multiply(c1s2, c3, out=out[1 + j])
    minus_sigma(out[1 + j], np.multiply(s1c2, s3, out=tmp), out=out[1 + j])
    np.multiply(c1c2, s3, out=out[1 + k])
    plus_sigma(out[1 + k], np.multiply(s1s2, c3, out=tmp), out=out[1 + k])
    return out


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` -> rotation matrices ``(..., 3, 3)``."""
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> unit quaternions with ``w >= 0`` (Shepperd)."""
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # Four candidate formulas; pick per element the one with the largest pivot (stable).
    cand = np.stack([
        np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1]], axis=-1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22,
                  m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], axis=-1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                  1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1]], axis=-1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                  m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], axis=-1),
    ], axis=-2)
    pivots = np.stack([trace, m00, m11, m22], axis=-1)
    best = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    return quat_canonical(quat_normalize(q))


def matrix_to_euler(m: np.ndarray, order: str, *, degrees: bool = True) -> np.ndarray:
    """Rotation matrices -> intrinsic Euler angles for a three-axis (Tait-Bryan) order."""
    axes = _check_order(order)
    if len(axes) != 3 or len(set(axes)) != 3:
        raise ValueError(f"matrix_to_euler needs three distinct axes, got {order!r}")
    i, j, k = axes
    sign = 1.0 if (j - i) % 3 == 1 else -1.0   # even permutation of XYZ -> +1
    m = np.asarray(m, dtype=np.float64)
    sin_b = sign * m[..., i, k]
    cos_b = np.hypot(m[..., i, i], m[..., i, j])
    b = np.arctan2(sin_b, cos_b)
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # Gimbal lock: a and c rotate about the same axis; put everything into a.
    locked = cos_b < 1e-9
    if np.any(locked):
        a_locked = np.arctan2(sign * m[..., k, j], m[..., j, j])
        a = np.where(locked, a_locked, a)
        c = np.where(locked, 0.0, c)
    out = np.stack([a, b, c], axis=-1)
    return np.rad2deg(out) if degrees else out


def quat_to_euler(q: np.ndarray, order: str, *, degrees: bool = True) -> np.ndarray:
    """Quaternions -> intrinsic Euler angles in ``order`` (1 to 3 axes).

    Orders with fewer than three axes can only represent rotations about those axes; the
    angles returned are those of the closest such decomposition (exact when it exists).
    """
    axes = _check_order(order)
    if len(axes) == 3 and len(set(axes)) == 3:
        return matrix_to_euler(quat_to_matrix(q), order, degrees=degrees)
    missing = [a for a in (0, 1, 2) if a not in axes]
    full_axes = list(dict.fromkeys(axes)) + missing
    full_order = "".join("XYZ"[a] for a in full_axes[:3])
    full = matrix_to_euler(quat_to_matrix(q), full_order, degrees=degrees)
    return full[..., : len(axes)]


def quat_log(q: np.ndarray) -> np.ndarray:
    """Logarithm of unit quaternions as 3-vectors ``v`` with ``q = exp(v) = (cos|v|, sin|v| v/|v|)``.

    ``|v|`` is half the rotation angle; the shorter of q and -q is used.
    """
    q = quat_canonical(quat_normalize(q))
    vec = q[..., 1:]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    half = np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, half / np.maximum(s, 1e-300), 1.0)
    return vec * scale


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Inverse of :func:`quat_log`: 3-vectors -> unit quaternions."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    sinc = np.where(n > 1e-12, np.sin(n) / np.maximum(n, 1e-300), 1.0 - n * n / 6.0)
    return np.concatenate([np.cos(n), v * sinc], axis=-1)


def quat_pow(q: np.ndarray, c: np.ndarray | float) -> np.ndarray:
    """``q ** c`` = exp(c log q): scales the rotation angle by ``c``."""
    c = np.asarray(c, dtype=np.float64)
    if c.ndim:
        c = c[..., None]
    return quat_exp(c * quat_log(q))


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation along the shorter arc; ``t`` broadcasts over leading axes."""
    q0 = quat_normalize(q0)
    q1 = quat_normalize(q1)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim:
        t = t[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-8
    safe = np.where(near, 1.0, sin_theta)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def quat_angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians (0..pi) of unit quaternions."""
    return 2.0 * np.linalg.norm(quat_log(q), axis=-1)


def quat_about_z(angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` radians about +z (the court's up axis), shape (..., 4)."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def quat_nlerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Normalised lerp on the shorter arc; ``t`` broadcasts against (..., 1)."""
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    out = a * (1.0 - t) + b * t
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
