"""Forward kinematics for every frame at once (loop over joints, vectorised over frames)."""

from __future__ import annotations

from typing import overload, Literal

import numpy as np

from .motion import Motion
from .skeleton import Skeleton
from .rotations import quat_mul, quat_rotate


@overload
def forward_kinematics(motion: Motion, *, with_rotations: Literal[False] = ...) -> np.ndarray: ...
@overload
def forward_kinematics(motion: Motion, *, with_rotations: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...


def forward_kinematics(motion: Motion, *, with_rotations: bool = False):
    """World joint positions ``(F, J, 3)``; with ``with_rotations`` also world quats ``(F, J, 4)``.

    Units and axes are those of the motion (use :func:`units.to_court_frame` first for metres
    in the court frame).
    """
    sk = motion.skeleton
    local_t = motion.local_translations()
    local_q = motion.rotations
    positions = np.empty_like(local_t)
    world_q = np.empty_like(local_q)
    for j in range(sk.num_joints):
        p = sk.parents[j]
        if p < 0:
            positions[:, j] = local_t[:, j]
            world_q[:, j] = local_q[:, j]
        else:
            positions[:, j] = positions[:, p] + quat_rotate(world_q[:, p], local_t[:, j])
            world_q[:, j] = quat_mul(world_q[:, p], local_q[:, j])
    return (positions, world_q) if with_rotations else positions


def end_site_positions(motion: Motion, positions: np.ndarray | None = None,
                       world_rotations: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """World positions ``(F, 3)`` of each End Site, keyed by its joint index."""
    if positions is None or world_rotations is None:
        positions, world_rotations = forward_kinematics(motion, with_rotations=True)
    return {j: positions[:, j] + quat_rotate(world_rotations[:, j], off)
            for j, off in motion.skeleton.end_sites.items()}


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """Joint positions ``(J, 3)`` of the rest pose (all rotations identity, root at origin)."""
    pos = np.zeros((skeleton.num_joints, 3))
    for j in range(1, skeleton.num_joints):
        pos[j] = pos[skeleton.parents[j]] + skeleton.offsets[j]
    return pos
