"""Plausibility -log P(Z) as a list of weighted factors (thesis eqs. 3.6-3.7).

Every term is a separate :class:`Factor`: it names the players whose instantiation it reads
(so a jump re-evaluates only the factors of the players it changed), returns its energy
(nats), where it puts the blame (per clip, for the error-driven proposals Q_I and Q_S) and its
violations. Chapter 5's text terms plug in as more factors beside these.

Each rule's energy is ``raw / c + barrier * max(0, raw - tolerance) / c``: the thesis's
``f_k / c_k`` plus a barrier beyond the documented tolerance, which is what "feasible" means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from .features import LibraryFeatures
from .geometry import polyline_project, segment_distance, wrap
from .check import flight_error, flight_window
from .plan import event_ball
from .problem import RIM_XY, Problem
from .state import PlayerState
from .timing import element_span, problem_pace
from .violations import Tolerances, Violation
from .weights import Weights

Blame = tuple[int, int, int, float]   # (player, first clip, end clip, amount spread evenly)


@dataclass
class Term:
    energy: float
    blame: list[Blame] = field(default_factory=list)
    violations: int = 0
    table: list[Violation] | None = None


@dataclass
class Context:
    """What factors read besides the players' states."""

    problem: Problem
    features: LibraryFeatures
    weights: Weights
    tol: Tolerances


class Factor(Protocol):
    name: str
    players: tuple[int, ...]

    def evaluate(self, ctx: Context, players: Sequence[PlayerState], report: bool = False
                 ) -> Term: ...


def rule(raw: float, c: float, tol: float, barrier: float) -> float:
    return raw / c + barrier * max(0.0, raw - tol) / c


class _Reporter:
    """Collects violations only when a report is asked for (the hot loop just counts)."""

    def __init__(self, report: bool) -> None:
        self.count = 0
        self.table: list[Violation] | None = [] if report else None

    def check(self, bad: bool, make) -> None:
        if bad:
            self.count += 1
            if self.table is not None:
                self.table.append(make())


