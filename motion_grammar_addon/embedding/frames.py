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


ROOT_FEATURES = 9           # root motion (5), then the hands (4)
BODY_FEATURES = 5           # forward, lateral, vertical speed, turn rate, pelvis height
ROOT_MIRRORED = (1, 3)      # columns whose sign a left/right mirror flips
ROOT_SWAPPED = ((5, 6), (7, 8))   # left/right hand columns a mirror swaps
ROOT_VELOCITIES = (0, 1, 2, 3, 7, 8)
ROOT_CLIP = 10.0
HAND_WINDOW = 15            # frames (0.5 s) over which the hands' vertical speed varies


def root_features(motion: Motion) -> np.ndarray:
    """(F, 9) float32 root motion in the body's own frame: forward, lateral and vertical
    pelvis speed (leg lengths per second), turn rate (rad/s) and pelvis height (leg
    lengths); then each hand's height above the pelvis (left, right; leg lengths) and the
    standard deviation of its vertical speed over ``HAND_WINDOW`` frames (left, right; leg
    lengths per second): dribbling pumps one hand up and down at any running speed, which
    tells a fast dribble from a run in every capture session (docs/embedding.md). Pose
    features hold no root motion, yet walk, run, idle and guard differ mostly by it. The
    lateral axis runs between the hips (the first child of the root that has a
    left/right twin by name; the rest offsets need not be symmetric, as in the retargeted
    CMU takes); Y is up (BVH)."""
    from ..motion.fk import forward_kinematics
    from .augment import twin_joints
    f = motion.num_frames
    out = np.zeros((f, ROOT_FEATURES), dtype=np.float32)
    twins = twin_joints(motion.skeleton)
    parents = motion.skeleton.parents
    hips = [j for j in range(1, motion.skeleton.num_joints)
            if parents[j] == 0 and twins is not None and twins[j] != j]
    if f < 2 or not hips:
        return out
    left, right = hips[0], int(twins[hips[0]])
    world = forward_kinematics(motion)
    chain, j = [], left
    while True:
        kids = [k for k in range(motion.skeleton.num_joints) if parents[k] == j]
        if not kids:
            break
        j = kids[0]
        chain.append(j)
    leg = float(sum(np.linalg.norm(motion.skeleton.offsets[k]) for k in chain[:2])) or 1.0
    lateral = world[:, left, [0, 2]] - world[:, right, [0, 2]]
    lateral /= np.maximum(np.linalg.norm(lateral, axis=1, keepdims=True), 1e-9)
    forward = np.stack([-lateral[:, 1], lateral[:, 0]], axis=1)
    vel = np.diff(world[:, 0], axis=0, prepend=world[:1, 0]) * motion.fps / leg
    out[:, 0] = (vel[:, [0, 2]] * forward).sum(axis=1)
    out[:, 1] = (vel[:, [0, 2]] * lateral).sum(axis=1)
    out[:, 2] = vel[:, 1]
    cross = lateral[:-1, 0] * lateral[1:, 1] - lateral[:-1, 1] * lateral[1:, 0]
    dot = (lateral[:-1] * lateral[1:]).sum(axis=1)
    out[1:, 3] = np.arctan2(cross, dot) * motion.fps
    out[:, 4] = world[:, 0, 1] / leg
    hands = _hands(motion.skeleton, twins)
    if hands is not None:
        y = world[:, list(hands), 1]
        out[:, 5:7] = (y - world[:, :1, 1]) / leg
        vy = np.diff(y, axis=0, prepend=y[:1]) * motion.fps / leg
        half = HAND_WINDOW // 2
        pad = np.pad(vy, ((half, half), (0, 0)), mode="edge")
        out[:, 7:9] = np.lib.stride_tricks.sliding_window_view(
            pad, HAND_WINDOW, axis=0)[:f].std(axis=-1)
    return np.clip(out, -ROOT_CLIP, ROOT_CLIP)     # capture glitches (a jumping root)


def _hands(skeleton: Skeleton, twins: np.ndarray) -> tuple[int, int] | None:
    """(left, right) hand joints: the joints named ``*hand`` (no fingers) with a twin."""
    for j, name in enumerate(skeleton.names):
        if name.lower().endswith("hand") and twins[j] != j and "left" in name.lower():
            return j, int(twins[j])
    return None
