"""Left-right mirrored copies of clips, to give thin terminals more variety.

Mirroring reflects a take across the vertical plane y = 0 of the court frame (``M =
diag(1, -1, 1)``) and swaps Left/Right joints. For a skeleton whose rest pose is symmetric
under M, the mirrored local rotation of joint j is ``M R_j' M`` of its mirror joint j', which for
a quaternion (w, x, y, z) is (w, -x, y, -z); root positions become (x, -y, z), headings -h,
and the ball changes hands. ``pivot_left`` clips become ``pivot_right`` ones and vice versa.
"""

from __future__ import annotations

import numpy as np

from ..motion.skeleton import Skeleton
from .clips import BALL_LEFT, BALL_RIGHT, Clip

SYMMETRY_TOLERANCE_M = 0.005
MIRROR_TERMINAL = {"pivot_left": "pivot_right", "pivot_right": "pivot_left"}
MIRROR_LABEL = {"pivot_l": "pivot_r", "pivot_r": "pivot_l", "feint_l": "feint_r",
                "feint_r": "feint_l", "pivot_left": "pivot_right", "pivot_right": "pivot_left"}
MIRROR_SUFFIX = "@mirror"
_REFLECT = np.array([1.0, -1.0, 1.0])
_REFLECT_QUAT = np.array([1.0, -1.0, 1.0, -1.0])


SIDE_WORDS = (("Left", "Right"), ("left", "right"), ("L_", "R_"), ("l_", "r_"))


def _swap_side(name: str) -> str:
    for a, b in SIDE_WORDS:
        if a in name:
            return name.replace(a, b)
        if b in name:
            return name.replace(b, a)
    return name


def twin_by_name(skeleton: Skeleton) -> np.ndarray | None:
    """Index of every joint's left/right twin by name (itself on the midline), or None when
    a side has no twin. Names only: the rest pose is not looked at."""
    index = {n: j for j, n in enumerate(skeleton.names)}
    perm = np.array([index.get(_swap_side(n), -1) for n in skeleton.names])
    return None if np.any(perm < 0) else perm


def mirror_joint_map(skeleton: Skeleton) -> np.ndarray | None:
    """Index of each joint's mirror joint, or None when the rig is not left-right symmetric."""
    perm = twin_by_name(skeleton)
    if perm is None:
        return None
    mirrored = skeleton.offsets[perm[1:]] * _REFLECT
    if np.abs(mirrored - skeleton.offsets[1:]).max() > SYMMETRY_TOLERANCE_M:
        return None
    return perm


def mirror_frames(root: np.ndarray, rotations: np.ndarray, headings: np.ndarray,
                  ball: np.ndarray, perm: np.ndarray) -> tuple[np.ndarray, ...]:
    """Mirrored copies of frame rows (root (n,3), rotations (n,J,4), headings (n,), ball (n,))."""
    swapped_ball = ball.copy()
    swapped_ball[ball == BALL_RIGHT] = BALL_LEFT
    swapped_ball[ball == BALL_LEFT] = BALL_RIGHT
    return (root * _REFLECT, rotations[:, perm] * _REFLECT_QUAT, -headings, swapped_ball)


def mirrored_clip(clip: Clip, offset: int, mirrored_ids: set[str]) -> Clip:
    """The record of the mirror copy of ``clip`` whose rows start at ``offset``."""
    hand = {"right": "left", "left": "right"}.get(clip.ball_hand or "", None)
    partner = clip.partner + MIRROR_SUFFIX if clip.partner in mirrored_ids else None
    return Clip(clip_id=clip.clip_id + MIRROR_SUFFIX,
                terminal=MIRROR_TERMINAL.get(clip.terminal, clip.terminal),
                label=MIRROR_LABEL.get(clip.label, clip.label), source=clip.source,
                start=clip.start, end=clip.end, events=dict(clip.events), partner=partner,
                ball_hand=hand, offset=offset, length=clip.length, take=clip.take,
                person=clip.person, label_source="mirror", source_fps=clip.source_fps)


def clips_to_mirror(clips: list[Clip], mode: str, thin_count: int) -> list[int]:
    """Indices to mirror: ``all``, or for ``thin`` the clips whose terminal or mirrored
    terminal is thin (fewer than ``thin_count`` clips), together with their partners."""
    if mode == "none":
        return []
    if mode == "all":
        return list(range(len(clips)))
    if mode != "thin":
        raise ValueError(f"mirror mode must be none, thin or all, got {mode!r}")
    counts: dict[str, int] = {}
    for clip in clips:
        counts[clip.terminal] = counts.get(clip.terminal, 0) + 1
    by_id = {clip.clip_id: i for i, clip in enumerate(clips)}
    chosen = {i for i, clip in enumerate(clips)
              if min(counts[clip.terminal],
                     counts.get(MIRROR_TERMINAL.get(clip.terminal, clip.terminal), 0)) < thin_count}
    chosen |= {by_id[clips[i].partner] for i in list(chosen) if clips[i].partner in by_id}
    return sorted(chosen)
