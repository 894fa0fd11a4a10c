"""Foot skate: how often a planted foot slides, the number that says whether stitching hurts.

A foot counts as planted when its lowest point (toe or ankle joint) is within ``height`` of the
floor (z = 0); it skates in a frame when that point moves more than ``speed`` horizontally from
the previous frame. The score is the fraction of frame steps in which any foot skates, so a
scene can be compared against the raw capture it was cut from.
"""

from __future__ import annotations

import numpy as np

from .kinematics import joint_index

CONTACT_HEIGHT = 0.05   # metres above the floor
SKATE_STEP = 0.025      # metres per frame (at 30 fps)


def foot_joints(skeleton) -> list[int]:
    """Toe (else foot) joint of each leg: the point that touches the floor when planted."""
    out = []
    for side in ("Left", "Right"):
        j = joint_index(skeleton, f"{side}Toe", f"{side}ToeBase", f"{side}Toe_End", f"{side}Foot")
        if j is not None:
            out.append(j)
    if not out:
        raise ValueError("skeleton has no foot joints (LeftToe/LeftFoot, RightToe/RightFoot)")
    return out


def skating_frames(positions: np.ndarray, skeleton, fps: float = 30.0,
                   height: float = CONTACT_HEIGHT, step: float = SKATE_STEP) -> np.ndarray:
    """Boolean (F-1,) mask: frame step t -> t+1 where a planted foot slides."""
    feet = foot_joints(skeleton)
    p = np.asarray(positions, dtype=np.float64)[:, feet]              # (F, 2, 3)
    if len(p) < 2:
        return np.zeros(0, dtype=bool)
    limit = step * 30.0 / float(fps)                                   # same speed at any fps
    planted = (p[1:, :, 2] < height) & (p[:-1, :, 2] < height)
    moved = np.linalg.norm(p[1:, :, :2] - p[:-1, :, :2], axis=-1) > limit
    return np.any(planted & moved, axis=1)


def foot_skate(positions: np.ndarray, skeleton, fps: float = 30.0) -> float:
    """Fraction of frame steps in which a foot within 5 cm of the floor moves > 2.5 cm."""
    mask = skating_frames(positions, skeleton, fps)
    return float(mask.mean()) if mask.size else 0.0


def seam_foot_skate(positions: np.ndarray, skeleton, seams: list[int], fps: float = 30.0,
                    radius: int = 8) -> float:
    """Foot skate restricted to frame steps within ``radius`` frames of a clip seam."""
    mask = skating_frames(positions, skeleton, fps)
    if not seams or not mask.size:
        return 0.0
    near = np.zeros(mask.shape, dtype=bool)
    for s in seams:
        near[max(0, s - 1 - radius):min(mask.size, s + radius)] = True
    return float(mask[near].mean()) if near.any() else 0.0
