"""Transition cost between every clip end and every clip start (Lee et al. 2002).

Lee et al. measure ``D(i, j) = d(p_i, p_j) + nu * d(v_i, v_j)``, where ``d`` sums weighted
squared joint-rotation distances ``w_k |log(q_jk^-1 q_ik)|^2`` (weights one for pelvis, spine,
shoulders, elbows, hips and knees, zero elsewhere) and ``v`` are joint velocities. We leave the
root's horizontal placement and heading out (poses are compared in each clip's own heading
frame), so the cost does not depend on where a clip is placed on the court. All C x C pairs are
computed at once with one matrix product per joint.
"""

from __future__ import annotations

import numpy as np

from ..motion.skeleton import Skeleton

# Weights, chosen on the SNU data so that over all clip pairs the median pose term (about
# 4.5 rad^2) stays the largest part: joint velocities (per frame at 30 fps) then add about a
# third of it, and a 1 m/s root speed mismatch costs like a 0.5 rad error at one joint.
VELOCITY_WEIGHT = 10.0       # nu of Lee et al.
ROOT_HEIGHT_WEIGHT = 25.0    # per m^2 of pelvis height difference (10 cm -> 0.25)
ROOT_VELOCITY_WEIGHT = 20.0  # per (m/frame)^2 of root velocity in the heading frame, times nu


def lee_joint_weights(skeleton: Skeleton) -> np.ndarray:
    """Weights ``(J,)``: 1 for pelvis, spine, shoulder, elbow, hip and knee joints, else 0.

    Names are matched loosely (SNU/CMU style: Hips, Spine*, LeftArm, LeftForeArm, LeftUpLeg,
    LeftLeg). A skeleton whose names match nothing gets weight 1 everywhere.
    """
    weights = np.zeros(skeleton.num_joints)
    for j, name in enumerate(skeleton.names):
        n = name.lower().replace("_", "")
        if j == 0 or any(k in n for k in ("hips", "pelvis", "spine", "chest", "upleg", "thigh",
                                           "forearm", "elbow", "knee", "shin", "upperarm")):
            weights[j] = 1.0
        elif n.endswith("arm") or n.endswith("leg") or n.endswith("hip"):
            weights[j] = 1.0
    if weights[1:].sum() == 0:
        weights[:] = 1.0
    return weights


def _pairwise_sq_angle(ends: np.ndarray, starts: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_k w_k angle(ends[i,k], starts[j,k])^2 for all i, j -> (C, C)."""
    total = np.zeros((ends.shape[0], starts.shape[0]))
    for k in np.flatnonzero(weights):
        dots = np.abs(ends[:, k, :] @ starts[:, k, :].T)
        angle = 2.0 * np.arccos(np.clip(dots, 0.0, 1.0))
        total += weights[k] * angle * angle
    return total


def _pairwise_sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a_i - b_j|^2 for rows of a (C,D) and b (C,D)."""
    sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    return np.maximum(sq, 0.0)


def transition_costs(boundary_pose: np.ndarray, boundary_velocity: np.ndarray,
                     boundary_root: np.ndarray, weights: np.ndarray,
                     velocity_weight: float = VELOCITY_WEIGHT) -> np.ndarray:
    """Cost ``(C, C)`` of going from clip i's last frame to clip j's first frame.

    ``boundary_pose (C,2,J,4)``, ``boundary_velocity (C,2,J,3)``, ``boundary_root (C,2,5)``
    as stored in ``ActionLibrary`` (index 0 = start, 1 = end).
    """
    pose = np.asarray(boundary_pose, dtype=np.float64)
    vel = np.asarray(boundary_velocity, dtype=np.float64)
    root = np.asarray(boundary_root, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    cost = _pairwise_sq_angle(pose[:, 1], pose[:, 0], w)
    weighted_vel = vel * np.sqrt(w)[None, None, :, None]
    cost += velocity_weight * _pairwise_sq_dist(
        weighted_vel[:, 1].reshape(len(vel), -1), weighted_vel[:, 0].reshape(len(vel), -1))
    cost += ROOT_HEIGHT_WEIGHT * (root[:, 1, 0][:, None] - root[:, 0, 0][None, :]) ** 2
    cost += velocity_weight * ROOT_VELOCITY_WEIGHT * _pairwise_sq_dist(root[:, 1, 1:], root[:, 0, 1:])
    return cost.astype(np.float32)
