"""A simple, physically sensible ball path from the plan alone (used when ``scene.ball`` is
unavailable or fails): in the holder's hand at ~1 m in front of the root, bouncing during
dribble clips, a straight low arc from release to catch, and an arc to the rim on a shot,
then dropping through the net and bouncing."""

from __future__ import annotations

import math

import numpy as np

RIM = np.array([0.0, 0.0, 3.05])
HAND_HEIGHT = 1.0
HAND_FORWARD = 0.35
GRAVITY = 9.81


def _hand(player: dict, frames: np.ndarray) -> np.ndarray:
    path = np.asarray(player["root_path"], dtype=float)
    f = np.clip(frames, 0, len(path) - 1)
    h = np.radians(path[f, 2])
    out = np.empty((len(f), 3))
    out[:, 0] = path[f, 0] + HAND_FORWARD * np.cos(h)
    out[:, 1] = path[f, 1] + HAND_FORWARD * np.sin(h)
    out[:, 2] = HAND_HEIGHT
    return out


def _dribbling(player: dict, frame_count: int) -> np.ndarray:
    mask = np.zeros(frame_count, dtype=bool)
    for c in player["clips"]:
        if c["terminal"] == "dribble":
            mask[max(0, c["start_frame"]):min(frame_count, c["end_frame"] + 1)] = True
    return mask


def _arc(p0: np.ndarray, p1: np.ndarray, n: int, fps: float) -> np.ndarray:
    """Ballistic flight from p0 to p1 in n frames (n >= 1)."""
    t = np.arange(n + 1)[:, None] / fps
    total = max(n / fps, 1e-3)
    v = (p1 - p0) / total
    v[2] = (p1[2] - p0[2]) / total + 0.5 * GRAVITY * total
    pts = p0 + v * t
    pts[:, 2] = p0[2] + v[2] * t[:, 0] - 0.5 * GRAVITY * t[:, 0] ** 2
    return pts


def fallback_ball_path(plan: dict) -> np.ndarray:
    frame_count = int(plan["frame_count"])
    fps = float(plan.get("fps", 30.0))
    players = {p["id"]: p for p in plan["players"]}
    ball = np.zeros((frame_count, 3))
    events = sorted(plan.get("events", []), key=lambda e: e["frame"])
    holder = plan.get("ball_holder") or next(
        (e.get("from", e["player"]) for e in events if e["type"] in ("release", "shot")), None)
    if holder is None or holder not in players:
        ball[:] = [0.0, 1.5, 0.12]
        return ball
    t = 0
    releases = [e for e in events if e["type"] in ("release", "shot")]
    for e in releases + [None]:
        end = frame_count if e is None else min(int(e["frame"]), frame_count)
        if end > t and holder is not None:
            frames = np.arange(t, end)
            seg = _hand(players[holder], frames)
            dr = _dribbling(players[holder], frame_count)[frames]
            if dr.any():
                phase = (frames % 16) / 16.0
                bounce = np.abs(np.cos(np.pi * phase))   # 1 at the hand, 0 at the floor
                seg[dr, 2] = 0.12 + (HAND_HEIGHT - 0.12) * bounce[dr]
            ball[t:end] = seg
        if e is None:
            break
        t = end
        holder = e.get("from", e["player"]) if e.get("from", e["player"]) in players else holder
        if holder is None:
            continue
        p0 = _hand(players[holder], np.array([t]))[0]
        if e["type"] == "shot":
            n = max(8, int(round(0.9 * fps)))
            arc = _arc(p0, RIM + [0, 0, 0.05], n, fps)
            stop = min(frame_count, t + n + 1)
            ball[t:stop] = arc[:stop - t]
            t = stop
            # drop through the net and bounce under the basket
            k = 0
            while t < frame_count:
                tt = k / fps
                z = RIM[2] - 0.5 * GRAVITY * tt ** 2
                if z < 0.12:
                    z = 0.12 + abs(math.sin(tt * 6.0)) * 0.6 * math.exp(-tt)
                ball[t] = [0.0, 0.1, z]
                t += 1
                k += 1
            holder = None
            break
        catch = next((c for c in events if c["type"] == "catch" and c["frame"] > e["frame"]
                      and c["player"] == e.get("to")), None)
        if catch is None:
            holder = None
            continue
        tc = min(int(catch["frame"]), frame_count - 1)
        p1 = _hand(players[catch["player"]], np.array([tc]))[0]
        n = max(1, tc - t)
        arc = _arc(p0, p1, n, fps)
        ball[t:tc + 1] = arc[:tc + 1 - t]
        t = tc + 1
        holder = catch["player"]
    if holder is None and t < frame_count:
        ball[t:] = ball[t - 1] if t > 0 else [0, 1.5, 0.12]
    return ball
