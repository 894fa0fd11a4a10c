"""The synthesis problem compiled from a diagram: per player, what must happen and where.

Each player's timeline (the diagram elements it takes part in, in time order) becomes a list
of *anchors* (the actions with a key frame: pass release, catch, shot, screen contact, push,
feint) and *segments* between them. Segment j ends at anchor j (the last one at the end of
the player's clips); it carries the drawn path the player follows there, or, without a path,
the point where the player stands and should stay. Pair links (pass, screen) tie anchors of
two players together. The sampler maps anchors onto the action string's tokens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SynthesisError
from ..library.build import LIBRARY_FPS
from .timing import order_links

from ..tactics.court import RIM_POSITION

RIM_XY = np.array(RIM_POSITION[:2], dtype=float)   # the rim, seen from above (court.py)

ANCHOR_TERMINALS = {
    "pass": frozenset({"pass"}),
    "catch": frozenset({"catch"}),
    "shot": frozenset({"shoot", "layup"}),
    "screen": frozenset({"screen"}),
    "push": frozenset({"push"}),
    "feint": frozenset({"feint"}),
}
# Tokens that mean an interaction; one the diagram does not ask for is an "extra" action.
EVENT_TERMINALS = frozenset({"pass", "catch", "shoot", "layup", "screen", "push"})


@dataclass
class Anchor:
    kind: str                      # pass | catch | shot | screen | push | feint
    terminals: frozenset[str]
    element: int
    partner: str | None = None     # receiver / passer / screened defender / screener


@dataclass
class Segment:
    """The stretch of a player's motion that ends at anchor ``index`` (or at the end)."""

    index: int
    path: np.ndarray | None        # (m, 2) polyline the root follows, or None
    stay: np.ndarray               # (2,) where the player is at the segment start (diagram)
    elements: list[int] = field(default_factory=list)
    cum: np.ndarray | None = None  # arc length at each polyline vertex
    element_arc: dict = field(default_factory=dict)   # element -> arc length of its end

    @property
    def end_point(self) -> np.ndarray:
        return self.path[-1] if self.path is not None else self.stay


@dataclass
class PlayerSpec:
    id: str
    team: str
    index: int
    start: np.ndarray              # (3,) x, y, heading (rad)
    start_symbol: str
    pattern: object | None         # grammar RolePattern (None: any string)
    pattern_text: str
    marks: str | None
    anchors: list[Anchor]
    segments: list[Segment]        # len(anchors) + 1
    elements: list[int]            # this player's elements in time order


@dataclass
class PassLink:
    element: int
    passer: int                    # player indices
    passer_anchor: int
    receiver: int
    receiver_anchor: int


@dataclass
class ScreenLink:
    element: int
    screener: int
    screener_anchor: int
    defender: int
    defender_anchor: int


@dataclass
class Problem:
    name: str
    players: list[PlayerSpec]
    passes: list[PassLink]
    screens: list[ScreenLink]
    shots: list[tuple[int, int, int]]          # (element, player, anchor)
    precedence: list[tuple[int, int]]          # (before, after) element indices
    element_owner: dict[int, list[tuple[int, int]]]  # element -> [(player, segment/anchor)]
    ball_holder: str | None
    diagram_json: dict
    element_end: dict = field(default_factory=dict)   # path element -> its last point
    fps: float = LIBRARY_FPS
    gaits: dict = field(default_factory=dict)    # move element -> walk | run (a script's verb)
    # player -> its side of the precedence links with other players (timing.order_links)
    order_links: dict = field(default_factory=dict)
    pace: float | None = None    # m/s a player who stops short still needs (timing.py)

    def player_index(self, pid: str) -> int:
        for p in self.players:
            if p.id == pid:
                return p.index
        raise KeyError(pid)


