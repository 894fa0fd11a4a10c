"""Per-terminal clip feature arrays, precomputed once per library for the hot loop.

For each terminal: the clips' library indices, their root *advance* (where the next clip
starts, in this clip's start frame: the end displacement plus one frame of the end velocity,
so consecutive clips neither stall nor jump), heading change, length in frames, the frame
offset and local pose of the terminal's key event, and the local path of every frame. The
synthesiser only ever indexes these arrays.

Per library frame there is also a *body proxy* for the collision factor: the floor-plane
offsets of a few joints (pelvis = the root, chest, head) from the root, in the frame's own
heading frame. Placing a frame's root at a world pose [x, y, heading] places its proxy with
the same rotation, so at sampling time the proxy is only rotated and moved, never
recomputed (forward kinematics runs once, here, over the few joints it needs; about 15 ms
for the SNU library).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SynthesisError
from ..motion.fk import forward_kinematics
from ..motion.motion import Motion
from ..scene.stitch import STITCH_FRAMES, warp_weights

# Which clip event marks the terminal's key moment, and where it falls when unannotated
# (fraction of the clip length).
EVENT_KEYS: dict[str, tuple[tuple[str, ...], float]] = {
    "pass": (("release",), 0.55),
    "catch": (("catch",), 0.4),
    "shoot": (("release", "shot"), 0.6),
    "layup": (("release", "shot"), 0.7),
    "fake_shot": (("release",), 0.5),
    "screen": (("contact", "screen"), 0.5),
    "push": (("contact", "push"), 0.5),
    "block": (("block", "contact"), 0.5),
    "hold": (("pickup", "catch"), 0.3),
    "feint": (("contact",), 0.5),
}


# Joints standing for the body in the collision test, after the root (pelvis): the first
# name of each group that the skeleton has (case-insensitive). Hands are left out on
# purpose: in the SNU two-person takes a guard's hand comes within 0.08 m (floor plane) of
# the dribbler's torso without any contact (it is above or below it), so hands in the floor
# plane would flag real, clean defence.
BODY_JOINTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("chest", ("Spine2", "Chest", "UpperChest", "Spine1", "spine_03", "Spine")),
    ("head", ("Head", "Neck")),
)


def _joint_named(names: list[str], candidates: tuple[str, ...]) -> int | None:
    """Index of the first candidate name the skeleton has (case-insensitive): skeletons
    other than SNU's name their spine and head joints differently."""
    lowered = {n.lower(): i for i, n in enumerate(names)}
    for c in candidates:
        if c.lower() in lowered:
            return lowered[c.lower()]
    return None


