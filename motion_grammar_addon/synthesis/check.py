"""The scene checks measured on a finished plan alone (plan@1: clips, events, ball path).

What a user sees frame by frame, as opposed to what the sampler scored: every player has
motion on every frame (``motionless``: no clip at all; ``frozen``: frames no clip covers,
held as a still pose, longer than ``Tolerances.frozen_seconds``), and the ball is one
continuous path that obeys the passes (``ball_jump``: more than ``ball_step`` metres between
two frames; ``ball_floor``: its centre below its radius; ``pass_order``: a catch not strictly
after its release, or a release without its catch; ``ball_speed``: hand-to-hand distance over
flight time outside the tolerance band, a short handoff allowed up to ``handoff_seconds``;
``ball_hand``: the ball far from the passer at the release or from the receiver at the catch;
``ball_order``: a release or shot by a player who does not have the ball).

``check_plan`` reads nothing but the plan dict (no library, no sampler state), so the same
function decides ``feasible`` at the end of synthesis and checks any plan file in the tests
or on a render farm.
"""

from __future__ import annotations

import math

import numpy as np

from ..library.build import LIBRARY_FPS
from ..tactics.court import BALL_RADIUS
from .violations import Tolerances, Violation

FLOOR_SLACK = 0.005         # m: rounding in the plan file


def uncovered_runs(player: dict, frame_count: int) -> list[tuple[int, int]]:
    """Inclusive frame ranges of the scene no clip of ``player`` covers."""
    covered = np.zeros(frame_count, dtype=bool)
    for c in player.get("clips", []):
        a, b = max(0, int(c["start_frame"])), min(frame_count - 1, int(c["end_frame"]))
        if b >= a:
            covered[a:b + 1] = True
    runs, f = [], 0
    while f < frame_count:
        if covered[f]:
            f += 1
            continue
        g = f
        while g + 1 < frame_count and not covered[g + 1]:
            g += 1
        runs.append((f, g))
        f = g + 1
    return runs


def plan_fps(plan: dict) -> float:
    """The plan's frame rate (``fps``, required by plan@1; the library's when a hand-made
    plan leaves it out)."""
    return float(plan.get("fps", LIBRARY_FPS))


def _player_checks(plan: dict, tol: Tolerances) -> list[Violation]:
    out = []
    frame_count = int(plan["frame_count"])
    fps = plan_fps(plan)
    limit = int(round(tol.frozen_seconds * fps))
    for p in plan.get("players", []):
        if not p.get("clips"):
            out.append(Violation("motionless", p["id"], None, 0, frame_count / fps, 0.0, "s",
                                 "the player has no clips: it would stand still all play"))
            continue
        for a, b in uncovered_runs(p, frame_count):
            if b - a + 1 > limit:
                where = "after its last clip" if b == frame_count - 1 else "between clips"
                out.append(Violation("frozen", p["id"], None, a, (b - a + 1) / fps,
                                     tol.frozen_seconds, "s",
                                     f"frames {a}-{b} hold a still pose ({where})"))
    return out


def pass_pairs(events: list[dict]) -> list[tuple[dict, dict | None]]:
    """Each release with the catch of the same pass element (None when there is none)."""
    catches = {}
    for e in events:
        if e.get("type") == "catch":
            catches.setdefault((e.get("element"), e.get("from"), e.get("to")), e)
    return [(e, catches.get((e.get("element"), e.get("from"), e.get("to"))))
            for e in events if e.get("type") == "release"]


def flight_window(distance: float, fps: float, tol: Tolerances,
                  margin: float = 0.0) -> tuple[float, float]:
    """Frames a pass over ``distance`` metres may fly: the tolerance band of ball speeds, at
    least ``min_flight_frames`` (a handoff moves hand to hand over several frames) and, for
    a short pass, up to ``handoff_seconds`` (a ball carried across, not hovering). With a
    ``margin``, the window every distance within it allows (the sampler's estimate)."""
    lo = max(float(tol.min_flight_frames), (distance + margin) / tol.ball_speed_max * fps)
    hi = max(max(0.0, distance - margin) / tol.ball_speed_min * fps, tol.handoff_seconds * fps)
    return lo, hi


FRAME_EPS = 1e-6   # frames: float slack of the window test


def flight_error(distance: float, frames: int, fps: float, tol: Tolerances) -> float:
    """Frames by which a pass over ``distance`` metres (hand to hand, the plan's ball rows at
    release and catch) flying ``frames`` frames misses its window, 0 inside it: the one test
    of a pass's speed, the sampler's pass factor and :func:`check_plan` alike."""
    lo, hi = flight_window(distance, fps, tol)
    if lo - FRAME_EPS <= frames <= hi + FRAME_EPS:
        return 0.0
    return max(lo - frames, frames - hi)


