"""Instantiation: a player's clip sequence placed in the court (thesis 3.2.1).

Clip k starts at scene frame ``start[k]`` (clips follow each other without overlap) at the
root placement ``place[k] = (x, y, heading)``; placements compose each clip's root advance
and heading change from the player's start circle and facing. The per-frame root path is the
clips' local paths rotated and moved to their placements, and so is the per-frame body
proxy (pelvis, chest, head in the floor plane) that the collision factor compares. All of it
is a handful of numpy operations over the clips, so a jump only re-instantiates the player
it changed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .features import LibraryFeatures


@dataclass
class Instance:
    """One player's instantiated clips. ``path`` is (frames, 3) [x, y, heading(rad)]."""

    clips: np.ndarray      # (n,) library indices
    start: np.ndarray      # (n+1,) scene frame of each clip's first frame; last = length
    place: np.ndarray      # (n+1, 3) placement at each clip start; last = end placement
    path: np.ndarray       # (start[-1], 3)
    event_frame: np.ndarray  # (n,) scene frame of each clip's key event
    event_pose: np.ndarray   # (n,3) world pose at the event
    mid_frame: np.ndarray    # (n,)
    mid_pose: np.ndarray     # (n,3)
    steer: np.ndarray | None = None   # (n,) heading offset of each placement (radians)
    rows: np.ndarray | None = None    # (frames,) row of features.path_rows of each frame
    _body: np.ndarray | None = field(default=None, repr=False, compare=False)
    _reach: float = field(default=0.0, repr=False, compare=False)
    _bounds: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def num_frames(self) -> int:
        return int(self.start[-1])

    def context(self, k: int) -> np.ndarray:
        """Placement of clip k before its own steering: what the clip choice at slot k may
        depend on (it is the same whichever clip is at k)."""
        p = self.place[k].copy()
        if self.steer is not None and k < self.steer.shape[0]:
            p[2] -= self.steer[k]
        return p

    def pose_at(self, frames: np.ndarray) -> np.ndarray:
        """World [x, y, heading] at scene frames (held at the last frame after the end)."""
        f = np.asarray(frames, dtype=np.int64)
        last = self.path.shape[0] - 1
        return self.path[np.minimum(np.maximum(f, 0), last)]

    def body(self, features: LibraryFeatures) -> np.ndarray:
        """World floor-plane body proxy ``(frames, P)`` (complex x + iy; see
        :func:`place_body`). Made on first use and kept: provisional instances (a proposal's
        intermediate states) never pay for it, and it is derived data, so the instance stays
        immutable in meaning."""
        if self._body is None:
            if self.rows is None:
                self._body = (self.path[:, 0] + 1j * self.path[:, 1])[:, None]
            else:
                self._body = place_body(features, self.path, self.rows, self.clips,
                                        np.diff(self.start), self.place)
                self._reach = float(np.abs(self._body - self._body[:, :1]).max())
        return self._body

    def reach(self, features: LibraryFeatures) -> float:
        """How far any proxy point gets from the root (metres): two players whose roots
        stay farther apart than their reaches plus a body radius cannot touch."""
        self.body(features)
        return self._reach

    def bounds(self) -> np.ndarray:
        """[xmin, ymin, xmax, ymax] of the root path (kept): a broad phase for the
        collision test, which skips pairs whose boxes lie farther apart than their bodies
        can reach."""
        if self._bounds is None:
            xy = self.path[:, :2]
            self._bounds = np.concatenate([xy.min(axis=0), xy.max(axis=0)])
        return self._bounds

    def body_at(self, features: LibraryFeatures, frames: np.ndarray) -> np.ndarray:
        """The body proxy ``(m, P)`` at scene frames, held at the last frame after the end
        like :meth:`pose_at`."""
        body = self.body(features)
        f = np.asarray(frames, dtype=np.int64)
        return body[np.minimum(np.maximum(f, 0), body.shape[0] - 1)]