# ------------------------------------------------------------------------------ per player
@dataclass
class SegmentFactor:
    """Path following (move/screen/feint paths) or staying put where no path is drawn."""

    player: int
    segment: int
    name: str = "segment"

    @property
    def players(self) -> tuple[int, ...]:
        return (self.player,)

    def evaluate(self, ctx, players, report=False) -> Term:
        st = players[self.player]
        spec = ctx.problem.players[self.player]
        seg = spec.segments[self.segment]
        if not st.anchors_ok(min(self.segment + 1, st.anchor_tok.shape[0])):
            return Term(0.0)
        if seg.path is None and spec.team == "defense":
            return Term(0.0)
        a, b = st.segment_frames(self.segment)
        lo, hi = st.segment_tokens(self.segment)
        if (self.segment < len(spec.anchors) and spec.anchors[self.segment].kind == "feint"):
            # a feint happens along its path: the path must be done when the feint clip ends
            b = int(st.inst.start[st.anchor_tok[self.segment] + 1]) - 1
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        frames = np.arange(a, b + 1, 3)
        pos = st.inst.pose_at(frames)[:, :2]
        el = seg.elements[-1] if seg.elements else None
        if seg.path is not None:
            if self.segment >= st.anchor_tok.shape[0]:
                # a last path with no event after it: the player must get there (closest
                # approach), and may go on acting afterwards
                gaps = np.hypot(pos[:, 0] - seg.path[-1][0], pos[:, 1] - seg.path[-1][1])
                reach = int(np.argmin(gaps))
                end = float(gaps[reach])
                b = int(frames[reach])
                pos = pos[:reach + 1]
                # blame the clips that lead there, not those that come after
                hi = min(hi, int(np.searchsorted(st.inst.start, b, side="right")) + 1)
                hi = max(hi, lo + 1) if st.n > lo else hi
            else:
                end = float(np.hypot(*(st.inst.pose_at([b])[0, :2] - seg.path[-1])))
            dist, _ = polyline_project(pos, seg.path, seg.cum)
            dev = float(dist.mean()) if dist.size else 0.0
            energy = (rule(end, w.c_pos, tol.path_end, w.barrier)
                      + rule(dev, w.c_path, tol.path_deviation, w.barrier))
            # moves drawn one after another are one segment: the end of each earlier one
            # must be reached too (its closest approach), or the player cuts the corner
            for mid in seg.elements[:-1]:
                point = ctx.problem.element_end.get(mid)
                if point is None or not pos.shape[0]:
                    continue
                miss = float(np.hypot(pos[:, 0] - point[0], pos[:, 1] - point[1]).min())
                energy += rule(miss, w.c_pos, tol.path_end, w.barrier)
                rep.check(miss > tol.path_end, lambda mid=mid, miss=miss: Violation(
                    "path_end", spec.id, mid, None, miss, tol.path_end, "m",
                    "closest approach to where this drawn path ends (the next one goes on)"))
            rep.check(end > tol.path_end, lambda: Violation(
                "path_end", spec.id, el, b, end, tol.path_end, "m",
                "root where the drawn path ends"))
            rep.check(dev > tol.path_deviation, lambda: Violation(
                "path_deviation", spec.id, el, None, dev, tol.path_deviation, "m",
                "mean distance to the drawn path"))
        else:
            # the anchor clip's own travel (a layup's drive) is not "moving away"
            spot = seg.stay
            if self.segment < st.anchor_tok.shape[0]:
                b = max(a, min(b, int(st.inst.start[st.anchor_tok[self.segment]])))
            elif self.segment > 0:
                # after the last event the player stays near where its clip left it
                # (a shooter where the layup landed, a passer where the pass ended)
                a = min(b, int(st.inst.start[st.anchor_tok[self.segment - 1] + 1]))
                spot = st.inst.pose_at([a])[0, :2]
            pos = st.inst.pose_at(np.arange(a, b + 1, 3))[:, :2]
            d = float(np.hypot(pos[:, 0] - spot[0], pos[:, 1] - spot[1]).max())
            energy = (max(0.0, d - 0.5) / w.c_pos
                      + w.barrier * max(0.0, d - tol.stay) / w.c_pos)
            rep.check(d > tol.stay, lambda: Violation(
                "stay", spec.id, el, None, d, tol.stay, "m",
                "no path drawn: the player should stay near this point"))
        blame = [(self.player, lo, hi, energy)] if hi > lo else []
        if hi > lo:
            blame.append((self.player, hi - 1, hi, 0.5 * energy))
        if seg.path is not None and lo > 0:
            # the event clip before a drawn path sets the heading the path starts with (a
            # screen that leaves the roller facing away from the roll)
            blame.append((self.player, lo - 1, lo, 0.3 * energy))
        return Term(energy, blame, rep.count, rep.table)


@dataclass
class ShotFactor:
    """layup: f_dir(rim), f_dist(rim, <= 2.5 m); shoot: f_dir(rim), f_dist(rim, > 1.5 m)."""

    player: int
    anchor: int
    element: int
    name: str = "shot"

    @property
    def players(self):
        return (self.player,)

    def evaluate(self, ctx, players, report=False) -> Term:
        st = players[self.player]
        k = int(st.anchor_tok[self.anchor])
        if k < 0:
            return Term(0.0)
        spec = ctx.problem.players[self.player]
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        pose = st.inst.event_pose[k]
        frame = int(st.inst.event_frame[k])
        d = float(np.hypot(pose[0] - RIM_XY[0], pose[1] - RIM_XY[1]))
        ang = abs(float(wrap(math.atan2(RIM_XY[1] - pose[1], RIM_XY[0] - pose[0]) - pose[2])))
        terminal = st.tokens[k]
        err = max(0.0, d - tol.layup_max) if terminal == "layup" else max(0.0, tol.shoot_min - d)
        energy = (rule(err, w.c_dist, tol.shot_slack, w.barrier)
                  + rule(ang, w.c_dir, math.radians(tol.shot_facing_deg), w.barrier))
        rep.check(err > tol.shot_slack, lambda: Violation(
            "shot_distance", spec.id, self.element, frame, d,
            tol.layup_max + tol.shot_slack if terminal == "layup" else tol.shoot_min - tol.shot_slack,
            "m", f"{terminal} release distance to the rim"))
        rep.check(ang > math.radians(tol.shot_facing_deg), lambda: Violation(
            "shot_facing", spec.id, self.element, frame, math.degrees(ang),
            tol.shot_facing_deg, "deg", "shooter heading vs direction to the rim"))
        return Term(energy, [(self.player, 0, k + 1, energy), (self.player, k, k + 1, energy)],
                    rep.count, rep.table)


