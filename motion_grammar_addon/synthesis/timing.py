"""When a diagram element happens in a sampled scene, and the windows the step order leaves.

An event (pass release, catch, shot, screen, push) happens at its clip's event frame. A move
is timed by its *arrival*: the first frame within ``ARRIVAL_SLACK`` of the player's closest
approach to the move's end point (a player may wait before setting off, and a receiver may
wait at the end for the ball).

A move that stops short of its end has not arrived at all. Measured at its closest
approach, such a move looks "on time" exactly because it stops early: that is how a sampled
defender with a long drawn path met a pass deadline it could not run to, and the order
factor then saw nothing to blame on the passer, whose early pass set the deadline. So beside
the measured arrival there is an *expected* one: the distance the move still lacks (beyond
``SHORTFALL_SLACK``) added at the library's running pace. The order factor's energy and Q_I's
guided clip choice use the expected arrival; the violations table keeps the measured one
(what the plan shows).

Order links are the precedence pairs of the diagram between elements with disjoint owners
(the pairs the order factor scores); :func:`order_window` turns the other players' side of
those links into the frames at which one player's element should happen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ARRIVAL_SLACK = 0.25     # m: within this of the closest approach counts as arrived
SHORTFALL_SLACK = 0.5    # m: a move this close to its end point is not "short"
DEFAULT_PACE = 2.0       # m/s: without run or walk clips in the library
PACE_TERMINALS = ("run", "walk")


@dataclass(frozen=True)
class OrderLink:
    """One precedence pair as seen from one owner: ``element`` of this player and the
    ``other`` element of other players; ``after`` says this player's element is the later
    one (it should not start before ``other`` ends)."""

    element: int
    other: int
    after: bool


@dataclass(frozen=True)
class Span:
    """Frames of an element: measured ``lo``/``hi`` and expected ``lo_e``/``hi_e`` (a move
    that stops short arrives later than measured)."""

    lo: int
    hi: int
    lo_e: float
    hi_e: float


def locomotion_pace(features) -> float:
    """Median speed (m/s) of the library's run clips (else walk clips): the pace at which a
    player who stopped short would still cover the rest of a drawn path."""
    for terminal in PACE_TERMINALS:
        if features.has(terminal):
            table = features.table(terminal)
            speed = table.step / np.maximum(table.length, 1) * features.fps
            if speed.size and float(np.median(speed)) > 0.1:
                return float(np.median(speed))
    return DEFAULT_PACE


def order_links(problem) -> dict[int, list[OrderLink]]:
    """Per player index, the precedence links it owns one side of (disjoint owners only, as
    in :func:`~.plausibility.build_factors`)."""
    out: dict[int, list[OrderLink]] = {}
    for before, after in problem.precedence:
        owners_b = {p for p, _ in problem.element_owner.get(before, [])}
        owners_a = {p for p, _ in problem.element_owner.get(after, [])}
        if not owners_a or not owners_b or owners_a & owners_b:
            continue
        for p in owners_b:
            out.setdefault(p, []).append(OrderLink(before, after, after=False))
        for p in owners_a:
            out.setdefault(p, []).append(OrderLink(after, before, after=True))
    return out


def move_arrival(st, a: int, b: int, end_pt, pace: float, fps: float) -> tuple[int, float]:
    """(measured, expected) arrival frame of a move over frames [a, b] ending at ``end_pt``."""
    frames = np.arange(a, b + 1, 2)
    pos = st.inst.pose_at(frames)[:, :2]
    gap = np.hypot(pos[:, 0] - end_pt[0], pos[:, 1] - end_pt[1])
    closest = float(gap.min())
    arrival = int(frames[np.argmax(gap <= closest + ARRIVAL_SLACK)])
    return arrival, arrival + max(0.0, closest - SHORTFALL_SLACK) / pace * fps


def element_span(problem, players, el: int, pace: float, fps: float) -> Span | None:
    """When element ``el`` happens, over all its owners; None while an owner's string lacks
    the tokens that place it (or the owner is not instantiated yet)."""
    lo = hi = None
    lo_e = hi_e = None
    for p, where in problem.element_owner[el]:
        part = _owner_time(problem, players[p], el, where, pace, fps)
        if part is None:
            return None
        a, b, be = part
        lo = a if lo is None else min(lo, a)
        hi = b if hi is None else max(hi, b)
        lo_e = be if lo_e is None else min(lo_e, be)
        hi_e = be if hi_e is None else max(hi_e, be)
    if lo is None:
        return None
    return Span(lo, hi, lo_e, hi_e)


def _owner_time(problem, st, el: int, where: int, pace: float, fps: float
                ) -> tuple[int, int, float] | None:
    """(measured start, measured end, expected end) of element ``el`` in one owner's state,
    cached on the state (states are never changed; most jumps leave a player alone)."""
    key = ("span", el, where, pace)
    if key in st.memo:
        return st.memo[key]
    out = None
    if st.n == 0:
        pass                                   # a stand-in while players are bootstrapped
    elif where < 0:
        k = int(st.anchor_tok[-1 - where])
        if k >= 0:
            a = int(st.inst.event_frame[k])
            out = (a, a, float(a))
    elif st.anchors_ok(min(where + 1, st.anchor_tok.shape[0])):
        a, b = st.segment_frames(where)
        be = float(b)
        end_pt = problem.element_end.get(el)
        if end_pt is not None:
            b, be = move_arrival(st, a, b, end_pt, pace, fps)
        out = (b, b, be)
    st.memo[key] = out
    return out


def problem_pace(problem, features) -> float:
    """The compiled problem's pace (set by ``synthesize``), else the library's."""
    pace = getattr(problem, "pace", None)
    return float(pace) if pace else locomotion_pace(features)


def order_window(ctx, players, i: int, el: int) -> tuple[float, float] | None:
    """Frames at which player i's element ``el`` should happen by the step order, from the
    other players' side of its links (expected spans): after every element it must follow
    ends, before every element it must precede starts. None without such links; a bound
    without links is infinite."""
    problem = ctx.problem
    links = [lk for lk in problem.order_links.get(i, ()) if lk.element == el]
    if not links:
        return None
    pace = problem_pace(problem, ctx.features)
    fps = ctx.features.fps
    lo, hi = -math.inf, math.inf
    for lk in links:
        span = element_span(problem, players, lk.other, pace, fps)
        if span is None:
            continue
        if lk.after:
            lo = max(lo, span.hi_e)
        else:
            hi = min(hi, span.lo_e)
    if lo == -math.inf and hi == math.inf:
        return None
    return lo, hi
