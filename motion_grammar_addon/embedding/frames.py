"""Per-frame network input: local orientation of every non-root joint as a 3x3 matrix.

Matrices keep every value in [-1, 1] and, with 9 numbers for 3 degrees of freedom, help
regularise (thesis 4.2). The SNU skeleton gives 21 joints x 9 = 189 values per frame.
Segmentation and classification see windows of 5 consecutive frames.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..motion import Motion, Skeleton
from ..motion.rotations import quat_to_matrix

WINDOW = 5


def pose_features(motion: Motion) -> np.ndarray:
    """(F, 9 * (J - 1)) float32: rotation matrices of joints 1..J-1, row-major."""
    mats = quat_to_matrix(motion.rotations[:, 1:])           # (F, J-1, 3, 3)
    return mats.reshape(motion.num_frames, -1).astype(np.float32)


def stack_windows(features: np.ndarray, width: int = WINDOW) -> np.ndarray:
    """(F, width * D): each frame with its neighbours, edges padded by repetition."""
    half = width // 2
    padded = np.concatenate([np.repeat(features[:1], half, 0), features,
                             np.repeat(features[-1:], half, 0)])
    return np.concatenate([padded[k:k + len(features)] for k in range(width)], axis=1)


def skeleton_signature(skeleton: Skeleton) -> str:
    """Identifies a skeleton's joint layout (names and parents), not its bone lengths."""
    text = "|".join(f"{n}:{p}" for n, p in zip(skeleton.names, skeleton.parents.tolist()))
    return hashlib.sha1(text.encode()).hexdigest()[:16]