@dataclass
class SmoothFactor:
    """g_smooth: the library's transition cost between consecutive clips (Lee et al. 2002)."""

    player: int
    name: str = "smooth"

    @property
    def players(self):
        return (self.player,)

    def evaluate(self, ctx, players, report=False) -> Term:
        c = players[self.player].clips
        if c.size < 2:
            return Term(0.0)
        costs = ctx.features.transition[c[:-1], c[1:]]
        energy = float(costs.sum()) / ctx.weights.w_smooth
        blame = [(self.player, k, k + 2, float(v) / ctx.weights.w_smooth)
                 for k, v in enumerate(costs) if v > 1.5]
        return Term(energy, blame)


@dataclass
class EffortFactor:
    """g_effort: metres travelled (the optional secondary goal of eq. 3.7)."""

    player: int
    name: str = "effort"

    @property
    def players(self):
        return (self.player,)

    def evaluate(self, ctx, players, report=False) -> Term:
        if not math.isfinite(ctx.weights.w_effort):
            return Term(0.0)
        place = players[self.player].inst.place
        metres = float(np.hypot(*np.diff(place[:, :2], axis=0).T).sum())
        return Term(metres / ctx.weights.w_effort)


@dataclass
class StructureFactor:
    """g_user (eq. 3.8) and actions the diagram does not ask for (an extra pass or shot)."""

    player: int
    name: str = "structure"

    @property
    def players(self):
        return (self.player,)

    def evaluate(self, ctx, players, report=False) -> Term:
        st = players[self.player]
        spec = ctx.problem.players[self.player]
        w, rep = ctx.weights, _Reporter(report)
        missing = int(np.sum(st.anchor_tok < 0))
        energy = st.g_user / w.w_user + st.extra.size / w.c_extra + 25.0 * missing
        for t in st.extra:
            rep.check(True, lambda t=t: Violation(
                "extra_action", spec.id, None, int(st.inst.event_frame[t]), 1, 0, "count",
                f"'{st.tokens[t]}' that no diagram element asks for"))
        rep.check(missing > 0, lambda: Violation(
            "missing_action", spec.id, None, None, missing, 0, "count",
            "diagram actions without a matching token"))
        blame = [(self.player, int(t), int(t) + 1, 1.0 / w.c_extra) for t in st.extra]
        return Term(energy, blame, rep.count, rep.table)


