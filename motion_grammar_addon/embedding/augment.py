"""Training-time augmentation of labelled takes: left/right mirroring and speed changes.

Mirroring reflects every joint's local frame across the skeleton's lateral axis (the axis
under which the rest offsets of each Left joint equal those of its Right twin; Z for the SNU
skeleton) and swaps Left and Right joints: the local rotation ``R_j`` becomes ``M R_j' M``
with ``M`` the reflection, ``j'`` the twin. Left/right labels swap (``pivot_left`` <->
``pivot_right``). Speed changes resample a take's feature sequence in time (linear
interpolation; labels and clip ends follow).
"""

from __future__ import annotations

import numpy as np

from ..library.mirror import MIRROR_TERMINAL, twin_by_name
from ..motion import Skeleton


def twin_joints(skeleton: Skeleton) -> np.ndarray | None:
    """Index of every joint's left/right twin by name (itself on the midline), or None when
    a side has no twin or the names carry no sides."""
    perm = twin_by_name(skeleton)
    if perm is None or np.all(perm == np.arange(len(perm))):
        return None
    return perm


def mirror_map(skeleton: Skeleton) -> tuple[np.ndarray, int] | None:
    """(twin index of each joint, lateral axis) or None when the rig is not symmetric."""
    perm = twin_joints(skeleton)
    if perm is None:
        return None
    offsets = np.asarray(skeleton.offsets[1:], dtype=float)
    scale = max(float(np.linalg.norm(offsets, axis=1).mean()), 1e-9)
    for axis in range(3):
        reflect = np.ones(3)
        reflect[axis] = -1.0
        if np.abs(skeleton.offsets[perm[1:]] * reflect - offsets).max() <= 0.01 * scale:
            return perm, axis
    return None


def mirror_pose_features(features: np.ndarray, perm: np.ndarray, axis: int) -> np.ndarray:
    """Mirrored copy of ``frames.pose_features`` rows (joints 1..J-1, 3x3 each)."""
    f = len(features)
    mats = features.reshape(f, -1, 3, 3)
    m = np.ones(3, dtype=features.dtype)
    m[axis] = -1
    signs = np.outer(m, m)
    return (mats[:, perm[1:] - 1] * signs).reshape(f, -1)


def mirror_labels(labels: np.ndarray, terminals: list[str]) -> np.ndarray:
    table = np.array([terminals.index(MIRROR_TERMINAL[t]) if MIRROR_TERMINAL.get(t) in terminals
                      else k for k, t in enumerate(terminals)])
    return np.where(labels >= 0, table[np.maximum(labels, 0)], -1)


def mirror_clips(clips: list[tuple[int, int, str]]) -> list[tuple[int, int, str]]:
    return [(a, b, MIRROR_TERMINAL.get(t, t)) for a, b, t in clips]


def change_speed(features: np.ndarray, labels: np.ndarray, clips: list[tuple[int, int, str]],
                 speed: float) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, str]]]:
    """The take played ``speed`` times as fast (0.8 slower, 1.25 faster)."""
    n = len(features)
    t = np.arange(0.0, n - 1 + 1e-9, speed)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    w = (t - lo)[:, None].astype(np.float32)
    feats = (features[lo] * (1 - w) + features[hi] * w).astype(np.float32)
    new_labels = labels[np.rint(t).astype(int)]
    last = len(t) - 1
    new_clips = [(min(last, int(round(a / speed))), min(last, int(round(b / speed))), k)
                 for a, b, k in clips]
    return feats, new_labels, new_clips
