"""Foot skate: how often a planted foot slides, the number that says whether stitching hurts.

A foot counts as planted when its lowest point (toe or ankle joint) is within ``height`` of the
floor (z = 0); it skates in a frame when that point moves more than ``speed`` horizontally from
the previous frame. The score is the fraction of frame steps in which any foot skates, so a
scene can be compared against the raw capture it was cut from.
"""

from __future__ import annotations

import numpy as np

from ..library.build import LIBRARY_FPS
from ..motion.fk import pose_kinematics
from ..motion.skeleton import find_joint

CONTACT_HEIGHT = 0.05   # metres above the floor
SKATE_STEP = 0.025      # metres per frame (at LIBRARY_FPS)


def foot_joints(skeleton) -> list[int]:
    """Toe (else foot) joint of each leg: the point that touches the floor when planted."""
    out = []
    for side in ("Left", "Right"):
        j = find_joint(skeleton, f"{side}Toe", f"{side}ToeBase", f"{side}Toe_End", f"{side}Foot")
        if j is not None:
            out.append(j)
    if not out:
        raise ValueError("skeleton has no foot joints (LeftToe/LeftFoot, RightToe/RightFoot)")
    return out


def skating_frames(positions: np.ndarray, skeleton, fps: float = LIBRARY_FPS,
                   height: float = CONTACT_HEIGHT, step: float = SKATE_STEP) -> np.ndarray:
    """Boolean (F-1,) mask: frame step t -> t+1 where a planted foot slides."""
    feet = foot_joints(skeleton)
    p = np.asarray(positions, dtype=np.float64)[:, feet]              # (F, 2, 3)
    if len(p) < 2:
        return np.zeros(0, dtype=bool)
    limit = step * LIBRARY_FPS / float(fps)                            # same speed at any fps
    planted = (p[1:, :, 2] < height) & (p[:-1, :, 2] < height)
    moved = np.linalg.norm(p[1:, :, :2] - p[:-1, :, :2], axis=-1) > limit
    return np.any(planted & moved, axis=1)


def foot_skate(positions: np.ndarray, skeleton, fps: float = LIBRARY_FPS) -> float:
    """Fraction of frame steps in which a foot within 5 cm of the floor moves > 2.5 cm."""
    mask = skating_frames(positions, skeleton, fps)
    return float(mask.mean()) if mask.size else 0.0


def seam_foot_skate(positions: np.ndarray, skeleton, seams: list[int], fps: float = LIBRARY_FPS,
                    radius: int = 8) -> float:
    """Foot skate restricted to frame steps within ``radius`` frames of a clip seam."""
    mask = skating_frames(positions, skeleton, fps)
    if not seams or not mask.size:
        return 0.0
    near = np.zeros(mask.shape, dtype=bool)
    for s in seams:
        near[max(0, s - 1 - radius):min(mask.size, s + radius)] = True
    return float(mask[near].mean()) if near.any() else 0.0


def _seam_step_windows(steps: int, seams: list[int], radius: int) -> list[slice]:
    """Frame-step windows [s - 1 - radius, s + radius) around each seam (``seam_foot_skate``)."""
    return [slice(max(0, s - 1 - radius), min(steps, s + radius)) for s in seams]