# ------------------------------------------------------------------------------ pairs
@dataclass
class PassFactor:
    """pass: f_dir(receiver) at release, f_synch(receiver, catch, flight time)."""

    link: object
    name: str = "pass"

    @property
    def players(self):
        return (self.link.passer, self.link.receiver)

    def evaluate(self, ctx, players, report=False) -> Term:
        L = self.link
        sp, sr = players[L.passer], players[L.receiver]
        kp, kr = int(sp.anchor_tok[L.passer_anchor]), int(sr.anchor_tok[L.receiver_anchor])
        if kp < 0 or kr < 0:
            return Term(0.0)
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        fps = ctx.features.fps
        tr, tc = int(sp.inst.event_frame[kp]), int(sr.inst.event_frame[kr])
        pr, pc = sp.inst.event_pose[kp], sr.inst.event_pose[kr]
        d = float(np.hypot(pc[0] - pr[0], pc[1] - pr[1]))
        # the ball flies hand to hand: the distance between the plan's ball rows at the
        # release and the catch, tested as synthesis.check tests the finished plan
        ball_d = float(np.linalg.norm(event_ball(ctx.features, sr, kr)
                                      - event_ball(ctx.features, sp, kp)))
        lo, hi = flight_window(ball_d, fps, tol)
        dt = tc - tr
        err = flight_error(ball_d, dt, fps, tol)
        ang = abs(float(wrap(math.atan2(pc[1] - pr[1], pc[0] - pr[0]) - pr[2])))
        e_s = rule(err, w.c_synch, 0.0, w.barrier)
        e_d = rule(ang, w.c_dir, math.radians(tol.pass_facing_deg), w.barrier)
        pid = ctx.problem.players[L.passer].id
        rid = ctx.problem.players[L.receiver].id
        rep.check(err > 0.0, lambda: Violation(
            "pass_timing", rid, L.element, tc, dt,
            (lo + hi) / 2, "frames",
            f"release {tr} -> catch {tc}; flight window {lo:.0f}-{hi:.0f} frames for {d:.1f} m"))
        rep.check(ang > math.radians(tol.pass_facing_deg), lambda: Violation(
            "pass_facing", pid, L.element, tr, math.degrees(ang), tol.pass_facing_deg, "deg",
            "passer heading vs direction to the receiver"))
        blame = [(L.passer, 0, kp + 1, 0.5 * e_s), (L.receiver, 0, kr + 1, 0.5 * e_s),
                 (L.passer, kp, kp + 1, e_d + 0.3 * e_s), (L.receiver, kr, kr + 1, 0.3 * e_s)]
        if kp > 0:
            # the heading a pass clip starts with is the clip before's (often a catch, which
            # can only turn the passer toward the next receiver if it is re-drawn)
            blame.append((L.passer, kp - 1, kp, 0.5 * e_d))
        return Term(e_s + e_d, blame, rep.count, rep.table)


@dataclass
class ScreenFactor:
    """screen: f_synch(opponent, push, 0) and contact distance at the screen."""

    link: object
    name: str = "screen"

    @property
    def players(self):
        return (self.link.screener, self.link.defender)

    def evaluate(self, ctx, players, report=False) -> Term:
        L = self.link
        ss, sd = players[L.screener], players[L.defender]
        ks, kd = int(ss.anchor_tok[L.screener_anchor]), int(sd.anchor_tok[L.defender_anchor])
        if ks < 0 or kd < 0:
            return Term(0.0)
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        ts, td = int(ss.inst.event_frame[ks]), int(sd.inst.event_frame[kd])
        gap = float(abs(td - ts))
        ps = ss.inst.event_pose[ks, :2]
        pd = sd.inst.pose_at([ts])[0, :2]
        contact = float(np.hypot(*(ps - pd)))
        e_s = rule(gap, w.c_synch, tol.synch_frames, w.barrier)
        e_c = rule(contact, w.c_dist, tol.screen_contact, w.barrier)
        sid, did = ctx.problem.players[L.screener].id, ctx.problem.players[L.defender].id
        rep.check(gap > tol.synch_frames, lambda: Violation(
            "screen_timing", did, L.element, td, gap, tol.synch_frames, "frames",
            f"screen contact {ts} vs push {td}"))
        rep.check(contact > tol.screen_contact, lambda: Violation(
            "screen_contact", sid, L.element, ts, contact, tol.screen_contact, "m",
            f"screener to {did} at the screen"))
        e = e_s + e_c
        blame = [(L.screener, 0, ks + 1, 0.5 * e), (L.defender, 0, kd + 1, e)]
        return Term(e, blame, rep.count, rep.table)


