"""The two random walks of section 3.4: Q_I (swap one clip) and Q_S (regrow a subtree).

Q_I picks a player and one of its clips with probability proportional to the error the clip
causes (its blame in -log P(Y)), then draws a new clip of the same terminal from a mixture of
the uniform distribution and a *guided* one that scores every candidate, vectorised, on where
it would leave the player (along the drawn path, toward the receiver, near the opponent).
The guided scores depend only on what precedes the clip and on the other players, which the
jump does not change, so the reverse proposal uses the same distribution and the Hastings
ratio is exact: q(old)/q(new) times the ratio of the clip-selection probabilities before and
after the jump.

Q_S picks a player (∝ its error) and a nonterminal node by the node errors of eq. 3.10, and
regrows it with the grammar's derivation model, which reports log q forward and reverse.
"""

from __future__ import annotations

import math

import numpy as np

from .check import flight_window
from .geometry import polyline_point, polyline_project, wrap
from .problem import RIM_XY
from .timing import ARRIVAL_SLACK, SHORTFALL_SLACK, order_window, problem_pace

UNIFORM_SHARE = 0.3     # Q_I mixture weight of the uniform clip choice
GUIDE_TEMPERATURE = 1.0


def _world(place: np.ndarray, local: np.ndarray) -> np.ndarray:
    c, s = math.cos(place[2]), math.sin(place[2])
    out = np.empty_like(local)
    out[:, 0] = place[0] + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = place[1] + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = place[2] + local[:, 2]
    return out


def segment_of(anchor_tok: np.ndarray, k: int) -> tuple[int, bool]:
    """(segment index of token k, whether token k is that segment's anchor)."""
    for j, t in enumerate(anchor_tok):
        if t < 0:
            return j, False
        if t >= k:
            return j, bool(t == k)
    return int(anchor_tok.shape[0]), False


def _timing_window(ctx, players, spec, anchor) -> tuple[float, float] | None:
    """Frames at which this player's anchor event should happen, from its partner's event
    (pass release -> catch with the ball's flight time; screen -> push at once)."""
    tol = ctx.tol
    fps = ctx.features.fps
    if anchor.kind not in ("pass", "catch", "push", "screen") or anchor.partner is None:
        return None
    o = ctx.problem.player_index(anchor.partner)
    os_ = players[o]
    ok = next((int(os_.anchor_tok[m]) for m, a in enumerate(ctx.problem.players[o].anchors)
               if a.element == anchor.element), -1)
    if ok < 0 or os_.n == 0:
        return None
    t = float(os_.inst.event_frame[ok])
    if anchor.kind in ("push", "screen"):
        return t - 2, t + 2
    here = spec.segments[min(len(spec.segments) - 1,
                             next(j for j, a in enumerate(spec.anchors) if a is anchor))].end_point
    d = float(np.hypot(*(os_.inst.event_pose[ok, :2] - here)))
    lo, hi = flight_window(d, fps, tol, margin=0.5)    # roots: the hands are not known yet
    lo, hi = lo + 2, hi - 2
    if hi < lo:
        lo = hi = 0.5 * (lo + hi)
    return (t + lo, t + hi) if anchor.kind == "catch" else (t - hi, t - lo)


def _timing_cost(window, predicted: np.ndarray) -> np.ndarray | float:
    if window is None:
        return 0.0
    lo, hi = window
    return np.maximum(np.maximum(lo - predicted, predicted - hi), 0.0) / 6.0


def guided_costs(ctx, players, i: int, k: int, terminal: str, place: np.ndarray,
                 frame: int) -> np.ndarray:
    """Cost of each clip of ``terminal`` at slot k of player i (placement ``place`` at scene
    frame ``frame``); lower is better. Reads only the player's state before slot k and the
    other players."""
    feats = ctx.features
    table = feats.table(terminal)
    spec = ctx.problem.players[i]
    st = players[i]
    end = _world(place, table.advance)
    j, is_anchor = segment_of(st.anchor_tok, k)
    seg = spec.segments[min(j, len(spec.segments) - 1)]
    timing = 0.0
    if j < len(spec.anchors) and st.n:
        anchor = spec.anchors[j]
        windows = (_timing_window(ctx, players, spec, anchor),
                   order_window(ctx, players, i, anchor.element))
        tok = int(st.anchor_tok[j])
        if is_anchor:
            predicted = frame + table.event
        elif tok >= 0:
            # the anchor's event moves with this clip's length (the clips between stay)
            predicted = (float(st.inst.event_frame[tok]) - float(feats.length[st.clips[k]])
                         + table.length)
        else:
            windows = ()
        for window in windows:
            timing = timing + _timing_cost(window, predicted)
    if not is_anchor and seg.path is not None:
        timing = timing + _arrival_cost(ctx, players, i, seg, place, frame, table, end)
    if not is_anchor:
        timing = timing + _crowding_cost(ctx, players, i, place, frame, table, end)
    return _spatial_costs(ctx, players, i, k, terminal, place, frame, table, spec, st, end,
                          j, is_anchor, seg) + timing


