"""A motion: per-frame root position and local joint rotations of one skeleton."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .skeleton import Skeleton


@dataclass(eq=False)
class Motion:
    """Sampled motion of a skeleton (thesis 2.1: pose = root position + joint orientations).

    ``root_positions (F, 3)`` is the root's position (it replaces the root offset, as BVH
    position channels do); ``rotations (F, J, 4)`` are local unit quaternions (w, x, y, z),
    child-to-parent. ``joint_translations (F, J, 3)`` holds the local translation of every
    joint when some non-root joint has BVH position channels (rows of joints without position
    channels hold the rest offset), else ``None``.
    """

    skeleton: Skeleton
    root_positions: np.ndarray
    rotations: np.ndarray
    fps: float
    joint_translations: np.ndarray | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        self.root_positions = np.asarray(self.root_positions, dtype=np.float64).reshape(-1, 3)
        f = self.root_positions.shape[0]
        j = self.skeleton.num_joints
        self.rotations = np.asarray(self.rotations, dtype=np.float64).reshape(f, j, 4)
        if self.joint_translations is not None:
            self.joint_translations = np.asarray(self.joint_translations,
                                                 dtype=np.float64).reshape(f, j, 3)
        if not self.fps > 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        self.fps = float(self.fps)

    @property
    def num_frames(self) -> int:
        return int(self.root_positions.shape[0])

    @property
    def frame_time(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return max(self.num_frames - 1, 0) / self.fps

    def local_translations(self) -> np.ndarray:
        """``(F, J, 3)`` translation of each joint in its parent (root row = root position)."""
        if self.joint_translations is not None:
            out = self.joint_translations.copy()
        else:
            out = np.broadcast_to(self.skeleton.offsets,
                                  (self.num_frames,) + self.skeleton.offsets.shape).copy()
        if self.skeleton.num_joints:
            out[:, 0] = self.root_positions
        return out

    def slice(self, start: int, end_inclusive: int) -> "Motion":
        """Frames ``start..end_inclusive`` (inclusive, like the ``.lab`` ranges)."""
        if not 0 <= start <= end_inclusive < self.num_frames:
            raise IndexError(f"frame range [{start}, {end_inclusive}] outside "
                             f"0..{self.num_frames - 1}")
        sl = slice(start, end_inclusive + 1)
        jt = None if self.joint_translations is None else self.joint_translations[sl].copy()
        return Motion(self.skeleton, self.root_positions[sl].copy(), self.rotations[sl].copy(),
                      self.fps, jt, name=self.name)

    def copy(self) -> "Motion":
        jt = None if self.joint_translations is None else self.joint_translations.copy()
        return Motion(self.skeleton.copy(), self.root_positions.copy(), self.rotations.copy(),
                      self.fps, jt, name=self.name)
