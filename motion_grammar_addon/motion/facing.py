"""Heading of a character from its hips, and the root's ground-projected path.

The heading is taken from the hip joints, not from the root's local axes, because rest poses
differ between rigs (the SNU rest pose is not upright). Court frame: Z up, heading in radians
counter-clockwise from +x.
"""

from __future__ import annotations

import re

import numpy as np

from .skeleton import Skeleton

# Hip joint name pairs in order of preference (upper leg joints first: CMU's LHipJoint sits
# at the root with a zero offset, which says nothing about the facing).
HIP_NAME_PAIRS: tuple[tuple[str, str], ...] = (
    ("leftupleg", "rightupleg"),
    ("lupleg", "rupleg"),
    ("leftthigh", "rightthigh"),
    ("lthigh", "rthigh"),
    ("lefthip", "righthip"),
    ("lhip", "rhip"),
    ("hipl", "hipr"),
    ("lhipjoint", "rhipjoint"),
    ("leftupperleg", "rightupperleg"),
)


def _normalise(name: str) -> str:
    name = name.split(":")[-1].split("|")[-1]
    return re.sub(r"[^a-z]", "", name.lower())


def hip_pairs(skeleton: Skeleton) -> list[tuple[int, int]]:
    """Every (left hip, right hip) joint pair found by name, in order of preference."""
    norm = {_normalise(n): j for j, n in enumerate(skeleton.names)}
    return [(norm[left], norm[right]) for left, right in HIP_NAME_PAIRS
            if left in norm and right in norm]


def hip_joints(skeleton: Skeleton, rest: np.ndarray | None = None,
               pairs: list[tuple[int, int]] | None = None) -> tuple[int, int]:
    """Indices of (left hip, right hip) found by name; ValueError naming the joints if none.

    Pairs whose rest positions coincide (zero offsets) are skipped when ``rest`` is given.
    ``pairs``: :func:`hip_pairs` of the skeleton, when the caller has them.
    """
    for lj, rj in hip_pairs(skeleton) if pairs is None else pairs:
        if rest is not None and np.linalg.norm(rest[lj] - rest[rj]) < 1e-6:
            continue
        return lj, rj
    raise ValueError(f"no left/right hip joints found among {skeleton.names}; expected names "
                     f"like LeftUpLeg/RightUpLeg, LeftHip/RightHip or LHipJoint/RHipJoint")


def heading_angles(skeleton: Skeleton, world_positions: np.ndarray,
                   pairs: list[tuple[int, int]] | None = None) -> np.ndarray:
    """``(F,)`` heading in radians, CCW from +x, of world positions ``(F, J, 3)`` (Z up).

    Forward is ``(left_hip - right_hip) x up``: with +x forward and Z up, left is +y.
    Only the hip joints' positions are read (``pairs`` as in :func:`hip_joints`).
    """
    positions = np.asarray(world_positions, dtype=np.float64)
    rest_like = positions[0] if positions.shape[0] else None
    lj, rj = hip_joints(skeleton, rest_like, pairs)
    across = positions[:, lj, :2] - positions[:, rj, :2]        # points to the left
    return np.arctan2(-across[:, 0], across[:, 1])


def root_ground_positions(world_positions: np.ndarray, root: int = 0) -> np.ndarray:
    """``(F, 2)`` root position projected on the ground plane (court x, y)."""
    return np.asarray(world_positions, dtype=np.float64)[:, root, :2].copy()


def wrap_angle(angles: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    a = np.asarray(angles, dtype=np.float64)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)