def _holder_checks(plan: dict) -> list[Violation]:
    """Passes chain: whoever releases or shoots has the ball (the holder at the start, the
    receiver of the last catch, anyone after a shot: a loose ball is picked up)."""
    out = []
    holder = plan.get("ball_holder")
    for e in sorted(plan.get("events", []), key=lambda e: (int(e["frame"]),
                                                           e.get("type") != "catch")):
        kind = e.get("type")
        who = e.get("from", e.get("player"))
        if kind in ("release", "shot"):
            if holder is not None and who != holder:
                out.append(Violation("ball_order", str(who), e.get("element"), int(e["frame"]),
                                     0.0, 1.0, "holder",
                                     f"{kind} by {who} while {holder} has the ball"))
            holder = None if kind == "shot" else who
        elif kind == "catch":
            holder = e.get("to", e.get("player"))
    return out


def _ball_checks(plan: dict, tol: Tolerances) -> list[Violation]:
    out = []
    frame_count = int(plan["frame_count"])
    fps = plan_fps(plan)
    ball = np.asarray(plan.get("ball") or np.zeros((0, 3)), dtype=float)
    if ball.shape != (frame_count, 3) or not np.all(np.isfinite(ball)):
        return [Violation("ball_missing", "ball", None, None, float(len(ball)), frame_count,
                          "frames", "the plan needs one finite [x, y, z] per frame")]
    if frame_count > 1:
        step = np.linalg.norm(np.diff(ball, axis=0), axis=1)
        worst = int(np.argmax(step))
        if step[worst] > tol.ball_step:
            n = int((step > tol.ball_step).sum())
            out.append(Violation("ball_jump", "ball", None, worst + 1, float(step[worst]),
                                 tol.ball_step, "m", f"{n} frame step(s) over the limit"))
    low = int(np.argmin(ball[:, 2]))
    if ball[low, 2] < BALL_RADIUS - FLOOR_SLACK:
        out.append(Violation("ball_floor", "ball", None, low, float(ball[low, 2]), BALL_RADIUS,
                             "m", "ball centre below its radius: inside the floor"))
    out += _holder_checks(plan)
    roots = {p["id"]: np.asarray(p["root_path"], dtype=float) for p in plan.get("players", [])
             if p.get("root_path")}
    for rel, catch in pass_pairs(plan.get("events", [])):
        el, passer, receiver = rel.get("element"), rel.get("from"), rel.get("to")
        r = int(rel["frame"])
        if catch is None:
            out.append(Violation("pass_order", str(receiver), el, r, 0.0, 1.0, "catches",
                                 f"release by {passer} at {r} has no catch"))
            continue
        c = int(catch["frame"])
        if c <= r or not (0 <= r < frame_count and 0 <= c < frame_count):
            out.append(Violation("pass_order", str(receiver), el, c, float(c - r), 1.0, "frames",
                                 f"catch {c} is not after the release {r} (or off the scene)"))
            continue
        d = float(np.linalg.norm(ball[c] - ball[r]))
        lo, hi = flight_window(d, fps, tol)
        speed = d / ((c - r) / fps)
        if flight_error(d, c - r, fps, tol) > 0.0:
            out.append(Violation("ball_speed", str(receiver), el, c, speed,
                                 tol.ball_speed_max if c - r < lo else tol.ball_speed_min,
                                 "m/s", f"release {r} -> catch {c}: {d:.2f} m in {c - r} "
                                 f"frames (window {math.ceil(lo - FRAME_EPS)}-{math.floor(hi + FRAME_EPS)})"))
        for who, f, what in ((passer, r, "release"), (receiver, c, "catch")):
            if who in roots and 0 <= f < len(roots[who]):
                gap = float(np.hypot(*(ball[f, :2] - roots[who][f, :2])))
                if gap > tol.ball_reach:
                    out.append(Violation("ball_hand", str(who), el, f, gap, tol.ball_reach, "m",
                                         f"ball away from the player at the {what}"))
    return out


def check_plan(plan: dict, tolerances: Tolerances | dict | None = None) -> list[dict]:
    """Scene violations of a finished plan (rows like the violations table), [] when clean.
    Tolerances default to the plan's own ``tolerances``."""
    tol = tolerances if isinstance(tolerances, Tolerances) else Tolerances.from_dict(
        tolerances if isinstance(tolerances, dict) else plan.get("tolerances") or {})
    return [v.to_json() for v in _player_checks(plan, tol) + _ball_checks(plan, tol)]