def to_world(place: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Local poses (m,3) in frames ``place`` (m,3) -> world (m,3)."""
    c, s = np.cos(place[:, 2]), np.sin(place[:, 2])
    out = np.empty_like(local)
    out[:, 0] = place[:, 0] + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = place[:, 1] + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = place[:, 2] + local[:, 2]
    return out


def compose(start_pose: np.ndarray, advance: np.ndarray,
            steer: np.ndarray | None = None) -> np.ndarray:
    """Placements (n+1, 3) from a start pose and per-clip local advances (n, 3); ``steer``
    turns each clip's placement by that many radians (see :mod:`.steering`)."""
    n = advance.shape[0]
    place = np.empty((n + 1, 3))
    place[0] = start_pose
    turn = advance[:, 2] if steer is None else advance[:, 2] + steer
    heading = start_pose[2] + np.concatenate(([0.0], np.cumsum(turn)))
    if steer is not None:
        heading[:-1] += steer
    place[:, 2] = heading
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    dx = c * advance[:, 0] - s * advance[:, 1]
    dy = s * advance[:, 0] + c * advance[:, 1]
    place[1:, 0] = start_pose[0] + np.cumsum(dx)
    place[1:, 1] = start_pose[1] + np.cumsum(dy)
    return place


def instantiate(features: LibraryFeatures, clips: np.ndarray, start_pose: np.ndarray,
                with_path: bool = True, steer_plan=None) -> Instance:
    """Place ``clips`` one after another from ``start_pose`` = (x, y, heading), steered
    toward the diagram's targets when a :class:`~.steering.SteerPlan` is given."""
    clips = np.asarray(clips, dtype=np.int64)
    start_pose = np.asarray(start_pose, dtype=np.float64)
    steer = None
    if steer_plan is not None and clips.size:
        from .steering import steer_offsets
        steer = steer_offsets(steer_plan, start_pose, features.advance[clips],
                              features.event_pose[clips])
    place = compose(start_pose, features.advance[clips], steer)
    lengths = features.length[clips]
    start = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
    ev_frame = start[:-1] + features.event[clips]
    ev_pose = to_world(place[:-1], features.event_pose[clips])
    mid_frame = start[:-1] + (lengths - 1) // 2
    mid_pose = to_world(place[:-1], features.mid_pose[clips])
    if with_path and clips.size:
        rows = np.arange(start[-1]) + np.repeat(features.offset[clips] - start[:-1], lengths)
        frame_place = np.repeat(place[:-1], lengths, axis=0)
        path = to_world(frame_place, features.path_rows[rows])
    else:
        rows = None
        path = np.asarray(start_pose, dtype=np.float64)[None, :].copy()
    return Instance(clips=clips, start=start, place=place, path=path, event_frame=ev_frame,
                    event_pose=ev_pose, mid_frame=mid_frame, mid_pose=mid_pose, steer=steer,
                    rows=rows)


def place_body(features: LibraryFeatures, path: np.ndarray, rows: np.ndarray,
               clips: np.ndarray, lengths: np.ndarray, place: np.ndarray) -> np.ndarray:
    """World body proxy ``(frames, P)`` (complex x + iy) of a placed clip sequence: each
    frame's proxy (``features.body``, in the frame's heading frame) turned by the frame's
    root heading and moved to the root, as the render places the body on the root path.
    Near each seam the proxy also gets the share of the seam's jump that the scene's Stitch
    gives that frame (there the rendered torso blends the two clips' poses, up to 0.25 m
    from either; with this the proxy stays within about 0.08 m of the rendered joints)."""
    off = features.body[rows]
    n = lengths.shape[0]
    if n > 1 and off.shape[1] > 1:
        # jump[k]: the Stitch's jump at clip k's first frame (none before 0 or after n-1)
        jump = np.zeros((n + 1, off.shape[1]), dtype=np.complex128)
        jump[1:n] = features.body_first[clips[1:]] - features.body_extrap[clips[:-1]]
        share = features.seam_share[rows]
        off += share[:, :1] * np.repeat(jump[:-1], lengths, axis=0)
        off += share[:, 1:] * np.repeat(jump[1:], lengths, axis=0)
    # the frame's heading: its clip's placement turned by the local path's heading
    turn = np.repeat(np.exp(1j * place[:-1, 2]), lengths) * features.path_turn[rows]
    return path[:, :2].view(np.complex128) + turn[:, None] * off