def body_offsets(library, rows: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """Body proxy per library row: ``(len(rows), P)`` floor-plane offsets from the root as
    complex numbers ``x + iy`` (placing them is one complex multiply), in the frame's own
    heading frame (+x = the hip heading the local paths use); point 0 is the root itself
    ("pelvis", offset 0), then the :data:`BODY_JOINTS`. Also the points' body-part names.

    A library without a skeleton or frame arrays (a synthetic test library) gets the root
    alone, so the collision factor falls back to root distances.
    """
    rows = np.asarray(rows, dtype=np.int64)
    root_only = np.zeros((rows.shape[0], 1), dtype=np.complex128), ("pelvis",)
    skeleton = getattr(library, "skeleton", None)
    root = getattr(library, "root_positions", None)
    rot = getattr(library, "rotations", None)
    head = getattr(library, "headings", None)
    if skeleton is None or root is None or rot is None or head is None:
        return root_only
    found = [(_joint_named(list(skeleton.names), names), part) for part, names in BODY_JOINTS]
    found = [(j, part) for j, part in found if j is not None and j != 0]
    if not found:
        return root_only
    q = np.asarray(rot[rows], dtype=np.float64)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    r = np.asarray(root[rows], dtype=np.float64)
    pos = forward_kinematics(Motion(skeleton, r, q, float(library.fps)),
                             joints=[j for j, _ in found])
    rel = (pos[:, :, 0] - r[:, None, 0]) + 1j * (pos[:, :, 1] - r[:, None, 1])
    turn = np.exp(-1j * np.asarray(head, dtype=np.float64)[rows])[:, None]
    out = np.zeros((rows.shape[0], len(found) + 1), dtype=np.complex128)
    out[:, 1:] = rel * turn
    return out, ("pelvis",) + tuple(part for _, part in found)


def seam_weights(length: np.ndarray, delta: int = STITCH_FRAMES) -> np.ndarray:
    """Per row of back-to-back clips of ``length`` frames, ``(rows, 2)``: the share of the
    jump at the clip's first frame (column 0, negative) and at its last frame (column 1)
    that the scene's Stitch (``scene.stitch``) adds to the row: -/+ w/2 with ``w = cos(pi/2
    * t / span)``, t frames from the seam, span = min(delta, length - 1). The rendered pose
    near a seam is the clips' pose plus these shares of the jump; the collision proxy adds
    the same (first order: the Stitch warps rotations, the proxy moves its points)."""
    length = np.asarray(length, dtype=np.int64)
    starts = np.concatenate(([0], np.cumsum(length)[:-1]))
    pos = np.arange(int(length.sum())) - np.repeat(starts, length)
    n = np.repeat(length, length)
    span = np.maximum(np.minimum(delta, n - 1), 1).astype(np.float64)
    return np.stack([-0.5 * warp_weights(pos, span), 0.5 * warp_weights(n - 1 - pos, span)],
                    axis=1)


def event_offset(clip) -> int:
    """Frame of the clip's key event (:data:`EVENT_KEYS`: annotated, else a fraction of it)."""
    keys, frac = EVENT_KEYS.get(clip.terminal, ((), 0.5))
    off = next((int(clip.events[k]) for k in keys if k in clip.events), None)
    if off is None:
        off = int(round(frac * (clip.length - 1)))
    return int(np.clip(off, 0, clip.length - 1))


def _clip_arrays(clips, rows: np.ndarray):
    """Per clip: local path (heading unwrapped), advance, length, event frame, event pose and
    mid pose (the arrays :class:`LibraryFeatures` indexes)."""
    n = len(clips)
    local_paths: list[np.ndarray] = []
    advance = np.zeros((n, 3))
    length = np.zeros(n, dtype=np.int64)
    event = np.zeros(n, dtype=np.int64)
    event_pose = np.zeros((n, 3))
    mid_pose = np.zeros((n, 3))
    for i, clip in enumerate(clips):
        lp = rows[clip.offset:clip.offset + clip.length].copy()
        lp[:, 2] = np.unwrap(lp[:, 2])
        local_paths.append(lp)
        length[i] = clip.length
        if clip.length >= 2:
            vel = lp[-1] - lp[-2]
            # one more frame at the end velocity (rotated by the end heading difference)
            advance[i] = lp[-1] + vel
            advance[i, 2] = lp[-1, 2] + vel[2]
        else:
            advance[i] = lp[-1]
        event[i] = event_offset(clip)
        event_pose[i] = lp[event[i]]
        mid_pose[i] = lp[(clip.length - 1) // 2]
    return local_paths, advance, length, event, event_pose, mid_pose


@dataclass
class TerminalTable:
    """Arrays over the clips of one terminal (row i = clip ``index[i]`` of the library)."""

    terminal: str
    index: np.ndarray        # (n,) library clip indices
    advance: np.ndarray      # (n,3) [x, y, heading] of the next clip's start, local frame
    length: np.ndarray       # (n,) frames
    event: np.ndarray        # (n,) key event frame offset
    event_pose: np.ndarray   # (n,3) local [x, y, heading] at the event
    mid_pose: np.ndarray     # (n,3) local pose at the middle frame
    step: np.ndarray         # (n,) advance distance (metres)

    @property
    def size(self) -> int:
        return int(self.index.shape[0])


class LibraryFeatures:
    """Everything synthesis reads from an :class:`ActionLibrary`, as flat arrays."""

    def __init__(self, library) -> None:
        self.library = library
        self.fps = float(library.fps)
        clips = library.clips
        n = len(clips)
        if n == 0:
            raise SynthesisError("the action library has no clips",
                                 hint="build one with 'library build'")
        self.clip_ids = [c.clip_id for c in clips]
        self.terminal_of = [c.terminal for c in clips]
        self.local_paths, advance, length, event, event_pose, mid_pose = _clip_arrays(
            clips, np.asarray(library.local_path_rows, dtype=np.float64))
        self.offset = np.cumsum(np.concatenate(([0], length[:-1])))
        self.path_rows = np.concatenate(self.local_paths)   # all local paths back to back
        # the body proxy of every row of path_rows (same order, see body_offsets) and the
        # turn of each row's heading frame from its clip's start (exp(i local heading));
        # for the Stitch at a seam (instantiate.place_body): each clip's first proxy, its
        # last one extrapolated by one frame, and every row's share of the seams' jumps
        lib_rows = np.concatenate([np.arange(c.offset, c.offset + c.length) for c in clips])
        self.body, self.body_names = body_offsets(library, lib_rows)
        self.path_turn = np.exp(1j * self.path_rows[:, 2])
        # farthest any proxy point gets from its pelvis in the library, with room for the
        # share of a seam's jump the Stitch adds (the collision test's broad phase)
        self.max_reach = float(np.abs(self.body - self.body[:, :1]).max()) + 0.25
        last = self.offset + length - 1
        self.body_first = self.body[self.offset]
        self.body_extrap = 2.0 * self.body[last] - self.body[np.maximum(last - 1, self.offset)]
        self.seam_share = seam_weights(length)
        # for the ball at a pass's release and catch (synthesis.plan.event_ball): clip ids to
        # indices, each clip's hip headings as scene.poses computes them, each clip's own held
        # ball at its event (event_ball; caches filled on use)
        self.clip_lookup = {cid: i for i, cid in enumerate(self.clip_ids)}
        self._clip_headings: dict[int, np.ndarray] | None = None
        self._event_balls: dict[int, np.ndarray] = {}
        self.window_balls: dict[tuple, np.ndarray] = {}   # plan.window_ball's cache
        self.advance = advance
        self.length = length
        self.event = event
        self.event_pose = event_pose
        self.mid_pose = mid_pose
        cost = np.asarray(library.transition_cost, dtype=np.float64)
        finite = cost[np.isfinite(cost)]
        scale = float(np.median(finite)) if finite.size else 1.0
        self.transition = np.where(np.isfinite(cost), cost, 10.0 * scale) / max(scale, 1e-9)
        self.tables: dict[str, TerminalTable] = {}
        for terminal in sorted(set(self.terminal_of)):
            idx = np.flatnonzero(np.array(self.terminal_of, dtype=object) == terminal)
            adv = advance[idx]
            self.tables[terminal] = TerminalTable(
                terminal=terminal, index=idx, advance=adv, length=length[idx],
                event=event[idx], event_pose=event_pose[idx], mid_pose=mid_pose[idx],
                step=np.hypot(adv[:, 0], adv[:, 1]))
        self.position_in_table = np.zeros(n, dtype=np.int64)
        for table in self.tables.values():
            self.position_in_table[table.index] = np.arange(table.size)

    def table(self, terminal: str) -> TerminalTable:
        try:
            return self.tables[terminal]
        except KeyError:
            raise SynthesisError(f"the library has no clip of terminal '{terminal}'",
                                 hint="add labelled clips of it or change the diagram") from None

    @property
    def clip_headings(self) -> dict[int, np.ndarray]:
        """Every clip's hip headings (``scene.poses.library_headings``), made on first use:
        the cache ``player_motion`` takes (the sampler's held balls, the plan's evaluation)."""
        if self._clip_headings is None:
            from ..scene.poses import library_headings
            self._clip_headings = library_headings(self.library)
        return self._clip_headings

    def event_ball(self, clip: int) -> np.ndarray:
        """``(3,)``: the ball in the hands at ``clip``'s key event (:data:`EVENT_KEYS`), the
        clip played alone with its first root sample at the origin facing +x
        (``scene.ball.held_ball``); placed by a clip's placement it is the scene's held
        ball there wherever no seam or neighbouring clip reaches (``plan.event_window``).
        Computed on first use and kept."""
        out = self._event_balls.get(clip)
        if out is None:
            from ..scene.ball import held_ball
            lp = self.local_paths[clip]
            n = int(self.length[clip])
            c = self.library.clips[clip]
            entry = {"id": "clip", "root_path": np.column_stack([lp[:, :2],
                                                                 np.degrees(lp[:, 2])]),
                     "clips": [{"clip_id": c.clip_id, "terminal": c.terminal, "start_frame": 0,
                                "end_frame": n - 1, "x": 0.0, "y": 0.0, "heading_deg": 0.0}]}
            out = self._event_balls[clip] = held_ball(
                self.library, entry, n, [int(self.event[clip])], self.clip_lookup,
                self.clip_headings)[0]
        return out

    def has(self, terminal: str) -> bool:
        return terminal in self.tables
