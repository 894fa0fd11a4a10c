"""Per-terminal clip feature arrays, precomputed once per library for the hot loop.

For each terminal: the clips' library indices, their root *advance* (where the next clip
starts, in this clip's start frame: the end displacement plus one frame of the end velocity,
so consecutive clips neither stall nor jump), heading change, length in frames, the frame
offset and local pose of the terminal's key event, and the local path of every frame. The
synthesiser only ever indexes these arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SynthesisError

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
        rows = np.asarray(library.local_path_rows, dtype=np.float64)
        self.local_paths: list[np.ndarray] = []
        advance = np.zeros((n, 3))
        length = np.zeros(n, dtype=np.int64)
        event = np.zeros(n, dtype=np.int64)
        event_pose = np.zeros((n, 3))
        mid_pose = np.zeros((n, 3))
        for i, clip in enumerate(clips):
            lp = rows[clip.offset:clip.offset + clip.length].copy()
            lp[:, 2] = np.unwrap(lp[:, 2])
            self.local_paths.append(lp)
            length[i] = clip.length
            if clip.length >= 2:
                vel = lp[-1] - lp[-2]
                h = lp[-1, 2]
                # one more frame at the end velocity (rotated by the end heading difference)
                advance[i] = lp[-1] + vel
                advance[i, 2] = h + vel[2]
            else:
                advance[i] = lp[-1]
            keys, frac = EVENT_KEYS.get(clip.terminal, ((), 0.5))
            off = None
            for k in keys:
                if k in clip.events:
                    off = int(clip.events[k])
                    break
            if off is None:
                off = int(round(frac * (clip.length - 1)))
            off = int(np.clip(off, 0, clip.length - 1))
            event[i] = off
            event_pose[i] = lp[off]
            mid_pose[i] = lp[(clip.length - 1) // 2]
        self.offset = np.cumsum(np.concatenate(([0], length[:-1])))
        self.path_rows = np.concatenate(self.local_paths)   # all local paths back to back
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

    def has(self, terminal: str) -> bool:
        return terminal in self.tables