CROWD_DISTANCE = 0.5    # m between roots below which a move clip ends too near another player
CROWD_SCALE = 0.15      # m of crowding per unit of cost


def _crowding_cost(ctx, players, i: int, place: np.ndarray, frame: int, table,
                   end: np.ndarray) -> np.ndarray | float:
    """Moves (not event clips: a screen means contact) that leave the player inside another
    player's body at the clip's middle or end are drawn less often: the collision factor
    blames the clips that overlap, but the clip drawn in their place knew nothing of the
    others (horns seed 2: after the screen and push clips, which end in contact as captured,
    the roller's and the defender's next clips kept overlapping for 16 frames)."""
    feats = ctx.features
    mid = _world(place, table.mid_pose)
    here = place[:2]
    reach = float(np.hypot(*(end[:, :2] - here).T).max()) + CROWD_DISTANCE
    cost = 0.0
    for o, other in enumerate(players):
        if o == i or other.n == 0:
            continue
        box = other.inst.bounds()
        if (here[0] < box[0] - reach or here[0] > box[2] + reach
                or here[1] < box[1] - reach or here[1] > box[3] + reach):
            continue
        for pose, frames in ((end, frame + table.length), (mid, frame + (table.length - 1) // 2)):
            at = other.inst.pose_at(frames)
            d = np.hypot(pose[:, 0] - at[:, 0], pose[:, 1] - at[:, 1])
            cost = cost + np.maximum(CROWD_DISTANCE - d, 0.0) / CROWD_SCALE
    return cost


def _arrival_cost(ctx, players, i: int, seg, place: np.ndarray, frame: int, table,
                  end: np.ndarray) -> np.ndarray | float:
    """Pace on a drawn path whose moves the step order times: each candidate's predicted
    arrival at the move's end (after the clip, the rest of the path at the library's
    running pace, as :mod:`.timing` expects it) against the frames the other players'
    elements leave. Late favours faster clips, early slower ones."""
    problem = ctx.problem
    if not problem.order_links.get(i):
        return 0.0
    cost = 0.0
    s0 = None
    s_end = None
    pace = problem_pace(problem, ctx.features)
    fps = ctx.features.fps
    for el in seg.elements:
        s_el = seg.element_arc.get(el)
        if s_el is None:
            continue
        window = order_window(ctx, players, i, el)
        if window is None:
            continue
        if s0 is None:
            _, s = polyline_project(np.vstack([place[None, :2], end[:, :2]]), seg.path, seg.cum)
            s0, s_end = float(s[0]), s[1:]
        if s0 >= s_el - ARRIVAL_SLACK:
            continue                       # already there: earlier clips decided the arrival
        short = np.maximum(s_el - s_end - SHORTFALL_SLACK, 0.0)
        cost = cost + _timing_cost(window, frame + table.length + short / pace * fps)
    return cost


def _spatial_costs(ctx, players, i, k, terminal, place, frame, table, spec, st, end, j,
                   is_anchor, seg) -> np.ndarray:
    if is_anchor:
        anchor = spec.anchors[j]
        ev = _world(place, table.event_pose)
        ev_frame = frame + table.event
        kind = anchor.kind
        if kind == "pass":
            r = ctx.problem.player_index(anchor.partner)
            rs = players[r]
            rk = next((int(rs.anchor_tok[m]) for m, a in enumerate(ctx.problem.players[r].anchors)
                       if a.element == anchor.element), -1)
            target = rs.inst.event_pose[rk, :2] if rk >= 0 else rs.inst.pose_at(ev_frame)[:, :2]
            ang = np.abs(wrap(np.arctan2(target[..., 1] - ev[:, 1], target[..., 0] - ev[:, 0])
                              - ev[:, 2]))
            drift = np.hypot(ev[:, 0] - seg.end_point[0], ev[:, 1] - seg.end_point[1])
            return ang / 0.35 + drift / 1.0
        if kind in ("catch", "screen", "feint"):
            ref = seg.end_point
            cost = np.hypot(ev[:, 0] - ref[0], ev[:, 1] - ref[1]) / 0.4
            if kind == "catch":   # leave the catch facing the next pass or shot
                cost = cost + 0.7 * _facing_cost(ctx, players, spec, j + 1, end,
                                                 frame + table.length)
            return cost + 0.7 * _next_path_cost(spec, j + 1, end)
        if kind == "shot":
            d = np.hypot(ev[:, 0] - RIM_XY[0], ev[:, 1] - RIM_XY[1])
            tol = ctx.tol
            err = np.maximum(d - tol.layup_max + 0.3, 0) if terminal == "layup" else \
                np.maximum(tol.shoot_min + 0.3 - d, 0)
            ang = np.abs(wrap(np.arctan2(RIM_XY[1] - ev[:, 1], RIM_XY[0] - ev[:, 0]) - ev[:, 2]))
            return err / 0.3 + ang / 0.35
        if kind == "push":
            s = ctx.problem.player_index(anchor.partner)
            sp = players[s].inst.pose_at(ev_frame)[:, :2]
            return np.hypot(ev[:, 0] - sp[:, 0], ev[:, 1] - sp[:, 1]) / 0.5
        return np.zeros(table.size)
    face = _facing_cost(ctx, players, spec, j, end, frame + table.length)
    if seg.path is not None:
        _, s0 = polyline_project(place[None, :2], seg.path, seg.cum)
        target, tangent = polyline_point(seg.path, seg.cum, s0[0] + table.step)
        pos_err = np.hypot(end[:, 0] - target[:, 0], end[:, 1] - target[:, 1])
        remaining = seg.cum[-1] - s0[0]
        w_tan = 1.2 if remaining > 1.5 else 3.0
        return pos_err / 0.35 + np.abs(wrap(end[:, 2] - tangent)) / w_tan + 0.5 * face
    if spec.team == "offense":
        return np.hypot(end[:, 0] - seg.stay[0], end[:, 1] - seg.stay[1]) / 0.5 + face
    if spec.marks is not None:
        o = ctx.problem.player_index(spec.marks)
        opp = players[o].inst.pose_at(frame + table.length)[:, :2]
        to_rim = RIM_XY - opp
        unit = to_rim / np.maximum(np.hypot(to_rim[:, 0], to_rim[:, 1]), 1e-6)[:, None]
        target = opp + 1.1 * unit
        face = np.arctan2(opp[:, 1] - end[:, 1], opp[:, 0] - end[:, 0])
        return (np.hypot(end[:, 0] - target[:, 0], end[:, 1] - target[:, 1]) / 0.6
                + np.abs(wrap(end[:, 2] - face)) / 1.5)
    return np.zeros(table.size)


NEXT_PATH_LOOKAHEAD = 1.0   # m along the next drawn path that an anchor clip should face


def _next_path_cost(spec, j: int, end: np.ndarray) -> np.ndarray | float:
    """After a screen, catch or feint, leave the player facing along the path drawn next (a
    roll after a screen, a cut after a catch): the moves after it may turn a clip by at most
    the steering limit, so a screen that ends facing away from the roll sends the roller
    round a loop of several metres (horns, seeds 2 and 3: the roll ended 1.4-2.5 m short)."""
    if j >= len(spec.segments) or spec.segments[j].path is None:
        return 0.0
    seg = spec.segments[j]
    ahead, _ = polyline_point(seg.path, seg.cum, np.array([min(NEXT_PATH_LOOKAHEAD,
                                                               float(seg.cum[-1]))]))
    want = np.arctan2(ahead[0, 1] - end[:, 1], ahead[0, 0] - end[:, 0])
    return np.abs(wrap(end[:, 2] - want)) / 0.8


def _facing_cost(ctx, players, spec, j: int, end: np.ndarray, frames) -> np.ndarray | float:
    """Before a pass or a shot, leave the player facing the receiver or the rim."""
    if j >= len(spec.anchors):
        return 0.0
    anchor = spec.anchors[j]
    if anchor.kind == "pass":
        r = ctx.problem.player_index(anchor.partner)
        target = players[r].inst.pose_at(frames)[:, :2]
    elif anchor.kind == "shot":
        target = np.broadcast_to(RIM_XY, (end.shape[0], 2))
    else:
        return 0.0
    want = np.arctan2(target[:, 1] - end[:, 1], target[:, 0] - end[:, 0])
    return np.abs(wrap(end[:, 2] - want)) / 0.8


def clip_distribution(ctx, players, i: int, k: int, terminal: str, place: np.ndarray,
                      frame: int) -> np.ndarray:
    """Q_I's mixture over the clips of ``terminal`` at slot k (rows of its table)."""
    cost = guided_costs(ctx, players, i, k, terminal, place, frame)
    n = cost.shape[0]
    z = -(cost - cost.min()) / GUIDE_TEMPERATURE
    g = np.exp(z)
    g /= g.sum()
    return UNIFORM_SHARE / n + (1.0 - UNIFORM_SHARE) * g


def sample_index(rng, probs: np.ndarray) -> int:
    c = np.cumsum(probs)
    return int(min(np.searchsorted(c, rng.random() * c[-1], side="right"), probs.shape[0] - 1))


def selection_probs(blame: list[np.ndarray], eps: float = 0.05
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """P(player) ∝ its total error and P(clip | player) ∝ the clip's error (plus eps)."""
    per_clip = [b + eps for b in blame]
    totals = np.array([p.sum() for p in per_clip])
    return totals / totals.sum(), [p / p.sum() for p in per_clip]
