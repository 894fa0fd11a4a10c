"""Forward kinematics and hip heading on raw arrays, through A's ``motion`` package."""

from __future__ import annotations

import numpy as np

from ..motion.facing import heading_angles as _heading_angles
from ..motion.fk import forward_kinematics
from ..motion.motion import Motion


def forward_positions(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
                      with_rotations: bool = False):
    """World joint positions (F, J, 3) [and world quats] from root positions and local quats."""
    motion = Motion(skeleton, np.asarray(root_positions, dtype=np.float64),
                    np.asarray(rotations, dtype=np.float64), 30.0)
    return forward_kinematics(motion, with_rotations=with_rotations)


def heading_angles(skeleton, positions: np.ndarray) -> np.ndarray:
    """Facing per frame (radians CCW from +x) from the hip joints (A's definition)."""
    return _heading_angles(skeleton, positions)


def joint_index(skeleton, *candidates: str) -> int | None:
    """First joint whose name matches one of ``candidates`` (case-insensitive), else None."""
    lowered = {n.lower(): i for i, n in enumerate(skeleton.names)}
    for c in candidates:
        if c.lower() in lowered:
            return lowered[c.lower()]
    return None
