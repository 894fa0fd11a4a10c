"""Rotation conversions against elementary rotation matrices."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from motion_grammar_addon.motion.rotations import (euler_to_quat, matrix_to_quat, quat_exp,
                                                   quat_inv, quat_log, quat_mul, quat_pow,
                                                   quat_rotate, quat_slerp, quat_to_euler,
                                                   quat_to_matrix, quat_angle, quat_normalize)

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def elementary(axis: str, deg: np.ndarray) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    m[..., i, i] = 1
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


@pytest.mark.parametrize("order", ORDERS)
def test_euler_is_intrinsic_in_channel_order(order: str) -> None:
    rng = np.random.default_rng(1)
    angles = rng.uniform(-180, 180, size=(200, 3))
    expected = (elementary(order[0], angles[:, 0]) @ elementary(order[1], angles[:, 1])
                @ elementary(order[2], angles[:, 2]))
    assert np.allclose(quat_to_matrix(euler_to_quat(angles, order)), expected)
    back = quat_to_euler(euler_to_quat(angles, order), order)
    assert np.allclose(quat_to_matrix(euler_to_quat(back, order)), expected)
    assert np.all(np.abs(back[:, 1]) <= 90 + 1e-9)


def test_single_axis_orders() -> None:
    q = euler_to_quat(np.array([[30.0]]), "Y")
    assert np.allclose(quat_to_matrix(q)[0], elementary("Y", np.array(30.0)))
    assert np.allclose(quat_to_euler(q, "Y"), [[30.0]])
    q2 = euler_to_quat(np.array([[20.0, -50.0]]), "ZX")
    assert np.allclose(quat_to_euler(q2, "ZX"), [[20.0, -50.0]])


def test_matrix_quat_round_trip_including_half_turns() -> None:
    rng = np.random.default_rng(2)
    q = quat_normalize(rng.normal(size=(500, 4)))
    q = np.concatenate([q, [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]]])
    back = matrix_to_quat(quat_to_matrix(q))
    assert np.allclose(np.abs(np.sum(back * q, axis=-1)), 1.0)


def test_mul_rotate_inverse_match_matrices() -> None:
    rng = np.random.default_rng(3)
    a, b = quat_normalize(rng.normal(size=(2, 50, 4)))
    v = rng.normal(size=(50, 3))
    assert np.allclose(quat_to_matrix(quat_mul(a, b)), quat_to_matrix(a) @ quat_to_matrix(b))
    assert np.allclose(quat_rotate(a, v), np.einsum("nij,nj->ni", quat_to_matrix(a), v))
    assert np.allclose(quat_to_matrix(quat_mul(a, quat_inv(a))), np.eye(3))


def test_log_exp_pow_slerp() -> None:
    rng = np.random.default_rng(4)
    q = quat_normalize(rng.normal(size=(100, 4)))
    assert np.allclose(np.abs(np.sum(quat_exp(quat_log(q)) * q, axis=-1)), 1.0)
    # log of the identity is zero, exp(0) is the identity
    assert np.allclose(quat_log(np.array([1.0, 0, 0, 0])), 0)
    assert np.allclose(quat_exp(np.zeros(3)), [1, 0, 0, 0])
    # q ** 0.5 is half the angle about the same axis, and squares back to q
    half = quat_pow(q, 0.5)
    assert np.allclose(quat_angle(half), quat_angle(q) / 2)
    assert np.allclose(np.abs(np.sum(quat_mul(half, half) * q, axis=-1)), 1.0)
    r = quat_normalize(rng.normal(size=(100, 4)))
    assert np.allclose(np.abs(np.sum(quat_slerp(q, r, 0.0) * q, axis=-1)), 1.0)
    assert np.allclose(np.abs(np.sum(quat_slerp(q, r, 1.0) * r, axis=-1)), 1.0)
    mid = quat_slerp(q, r, 0.5)
    d0 = quat_angle(quat_mul(quat_inv(q), mid))
    d1 = quat_angle(quat_mul(quat_inv(mid), r))
    assert np.allclose(d0, d1)
    # shortest arc: slerp towards -r equals slerp towards r
    assert np.allclose(np.abs(np.sum(quat_slerp(q, -r, 0.3) * quat_slerp(q, r, 0.3), -1)), 1.0)