_DEFENSE_CODE = {"guard": 0, "run": 1, "walk": 1, "block": 1}


def _defense_codes(tokens: tuple[str, ...]) -> np.ndarray:
    """0 guard, 1 run/walk/block (line rule), 2 other."""
    return np.array([_DEFENSE_CODE.get(t, 2) for t in tokens], dtype=np.int64)


@dataclass
class DefenderFactor:
    """Grammar rules of a defender against its opponent, sampled every few frames over the
    whole play (also after the defender's last clip, where it stands still): guard
    f_dist(opponent, 0.5-2 m); run/walk/block f_dir(opponent) and f_line(opponent, rim); a
    soft pull to stay within reach. Normalised per second, so more clips cost nothing extra.
    Violations: a guard clip whose midpoint is outside the tolerance band."""

    defender: int
    opponent: int
    step: int = 6
    offense: tuple[int, ...] = ()     # a defender with a drawn path guards the nearest of these
    name: str = "defense"

    def __post_init__(self) -> None:
        self.players = (self.defender, self.opponent) + tuple(o for o in self.offense
                                                              if o != self.opponent)

    def _opponent_at(self, players, frames):
        if not self.offense:
            return players[self.opponent].inst.pose_at(frames)[:, :2]
        sd = players[self.defender]
        mine = sd.inst.pose_at(frames)[:, :2]
        cands = np.stack([players[o].inst.pose_at(frames)[:, :2] for o in self.offense])
        d = np.hypot(cands[..., 0] - mine[None, :, 0], cands[..., 1] - mine[None, :, 1])
        return cands[np.argmin(d, axis=0), np.arange(len(frames))]

    def evaluate(self, ctx, players, report=False) -> Term:
        sd, so = players[self.defender], players[self.opponent]
        if sd.n == 0:
            return Term(0.0)
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        spec = ctx.problem.players[self.defender]
        n = max(sd.inst.num_frames, so.inst.num_frames)
        frames = np.arange(0, n, self.step)
        mine = sd.inst.pose_at(frames)
        opp = self._opponent_at(players, frames)
        delta = opp - mine[:, :2]
        d = np.hypot(delta[:, 0], delta[:, 1])
        clip = np.searchsorted(sd.inst.start, frames, side="right") - 1
        beyond = clip >= sd.n
        clip = np.minimum(clip, sd.n - 1)
        kinds = _defense_codes(sd.tokens)[clip]
        kinds[beyond] = 1
        has_path = any(s.path is not None for s in spec.segments)
        band = np.maximum(0.5 - d, 0.0) + np.maximum(d - 2.0, 0.0)
        per = np.where(kinds == 0, band / w.c_dist, 0.0)
        if not has_path:
            line = segment_distance(mine[:, :2], opp, np.broadcast_to(RIM_XY, opp.shape))
            ang = np.abs(wrap(np.arctan2(delta[:, 1], delta[:, 0]) - mine[:, 2]))
            per = per + np.where(kinds == 1, line / w.c_line + 0.3 * ang / w.c_dir, 0.0)
            per = per + np.maximum(d - 2.5, 0.0) / w.c_dist
        per = per * (self.step / ctx.features.fps)
        # guard clips: the grammar's band at the clip midpoint, with tolerance
        gd = self._opponent_at(players, sd.inst.mid_frame) - sd.inst.mid_pose[:, :2]
        gdist = np.hypot(gd[:, 0], gd[:, 1])
        is_guard = _defense_codes(sd.tokens) == 0
        bad = is_guard & ((gdist < tol.guard_min) | (gdist > tol.guard_max))
        energy = float(per.sum()) + float(bad.sum()) * w.barrier / w.c_dist
        for k in np.flatnonzero(bad):
            rep.check(True, lambda k=k: Violation(
                "guard_distance", spec.id, None, int(sd.inst.mid_frame[k]), float(gdist[k]),
                tol.guard_max if gdist[k] > tol.guard_max else tol.guard_min, "m",
                f"guard clip {k} distance to {ctx.problem.players[self.opponent].id}"))
        per_clip = np.bincount(clip[~beyond], weights=per[~beyond], minlength=sd.n)
        per_clip[bad] += w.barrier / w.c_dist
        if beyond.any():
            per_clip[-1] += float(per[beyond].sum())
        blame = [(self.defender, int(k), int(k) + 1, float(per_clip[k]))
                 for k in np.flatnonzero(per_clip > 0.05)]
        return Term(energy, blame, rep.count, rep.table)


