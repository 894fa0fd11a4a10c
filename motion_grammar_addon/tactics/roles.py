"""Each player's part in the play: its segments and the role pattern they imply (thesis 3.3).

A player's timeline (elements in time order) becomes a list of :class:`Segment`; each segment
contributes pattern tokens, and the concatenation is the role pattern the player's action
string must contain as a subsequence (eq. 3.8), e.g. ``(walk|run)* catch dribble* layup``.

Mapping (offense):
  initial ball holder   -> ``hold`` first (grammar: Catch -> hold)
  move without the ball -> ``(walk|run)*``        move with the ball -> ``dribble*``
  pass (passer)         -> ``pass``               pass (receiver)    -> ``catch``
  shoot                 -> ``layup`` within LAYUP_DISTANCE of the rim, else ``shoot``
  screen                -> ``(walk|run)* screen`` (the walk only when the path is long enough)
  feint without the ball-> ``feint``              feint with the ball-> ``(pivot_left|pivot_right)``
Defense: ``guard*`` first (guarding ``marks``, or the nearest offensive player); a move ->
``(walk|run)*`` then ``guard*`` again, now guarding the offensive player nearest to where the
move ends (a trap, a switch); being screened -> ``push``. Any other element keeps its offensive token, so the grammar refuses it (S_D has no
shoot or pass): a defender cannot shoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import court
from .infer import BallFlow, TimeOrder, path_length, player_positions
from .model import Diagram, Point

MIN_SCREEN_WALK = 1.0     # m: a screen path at least this long walks/runs before the screen


@dataclass(frozen=True)
class PatternToken:
    """One role-pattern element: a set of alternative terminals, optionally starred."""

    terminals: tuple[str, ...]
    repeat: bool = False

    def text(self) -> str:
        core = self.terminals[0] if len(self.terminals) == 1 else \
            "(" + "|".join(self.terminals) + ")"
        return core + ("*" if self.repeat else "")


@dataclass(frozen=True)
class Segment:
    """A stretch of one player's timeline that comes from one element (or is implied).

    ``element`` is the diagram element index (None for implied segments: the initial ``hold``
    and a defender's ``guard``). ``start``/``end`` are where the player is; ``path`` the
    polyline to follow (empty when the player does not travel). ``events`` name the moments
    in this segment that constraints refer to (``release``, ``catch``, ``shot``, ``screen``,
    ``push``, ``feint``). ``partner`` is the other player involved: the receiver of a pass, the passer
    of a catch, the screened defender of a screen, the screener of a push, the guarded
    player of a defender's guard.
    """

    element: int | None
    kind: str
    tokens: tuple[PatternToken, ...]
    start: Point
    end: Point
    path: tuple[Point, ...] = ()
    events: tuple[str, ...] = ()
    holding: bool = False
    step: int | None = None
    partner: str | None = None

    @property
    def terminals(self) -> frozenset[str]:
        return frozenset(t for tok in self.tokens for t in tok.terminals)

    def to_json(self) -> dict:
        return {"element": self.element, "kind": self.kind,
                "pattern": " ".join(t.text() for t in self.tokens),
                "terminals": sorted(self.terminals),
                "start": list(self.start), "end": list(self.end),
                "path": [list(p) for p in self.path], "events": list(self.events),
                "holding": self.holding, "step": self.step, "partner": self.partner}


@dataclass(frozen=True)
class PlayerRole:
    """A player's inferred part: where it starts, whom it plays against, its segments."""

    player: str
    team: str
    start: Point
    facing: float                  # radians, counter-clockwise from +x
    opponent: str | None           # defender: the player it guards; offense: its defender
    segments: tuple[Segment, ...]

    @property
    def tokens(self) -> tuple[PatternToken, ...]:
        return tuple(t for s in self.segments for t in s.tokens)

    @property
    def token_elements(self) -> tuple[int | None, ...]:
        """Element index each token comes from (aligned with :attr:`tokens`)."""
        return tuple(s.element for s in self.segments for _ in s.tokens)

    @property
    def pattern_text(self) -> str:
        return " ".join(t.text() for t in self.tokens)


def _walk() -> PatternToken:
    return PatternToken(("walk", "run"), True)


def opponents(diagram: Diagram) -> dict[str, str | None]:
    """Defender -> guarded player (``marks`` or nearest offense at the start), and
    offensive player -> its first defender (None when unguarded)."""
    offense = [p for p in diagram.players if p.team == "offense"]
    out: dict[str, str | None] = {p.id: None for p in diagram.players}
    for d in diagram.players:
        if d.team != "defense":
            continue
        mark = d.marks
        if mark is None and offense:
            mark = min(offense, key=lambda p: (math.dist(p.at, d.at), p.id)).id
        out[d.id] = mark
        if mark is not None and out.get(mark) is None:
            out[mark] = d.id
    return out


def default_facing(diagram: Diagram, player_id: str, opp: dict[str, str | None]) -> float:
    """Heading in radians: ``facing`` if drawn, else toward the rim (offense) or the guarded
    player (defense); a defender with nobody to guard faces half court."""
    p = diagram.player(player_id)
    if p.facing is not None:
        return math.radians(p.facing)
    if p.team == "offense":
        if court.distance_to_rim(p.at) < 1e-6:
            return math.pi / 2
        return court.heading_to(p.at, (0.0, 0.0))
    mark = opp.get(player_id)
    if mark is not None and math.dist(diagram.player(mark).at, p.at) > 1e-6:
        return court.heading_to(p.at, diagram.player(mark).at)
    return math.pi / 2


def _nearest_offense(diagram: Diagram, order: TimeOrder, where, element: int,
                     point: Point) -> str | None:
    """The offensive player nearest ``point`` just after ``element`` (in the time order)."""
    rank = {e: k for k, e in enumerate(order.order)}
    best: tuple[float, str] | None = None
    for p in diagram.players:
        if p.team != "offense":
            continue
        pos = p.at
        for i in order.sequences.get(p.id, ()):
            if rank[i] <= rank[element]:
                pos = where[(p.id, i)][1]
        cand = (math.dist(pos, point), p.id)
        best = cand if best is None or cand < best else best
    return best[1] if best else None


def build_roles(diagram: Diagram, order: TimeOrder, ball: BallFlow) -> dict[str, PlayerRole]:
    """Segments and pattern tokens of every player (see the module docstring)."""
    where = player_positions(diagram, order.sequences)
    opp = opponents(diagram)
    roles: dict[str, PlayerRole] = {}
    for p in diagram.players:
        segments: list[Segment] = []
        defense = p.team == "defense"
        if p.id == ball.holder:
            segments.append(Segment(None, "hold", (PatternToken(("hold",)),), p.at, p.at,
                                    holding=True))
        if defense:
            segments.append(Segment(None, "guard", (PatternToken(("guard",), True),), p.at, p.at,
                                    partner=opp.get(p.id)))
        for i in order.sequences.get(p.id, ()):
            e = diagram.elements[i]
            start, end = where[(p.id, i)]
            holding = ball.holding.get((p.id, i), False)
            own_path = e.path if e.player == p.id else ()
            common = dict(start=start, end=end, path=own_path, holding=holding, step=e.step)
            if e.type == "move":
                if defense:
                    segments.append(Segment(i, "move", (_walk(),), **common))
                    segments.append(Segment(None, "guard", (PatternToken(("guard",), True),),
                                            end, end, partner=_nearest_offense(
                                                diagram, order, where, i, end)))
                elif holding:
                    segments.append(Segment(i, "dribble", (PatternToken(("dribble",), True),),
                                            **common))
                else:
                    segments.append(Segment(i, "move", (_walk(),), **common))
            elif e.type == "pass":
                if e.player == p.id:
                    segments.append(Segment(i, "pass", (PatternToken(("pass",)),),
                                            events=("release",), partner=e.to, **common))
                else:
                    segments.append(Segment(i, "catch", (PatternToken(("catch",)),),
                                            events=("catch",), partner=e.player, **common))
            elif e.type == "shoot":
                near = court.distance_to_rim(start) <= court.LAYUP_DISTANCE
                kind = "layup" if near else "shoot"
                segments.append(Segment(i, kind, (PatternToken((kind,)),), events=("shot",),
                                        **common))
            elif e.type == "screen":
                if e.player == p.id:
                    tokens = (_walk(),) if path_length(e.path) >= MIN_SCREEN_WALK else ()
                    segments.append(Segment(i, "screen", tokens + (PatternToken(("screen",)),),
                                            events=("screen",), partner=e.on, **common))
                else:                       # the screened defender pushes against it
                    segments.append(Segment(i, "push", (PatternToken(("push",)),),
                                            events=("push",), partner=e.player, **common))
            elif e.type == "feint":
                if holding:
                    tok = PatternToken(("pivot_left", "pivot_right"))
                    segments.append(Segment(i, "pivot", (tok,), events=("feint",), **common))
                else:
                    segments.append(Segment(i, "feint", (PatternToken(("feint",)),),
                                            events=("feint",), **common))
        roles[p.id] = PlayerRole(player=p.id, team=p.team, start=p.at,
                                 facing=default_facing(diagram, p.id, opp),
                                 opponent=opp.get(p.id), segments=tuple(segments))
    return roles