class SeamSkate:
    """Foot skate at seams of whole scenes against the source capture (issue 6).

    ``add(locked, unlocked, library)`` takes the same plan's ``player_motions`` with and
    without the foot lock. For the scene, locked and unlocked, and for the source capture
    (the clip ends that meet at the seams, straight from the library) it accumulates:

    * ``skate``: the issue's measure, the fraction of frame steps within ``radius`` of a seam
      in which a foot within 5 cm of the floor moves more than 2.5 cm (``skating_frames``);
    * ``strict``: the same with the denominator fixed, so that lifting a foot off the floor
      does not count as keeping it still: of the (step, foot) pairs whose toe is low at both
      ends in a reference motion, the fraction in which the foot moves more than 2.5 cm. The
      reference is the unlocked scene for the scene, the capture itself for the source;
    * ``lifted``: of the (frame, foot) pairs in the windows whose toe is low in the unlocked
      scene, the fraction whose toe is >= 5 cm higher in the locked scene (``scene``) or in
      the placed capture at the same frames (``source``: how much the stitch itself lowers
      feet the capture had up);
    * ``lifted_off_capture``: of the (frame, foot) pairs whose toe is low in the placed
      capture, the fraction >= 5 cm higher in the scene (locked and unlocked): planted feet
      taken off the floor.
    """

    KEYS = ("scene, foot lock", "scene, no foot lock", "source capture")

    def __init__(self, radius: int = 8, height: float = CONTACT_HEIGHT,
                 step: float = SKATE_STEP):
        self.radius, self.height, self.step = radius, height, step
        self._skate = {k: [0, 0] for k in self.KEYS}
        self._strict = {k: [0, 0] for k in self.KEYS}
        self._lifted = {k: [0, 0] for k in self.KEYS}
        self._off = {k: [0, 0] for k in self.KEYS[:2]}

    @staticmethod
    def _ratio(pair) -> float:
        return pair[0] / pair[1] if pair[1] else 0.0

    def skate(self, key: str) -> float:
        return self._ratio(self._skate[key])

    def strict(self, key: str) -> float:
        return self._ratio(self._strict[key])

    def lifted(self, key: str) -> float:
        return self._ratio(self._lifted[key])

    def lifted_off_capture(self, key: str) -> float:
        return self._ratio(self._off[key])

    def _count_strict(self, key, pos, ref, t):
        z = ref[:, :, 2]
        low = (z[t] < self.height) & (z[t + 1] < self.height)
        moved = np.linalg.norm(pos[t + 1, :, :2] - pos[t, :, :2], axis=-1) > self.step
        self._strict[key][0] += int((low & moved).sum())
        self._strict[key][1] += int(low.sum())

    def add(self, locked: dict, unlocked: dict, library) -> None:
        sk = library.skeleton
        feet = foot_joints(sk)
        source_cache: dict[int, np.ndarray] = {}
        for pid, m in locked.items():
            if not m.seams:
                continue
            free = unlocked[pid]
            pos = {"scene, foot lock": pose_kinematics(sk, m.root_positions, m.rotations),
                   "scene, no foot lock": pose_kinematics(sk, free.root_positions,
                                                            free.rotations)}
            raw = m.raw_positions[:, feet]
            ref = pos["scene, no foot lock"][:, feet]
            for key, p in pos.items():
                mask = skating_frames(p, sk, height=self.height, step=self.step)
                for w in _seam_step_windows(mask.size, m.seams, self.radius):
                    t = np.arange(mask.size)[w]
                    self._skate[key][0] += int(mask[w].sum())
                    self._skate[key][1] += int(t.size)
                    self._count_strict(key, p[:, feet], ref, t)
                    fr = np.arange(t[0], t[-1] + 2) if t.size else t
                    z_ref, z_raw, z = ref[fr, :, 2], raw[fr, :, 2], p[fr][:, feet, 2]
                    low_ref, low_raw = z_ref < self.height, z_raw < self.height
                    if key == "scene, foot lock":
                        self._lifted[key][0] += int((low_ref & (z - z_ref >= 0.05)).sum())
                        self._lifted[key][1] += int(low_ref.sum())
                        src = "source capture"
                        self._lifted[src][0] += int((low_ref & (z_raw - z_ref >= 0.05)).sum())
                        self._lifted[src][1] += int(low_ref.sum())
                    else:
                        self._lifted[key][1] += int(low_ref.sum())   # 0 by definition
                    self._off[key][0] += int((low_raw & (z - z_raw >= 0.05)).sum())
                    self._off[key][1] += int(low_raw.sum())
            ids = [i.clip_index for i in m.instances]
            for a, b in zip(ids[:-1], ids[1:]):
                for clip, part in ((a, slice(-self.radius - 1, None)),
                                   (b, slice(0, self.radius + 1))):
                    if clip not in source_cache:
                        rows = library.rows(clip)
                        source_cache[clip] = pose_kinematics(
                            sk, library.root_positions[rows].astype(np.float64),
                            library.rotations[rows].astype(np.float64))
                    p = source_cache[clip]
                    mask = skating_frames(p, sk, height=self.height, step=self.step)[part]
                    key = "source capture"
                    self._skate[key][0] += int(mask.sum())
                    self._skate[key][1] += int(mask.size)
                    t = np.arange(len(p) - 1)[part]
                    self._count_strict(key, p[:, feet], p[:, feet], t)

    def table(self) -> str:
        rows = [f"{'':<22} {'skate':>6} {'strict':>6} {'lifted':>6} {'lifted off capture':>19}"]
        for key in self.KEYS:
            off = f"{self.lifted_off_capture(key):.3f}" if key in self._off else "-"
            rows.append(f"{key:<22} {self.skate(key):6.3f} {self.strict(key):6.3f} "
                        f"{self.lifted(key):6.3f} {off:>19}")
        return "\n".join(rows)