@dataclass
class CollisionFactor:
    """g_collision: binary per pair (thesis), plus a small count so the sampler feels it.

    A sample frame collides when any body proxy point of one player (pelvis, chest, head:
    ``LibraryFeatures.body``) is closer than its radius to any point of the other (pelvises
    ``Tolerances.collision``, the rest ``Tolerances.collision_body``), sampled every
    ``collision_step`` frames. The proxies are placed like the root path
    (``Instance.body``, once per instance), so this is one broadcast distance. Contact
    meant by a screen (screener and screened defender) is excepted."""

    a: int
    b: int
    windows: list = field(default_factory=list)   # [(element, player, anchor)] of contacts
    name: str = "collision"

    @property
    def players(self):
        return (self.a, self.b)

    def evaluate(self, ctx, players, report=False) -> Term:
        sa, sb = players[self.a], players[self.b]
        tol = ctx.tol
        frames = np.arange(0, max(sa.inst.num_frames, sb.inst.num_frames), tol.collision_step)
        m = frames.shape[0]
        if m == 0:
            return Term(0.0)
        # broad phase: root-path boxes farther apart than both bodies' reach and a radius
        # (most pairs of a five-on-five set, a corner shooter and the far big) never touch
        ba, bb = sa.inst.bounds(), sb.inst.bounds()
        gap = max(ba[0] - bb[2], bb[0] - ba[2], ba[1] - bb[3], bb[1] - ba[3])
        if gap > max(tol.collision, tol.collision_body) + 2 * ctx.features.max_reach:
            return Term(0.0)
        if tol.collision_body > 0:                 # (m, P) x + iy, held after a player's end
            za = sa.inst.body_at(ctx.features, frames)
            zb = sb.inst.body_at(ctx.features, frames)
        else:                                # roots only: the root path as x + iy
            za = sa.inst.pose_at(frames)[:, :2].view(np.complex128)
            zb = sb.inst.pose_at(frames)[:, :2].view(np.complex128)
        d_root = np.abs(za[:, :1] - zb[:, :1])                  # (m, 1) pelvis to pelvis
        pelvis = d_root[:, 0] < tol.collision
        # roots farther apart than both bodies' reach and a radius cannot have touching
        # proxies: about half the pairs end here, cheaply
        if tol.collision_body > 0 and d_root.min() < (tol.collision_body
                                                      + sa.inst.reach(ctx.features)
                                                      + sb.inst.reach(ctx.features)):
            dist = np.abs(za[:, :, None] - zb[:, None, :])     # (m, Pa, Pb)
            close = dist < tol.collision_body
            if not (pelvis.any() or close.any()):             # the usual case, cheaply
                return Term(0.0)
            hit = pelvis | close.reshape(m, -1).any(axis=1)
        else:
            dist = d_root[:, :, None]
            hit = pelvis
            if not hit.any():
                return Term(0.0)
        for (_el, who, anchor) in self.windows:
            st = players[who]
            k = int(st.anchor_tok[anchor])
            if k >= 0:
                t = int(st.inst.event_frame[k])
                hit &= np.abs(frames - t) > tol.contact_window
        count = int(hit.sum())
        if count == 0:
            return Term(0.0)
        w = ctx.weights
        energy = (1.0 + 0.1 * count) / w.w_collision
        rep = _Reporter(report)
        rep.check(True, lambda: self._violation(ctx, frames, hit, dist, count))
        hf = frames[hit]
        blame = []
        for who, st in ((self.a, sa), (self.b, sb)):
            ks = np.clip(np.searchsorted(st.inst.start, hf, side="right") - 1, 0, st.n - 1)
            for k in np.unique(ks):
                blame.append((who, int(k), int(k) + 1, energy / 2))
        return Term(energy, blame, rep.count, rep.table)

    def _violation(self, ctx, frames, hit, dist, count) -> Violation:
        """The table row: first colliding frame, and the deepest overlap (the proxy pair
        that overlaps most, its distance and its radius)."""
        tol = ctx.tol
        ida, idb = ctx.problem.players[self.a].id, ctx.problem.players[self.b].id
        radius = np.full(dist.shape[1:], tol.collision_body)
        radius[0, 0] = tol.collision
        gap = (dist - radius).reshape(dist.shape[0], -1).min(axis=1)
        first = int(frames[np.argmax(hit)])
        worst = int(np.flatnonzero(hit)[np.argmin(gap[hit])])
        i, j = np.unravel_index(int(np.argmin(dist[worst] - radius)), radius.shape)
        names = ctx.features.body_names
        return Violation(
            "collision", ida, None, first, float(dist[worst, i, j]), float(radius[i, j]), "m",
            f"{ida} and {idb} overlap for {count * tol.collision_step} frames (deepest at "
            f"frame {int(frames[worst])}: {ida} {names[i]} - {idb} {names[j]})")


