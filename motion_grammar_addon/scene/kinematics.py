"""Forward kinematics and hip-based heading on raw arrays, for the scene evaluator.

TODO(A): these mirror ``motion.fk.forward_kinematics`` and ``motion.facing.heading_angles``;
``scene`` calls A's versions when they are importable (see :func:`forward_positions`), so the
engine and the Blender side agree on one definition of "root" and "heading".
"""

from __future__ import annotations

import numpy as np

from ._quat import quat_mul, quat_to_matrix


def forward_positions(skeleton, root_positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """World joint positions (F, J, 3) from root positions (F, 3) and local quats (F, J, 4).

    The root joint sits at ``root_positions`` (BVH position channels are absolute); every other
    joint at its parent's position plus the parent's world rotation applied to its offset.
    """
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    rotations = np.asarray(rotations, dtype=np.float64)
    frames, joints = rotations.shape[:2]
    world_rot = np.empty_like(rotations)
    positions = np.empty((frames, joints, 3))
    for j in range(joints):
        p = parents[j]
        if p < 0:
            world_rot[:, j] = rotations[:, j]
            positions[:, j] = root_positions
        else:
            world_rot[:, j] = quat_mul(world_rot[:, p], rotations[:, j])
            positions[:, j] = positions[:, p] + np.einsum(
                "fij,j->fi", quat_to_matrix(world_rot[:, p]), offsets[j])
    return positions


def hip_joints(skeleton) -> tuple[int, int]:
    """Indices of the left and right hip joints (``LeftUpLeg``/``RightUpLeg`` or similar)."""
    names = [n.lower() for n in skeleton.names]

    def find(side: str) -> int:
        for key in (f"{side}upleg", f"{side}hip", f"{side}thigh", f"{side}_hip"):
            for i, n in enumerate(names):
                if n.replace(" ", "") == key or n.endswith(key):
                    return i
        raise ValueError(f"skeleton has no {side} hip joint")

    return find("left"), find("right")


def heading_angles(skeleton, positions: np.ndarray) -> np.ndarray:
    """Facing per frame (radians CCW from +x): perpendicular to the right->left hip vector."""
    try:  # one definition for the whole project when A's module is there
        from ..motion.facing import heading_angles as upstream
        return np.asarray(upstream(skeleton, positions), dtype=np.float64)
    except ImportError:
        pass
    left, right = hip_joints(skeleton)
    across = positions[:, left, :2] - positions[:, right, :2]
    return np.arctan2(-across[:, 0], across[:, 1])


def joint_index(skeleton, *candidates: str) -> int | None:
    """First joint whose name matches one of ``candidates`` (case-insensitive), else None."""
    lowered = {n.lower(): i for i, n in enumerate(skeleton.names)}
    for c in candidates:
        if c.lower() in lowered:
            return lowered[c.lower()]
    return None