def seam_step_speeds(positions: np.ndarray, seams: list[int], *, first: int, last: int,
                     clear: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint displacement per frame step (metres/frame) of one player, split into the
    steps across a seam and the steps inside clips.

    ``positions`` is ``(F, J, 3)`` by scene frame; step ``k`` goes from frame ``k`` to
    ``k + 1``; the step across the seam at ``s`` (the later clip's first frame) is ``s - 1``.
    Inside-clip steps lie in ``[first, last)`` (the frames the plan's clips cover) and more
    than ``clear`` steps from every seam step (outside the Stitch window, so they are the
    clips' own motion). Returns ``(seam (S, J), inside (N, J))``.
    """
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=-1)          # (F-1, J)
    steps = np.arange(speed.shape[0])
    seam_steps = np.array([s - 1 for s in seams if 1 <= s < positions.shape[0]], dtype=int)
    inside = (steps >= first) & (steps < last)
    if seam_steps.size:
        inside &= np.abs(steps[:, None] - seam_steps[None, :]).min(axis=1) > clear
    return speed[seam_steps], speed[inside]


def near_seam_speeds(positions: np.ndarray, seams: list[int], radius: int = 3) -> np.ndarray:
    """Per-joint displacement per frame step of each clip's own motion next to its seams: the
    ``radius`` steps before and after every seam step, never the step across it. Given the
    placed clips before stitching (``PlayerMotion.raw_positions``) this is how fast the
    capture itself moves where the seams are, the baseline a seam step is compared with."""
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    crossing = {s - 1 for s in seams}
    steps = sorted({k for s in seams
                    for k in [*range(s - 1 - radius, s - 1), *range(s, s + radius)]
                    if 0 <= k < speed.shape[0] and k not in crossing})
    return speed[np.array(steps, dtype=int)]


def pooled_seam_speeds(positions: dict[str, np.ndarray], motions: dict, frame_count: int,
                       clear: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``seam_step_speeds`` and ``near_seam_speeds`` pooled over the players of one plan:
    ``positions`` is player -> ``(F, J, 3)`` (e.g. Blender's evaluated rigs), ``motions`` the
    ``PlayerMotion`` of each player. Returns ``(seam, inside, near)`` per-joint step speeds."""
    seam, inside, near = [], [], []
    for pid, m in motions.items():
        first = max(0, m.instances[0].start)
        last = min(int(frame_count) - 1, m.instances[-1].end)
        s, i = seam_step_speeds(positions[pid], m.seams, first=first, last=last, clear=clear)
        seam.append(s)
        inside.append(i)
        near.append(near_seam_speeds(m.raw_positions, m.seams))
    return tuple(np.concatenate(x) for x in (seam, inside, near))