@dataclass
class OrderFactor:
    """Precedence between elements of different players (steps): ``before`` ends before
    ``after`` starts, within a tolerance. Moves are timed by their arrival at their end
    point (:mod:`.timing`); the energy uses the *expected* arrival, so a move that stops
    short to be on time counts as late and the blame reaches the partner whose event set
    the deadline; the violation is measured on the plan (the measured arrival)."""

    before: int
    after: int
    owners: dict
    name: str = "order"

    def __post_init__(self) -> None:
        self.players = tuple(sorted({p for el in (self.before, self.after)
                                     for p, _ in self.owners[el]}))

    def evaluate(self, ctx, players, report=False) -> Term:
        pace = problem_pace(ctx.problem, ctx.features)
        fps = ctx.features.fps
        sa = element_span(ctx.problem, players, self.before, pace, fps)
        sb = element_span(ctx.problem, players, self.after, pace, fps)
        if sa is None or sb is None:
            return Term(0.0)
        w, tol, rep = ctx.weights, ctx.tol, _Reporter(report)
        err = float(max(0, sa.hi - sb.lo))
        expected = max(err, sa.hi_e - sb.lo_e)
        energy = rule(expected, w.c_order, tol.order_frames, w.barrier)
        rep.check(err > tol.order_frames, lambda: Violation(
            "order", ",".join(ctx.problem.players[p].id for p in self.players), self.after,
            sb.lo, err, tol.order_frames, "frames",
            f"element {self.before} should end before element {self.after} starts"))
        blame = []
        if energy > 0:
            # the clips that decide when the two elements happen: each owner's clips up to
            # the element's moment (a passer who should wait, a runner who should hurry)
            for el, t in ((self.before, sa.hi), (self.after, sb.lo)):
                for p, _where in self.owners[el]:
                    st = players[p]
                    k = int(np.searchsorted(st.inst.start, t, side="right"))
                    k = max(1, min(k, st.n))
                    blame.append((p, 0, k, energy / 2))
        return Term(energy, blame, rep.count, rep.table)


EVENT_TAIL_SECONDS = 1.0   # the scene runs on this long after its last event
SHOT_TAIL_SECONDS = 2.0    # after a last shot: the flight to the rim, the drop, a bounce