def _default_facing(diagram, player) -> float:
    if player.facing is not None:
        return math.radians(float(player.facing))
    at = np.asarray(player.at, dtype=float)
    if player.team == "defense":
        target = _marked(diagram, player)
        if target is not None:
            tx, ty = diagram.player(target).at
            return math.atan2(ty - at[1], tx - at[0])
    return math.atan2(RIM_XY[1] - at[1], RIM_XY[0] - at[0])


def _marked(diagram, player) -> str | None:
    if player.team != "defense":
        return None
    if player.marks:
        return player.marks
    offense = [p for p in diagram.players if p.team == "offense"]
    if not offense:
        return None
    return min(offense, key=lambda o: math.dist(o.at, player.at)).id


def _sequences(diagram, analysis) -> tuple[dict[str, tuple[int, ...]], list[tuple[int, int]]]:
    seqs = getattr(analysis, "sequences", None)
    prec = list(getattr(analysis, "precedence", []) or [])
    if not seqs:
        from ..tactics.infer import time_order
        order = time_order(diagram)
        seqs = order.sequences
        if not prec:
            prec = list(order.edges)
    return {k: tuple(v) for k, v in seqs.items()}, [tuple(e) for e in prec]


def _polyline(points) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    return pts, np.concatenate(([0.0], np.cumsum(seg)))


def _start_heading(diagram, p, segments: list[Segment], anchors: list[Anchor]) -> float:
    """Where a player faces at the start: as drawn, else (offense) where the play first takes
    it (along its first path, at the first receiver, or at the passer of a first catch)
    rather than blindly at the rim."""
    heading = _default_facing(diagram, p)
    if p.facing is None and p.team == "offense":
        first = segments[0] if segments else None
        if first is not None and first.path is not None and first.cum[-1] > 0.3:
            d = first.path[min(1, len(first.path) - 1)] - first.path[0]
            heading = math.atan2(d[1], d[0])
        elif anchors and anchors[0].kind in ("pass", "catch"):
            # at the first receiver, or (a receiver) at the passer: the ball
            tx, ty = diagram.player(anchors[0].partner).at
            heading = math.atan2(ty - p.at[1], tx - p.at[0])
    return heading


def _links(players: list[PlayerSpec], index: dict[str, int]):
    """(passes, screens, shots) between the players' anchors."""
    passes, screens, shots = [], [], []
    for spec in players:
        for k, a in enumerate(spec.anchors):
            if a.kind == "pass":
                r = players[index[a.partner]]
                rk = next(j for j, b in enumerate(r.anchors) if b.element == a.element)
                passes.append(PassLink(a.element, spec.index, k, r.index, rk))
            elif a.kind == "screen" and a.partner in index:
                d = players[index[a.partner]]
                dk = next((j for j, b in enumerate(d.anchors) if b.element == a.element), None)
                if dk is not None:
                    screens.append(ScreenLink(a.element, spec.index, k, d.index, dk))
            elif a.kind == "shot":
                shots.append((a.element, spec.index, k))
    return passes, screens, shots


def _feint_terminals(analysis, player: str, element: int) -> frozenset[str]:
    """The terminals a feint element is anchored on: a feint with the ball is a pivot
    (``tactics/roles.py`` gives it the pattern ``(pivot_left|pivot_right)``; anchoring it
    on ``feint`` made "pass, feint with the ball, shoot" infeasible)."""
    role = (getattr(analysis, "roles", None) or {}).get(player)
    segment = next((s for s in role.segments if s.element == element), None) if role else None
    if segment is not None and segment.kind == "pivot":
        return frozenset(t for token in segment.tokens for t in token.terminals)
    return ANCHOR_TERMINALS["feint"]


def compile_problem(diagram, analysis, grammar) -> Problem:
    """Anchors, segments and links of every player (see the module docstring)."""
    # Over 80 lines on purpose: one walk over each player's elements in time order with the
    # closure that cuts its segments at the anchors; the pieces share that walk's state.
    sequences, precedence = _sequences(diagram, analysis)
    patterns = dict(getattr(analysis, "patterns", {}) or {})
    players: list[PlayerSpec] = []
    index = {p.id: i for i, p in enumerate(diagram.players)}
    element_owner: dict[int, list[tuple[int, int]]] = {}
    for i, p in enumerate(diagram.players):
        try:
            symbol = grammar.starts[p.team]
        except KeyError:
            raise SynthesisError(f"the grammar has no start symbol for team '{p.team}'",
                                 where=f"player {p.id}",
                                 hint="use a grammar with 'offense' and 'defense' starts") from None
        anchors: list[Anchor] = []
        segments: list[Segment] = []
        pending: list[np.ndarray] = []
        pending_elems: list[int] = []
        pos = np.asarray(p.at, dtype=float)
        seg_stay = pos.copy()

        def close(anchor: Anchor | None) -> None:
            nonlocal pending, pending_elems, seg_stay
            path = None
            cum = None
            arcs: dict[int, float] = {}
            if pending:
                pts = [pending[0][0]]
                last_vertex = []
                for part in pending:
                    pts.extend(part[1:] if np.allclose(part[0], pts[-1]) else part)
                    last_vertex.append(len(pts) - 1)
                path, cum = _polyline(pts)
                arcs = {el: float(cum[v]) for el, v in zip(pending_elems, last_vertex)}
            seg = Segment(index=len(segments), path=path, stay=seg_stay.copy(),
                          elements=list(pending_elems), cum=cum, element_arc=arcs)
            segments.append(seg)
            for el in pending_elems:
                element_owner.setdefault(el, []).append((i, seg.index))
            if anchor is not None:
                anchors.append(anchor)
            pending, pending_elems = [], []
            seg_stay = seg.end_point.copy()

        for el in sequences.get(p.id, ()):
            e = diagram.elements[el]
            if e.type in ("move", "screen", "feint") and e.player == p.id:
                pending.append(np.asarray(e.path, dtype=float))
                pending_elems.append(el)
            if e.type == "pass" and e.player == p.id:
                close(Anchor("pass", ANCHOR_TERMINALS["pass"], el, e.to))
            elif e.type == "pass" and e.to == p.id:
                close(Anchor("catch", ANCHOR_TERMINALS["catch"], el, e.player))
            elif e.type == "shoot" and e.player == p.id:
                close(Anchor("shot", ANCHOR_TERMINALS["shot"], el, None))
            elif e.type == "screen" and e.player == p.id:
                close(Anchor("screen", ANCHOR_TERMINALS["screen"], el, e.on))
            elif e.type == "screen" and e.on == p.id:
                close(Anchor("push", ANCHOR_TERMINALS["push"], el, e.player))
            elif e.type == "feint" and e.player == p.id:
                close(Anchor("feint", _feint_terminals(analysis, p.id, el), el, None))
        close(None)
        for k, a in enumerate(anchors):
            element_owner.setdefault(a.element, []).append((i, -1 - k))
        pattern = patterns.get(p.id)
        heading = _start_heading(diagram, p, segments, anchors)
        players.append(PlayerSpec(
            id=p.id, team=p.team, index=i,
            start=np.array([p.at[0], p.at[1], heading], dtype=float),
            start_symbol=symbol, pattern=pattern, pattern_text=str(pattern) if pattern else "",
            marks=_marked(diagram, p), anchors=anchors, segments=segments,
            elements=list(sequences.get(p.id, ()))))
    passes, screens, shots = _links(players, index)
    holder = getattr(analysis, "ball_holder", None)
    ends = {e.index: tuple(e.path[-1]) for e in diagram.elements if e.path}
    problem = Problem(name=diagram.name, players=players, passes=passes, screens=screens,
                      shots=shots, precedence=precedence, element_owner=element_owner,
                      ball_holder=holder, diagram_json=diagram.to_json(), element_end=ends)
    problem.order_links = order_links(problem)
    return problem