def scene_end(problem: Problem, players: Sequence[PlayerState], fps: float) -> int:
    """Frames the scene lasts: its last event plus a tail (a longer one after a shot, so the
    ball is seen to reach the rim and fall). Without any event: the longest player."""
    last, shot = -1, False
    for spec, st in zip(problem.players, players):
        for anchor, k in zip(spec.anchors, st.anchor_tok):
            if k < 0 or anchor.kind == "feint":
                continue
            f = int(st.inst.event_frame[k])
            if f > last or (f == last and anchor.kind == "shot"):
                last, shot = f, anchor.kind == "shot"
    if last < 0:
        return max([st.inst.num_frames for st in players] + [1])
    return last + 1 + int(round((SHOT_TAIL_SECONDS if shot else EVENT_TAIL_SECONDS) * fps))


@dataclass
class CoverFactor:
    """Every player acts until the scene ends (:func:`scene_end`): a player whose clips stop
    earlier would stand frozen in its last pose, a violation beyond ``frozen_seconds``; one
    running on long after it only costs (the plan cuts the scene at its end)."""

    all_players: tuple[int, ...]
    name: str = "cover"

    @property
    def players(self):
        return self.all_players

    def evaluate(self, ctx, players, report=False) -> Term:
        fps = ctx.features.fps
        target = scene_end(ctx.problem, players, fps)
        limit = int(round(ctx.tol.frozen_seconds * fps))
        w, rep = ctx.weights, _Reporter(report)
        energy = 0.0
        blame = []
        for p, st in zip(self.all_players, players):
            n = st.inst.num_frames if st.n else 0
            short = max(0, target - n)
            over = max(0, n - target - int(fps))
            e = (short + w.barrier * max(0, short - limit)) / w.c_cover + over / (3 * w.c_cover)
            energy += e
            if e > 0 and st.n:
                blame.append((p, st.n - 1, st.n, e))
            spec = ctx.problem.players[p]
            rep.check(short > limit, lambda: Violation(
                "frozen", spec.id, None, n, short / fps, ctx.tol.frozen_seconds, "s",
                f"clips end at frame {n}, the scene at {target}: a still last pose"))
        return Term(energy, blame, rep.count, rep.table)


def build_factors(problem: Problem, tol: Tolerances) -> list:
    """The factor list of eq. 3.6/3.7 for a compiled problem."""
    factors: list = []
    n = len(problem.players)
    for spec in problem.players:
        i = spec.index
        factors.append(StructureFactor(i))
        factors.append(SmoothFactor(i))
        factors.append(EffortFactor(i))
        for j in range(len(spec.segments)):
            factors.append(SegmentFactor(i, j))
        if spec.team == "defense" and spec.marks is not None:
            offense = ()
            if any(s.path is not None for s in spec.segments):
                offense = tuple(p.index for p in problem.players if p.team == "offense")
            factors.append(DefenderFactor(i, problem.player_index(spec.marks), offense=offense))
    for element, player, anchor in problem.shots:
        factors.append(ShotFactor(player, anchor, element))
    for link in problem.passes:
        factors.append(PassFactor(link))
    for link in problem.screens:
        factors.append(ScreenFactor(link))
    for a in range(n):
        for b in range(a + 1, n):
            windows = [(s.element, s.screener, s.screener_anchor) for s in problem.screens
                       if {s.screener, s.defender} == {a, b}]
            factors.append(CollisionFactor(a, b, windows))
    for before, after in problem.precedence:
        owners_b = {p for p, _ in problem.element_owner.get(before, [])}
        owners_a = {p for p, _ in problem.element_owner.get(after, [])}
        if owners_a and owners_b and not (owners_a & owners_b):
            factors.append(OrderFactor(before, after, problem.element_owner))
    factors.append(CoverFactor(tuple(range(n))))
    return factors
