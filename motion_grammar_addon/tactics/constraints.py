"""The auxiliary semantic rules a diagram adds to the grammar's own (thesis 3.3, eqs. 3.1-3.5).

Every constraint is bound to a player, a diagram element (None for the start or an implied
segment), the index of the segment in that player's :class:`~.roles.PlayerRole` and an event,
so the synthesiser can evaluate it on the instantiated clips without re-deriving anything:

=======  ==========================================================================
kind     meaning (units)
=======  ==========================================================================
pos      root at ``point`` (m) and, when ``heading`` is set, facing it (rad) at ``event``
path     root follows the polyline ``path`` during the segment (max deviation, m)
dir      facing toward ``target`` (``rim`` or a player id; ``point`` its diagram position)
synch    t(partner, partner_event) - t(player, event) == ``offset`` seconds (eq. 3.3)
dist     ``low`` < |root - partner (or target)| <= ``high`` metres while it holds (eq. 3.4)
line     root on the segment partner -> ``target`` (eq. 3.5); only for a defender drawn
         there (within LINE_TOLERANCE), since a defender drawn elsewhere denies or helps
=======  ==========================================================================

Pass flight time: distance between passer and receiver in the diagram / PASS_SPEED. A chest
pass travels at 7-10 m/s; 8 m/s gives 0.5 s for a 4 m pass, in line with the SNU captures.
``tolerance`` is the suggested acceptance threshold of the violations table; the
synthesiser owns the final numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from . import court
from .model import Diagram, Point
from .roles import PlayerRole

PASS_SPEED = 8.0            # m/s, ball flight speed of a pass
POS_TOLERANCE = 0.5         # m
PATH_TOLERANCE = 0.75       # m, largest distance of the root from the drawn path
HEADING_TOLERANCE = math.radians(30.0)
SYNCH_TOLERANCE = 0.2       # s
LINE_TOLERANCE = 0.75       # m
GUARD_NEAR, GUARD_FAR = 0.5, 2.0    # m, grammar: guard f_dist(opponent, > 50cm and <= 2m)
CONTACT_DISTANCE = 1.2      # m, screener to screened defender at the push


@dataclass(frozen=True)
class Constraint:
    """One auxiliary semantic rule (see the module table for each kind's fields)."""

    kind: str
    player: str
    element: int | None
    segment: int | None
    event: str                          # start | end | during | release | catch | shot | screen | push
    point: Point | None = None
    heading: float | None = None        # radians
    target: str | None = None           # "rim" or a player id
    partner: str | None = None
    partner_element: int | None = None
    partner_segment: int | None = None
    partner_event: str | None = None
    offset: float = 0.0                 # seconds
    low: float | None = None            # metres
    high: float | None = None
    path: tuple[Point, ...] = ()
    tolerance: float = 0.0
    terminals: tuple[str, ...] = ()     # terminals the rule binds to (empty: whatever plays)
    note: str = ""

    def to_json(self) -> dict:
        out: dict = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "heading":
                out["heading_deg"] = None if value is None else math.degrees(value)
                continue
            if f.name == "path":
                value = [list(p) for p in value]
            elif f.name == "point" and value is not None:
                value = list(value)
            elif f.name == "terminals":
                value = list(value)
            out[f.name] = value
        return out


def distance_to_segment(p: Point, a: Point, b: Point) -> float:
    """Distance from ``p`` to the segment ``a``-``b`` (metres)."""
    ax, ay = b[0] - a[0], b[1] - a[1]
    den = ax * ax + ay * ay
    t = 0.0 if den == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / den))
    return math.hypot(p[0] - (a[0] + t * ax), p[1] - (a[1] + t * ay))


def _segment_of(role: PlayerRole, element: int, kind: str | None = None) -> int:
    for k, s in enumerate(role.segments):
        if s.element == element and (kind is None or s.kind == kind):
            return k
    raise KeyError((role.player, element, kind))


def build_constraints(diagram: Diagram, roles: dict[str, PlayerRole]) -> list[Constraint]:
    """All auxiliary constraints, players in diagram order, each player's in time order,
    then the cross-player synchronisations."""
    out: list[Constraint] = []
    synch: list[Constraint] = []
    for p in diagram.players:
        role = roles[p.id]
        out.append(Constraint("pos", p.id, None, 0 if role.segments else None, "start",
                              point=p.at, heading=role.facing, tolerance=POS_TOLERANCE,
                              note=f"{p.id} starts at its circle"))
        travels = False
        for k, seg in enumerate(role.segments):
            if seg.path:
                travels = True
                out.extend(_path_constraints(p.id, k, seg))
            kind_rule = _SEGMENT_RULES.get(seg.kind)
            if kind_rule is not None:
                kind_rule(diagram, roles, role, k, seg, out, synch)
        if not travels and p.team == "offense":
            out.append(Constraint("pos", p.id, None, None, "end", point=p.at,
                                  tolerance=2 * POS_TOLERANCE,
                                  note=f"{p.id} has no path: it stays near its circle"))
    return out + synch


def _path_constraints(player: str, k: int, seg) -> list[Constraint]:
    """A drawn path: followed, and its end reached."""
    terms = tuple(sorted(seg.terminals))
    return [Constraint("path", player, seg.element, k, "during", path=seg.path,
                       tolerance=PATH_TOLERANCE, terminals=terms,
                       note=f"{player} follows the drawn path"),
            Constraint("pos", player, seg.element, k, "end", point=seg.path[-1],
                       tolerance=POS_TOLERANCE, terminals=terms,
                       note=f"{player} arrives at the end of the path")]


def _pass_rules(diagram, roles, role, k, seg, out, synch) -> None:
    """The passer faces the receiver, who catches one flight time after the release."""
    player = role.player
    e = diagram.elements[seg.element]
    rrole = roles[e.to]
    rk = _segment_of(rrole, seg.element, "catch")
    catch_at = rrole.segments[rk].start
    out.append(Constraint("dir", player, seg.element, k, "release", point=catch_at,
                          target=e.to, tolerance=HEADING_TOLERANCE,
                          terminals=("pass",), note=f"{player} faces {e.to} to pass"))
    flight = math.dist(seg.start, catch_at) / PASS_SPEED
    synch.append(Constraint(
        "synch", player, seg.element, k, "release", partner=e.to,
        partner_element=seg.element, partner_segment=rk, partner_event="catch",
        offset=flight, tolerance=SYNCH_TOLERANCE, terminals=("pass",),
        note=f"{e.to} catches {flight:.2f} s after {player} releases "
             f"({math.dist(seg.start, catch_at):.1f} m at {PASS_SPEED:g} m/s)"))


def _shot_rules(diagram, roles, role, k, seg, out, synch) -> None:
    """A shooter faces the rim; a layup is taken near it."""
    player = role.player
    out.append(Constraint("dir", player, seg.element, k, "shot", point=(0.0, 0.0),
                          target="rim", tolerance=HEADING_TOLERANCE,
                          terminals=(seg.kind,), note=f"{player} faces the rim"))
    if seg.kind == "layup":
        out.append(Constraint("dist", player, seg.element, k, "shot", target="rim",
                              point=(0.0, 0.0), high=court.LAYUP_DISTANCE,
                              terminals=("layup",), note="a layup is taken near the rim"))


def _screen_rules(diagram, roles, role, k, seg, out, synch) -> None:
    """The screened defender pushes against the screen at contact."""
    player = role.player
    e = diagram.elements[seg.element]
    dk = _segment_of(roles[e.on], seg.element, "push")
    synch.append(Constraint(
        "synch", player, seg.element, k, "screen", partner=e.on,
        partner_element=seg.element, partner_segment=dk, partner_event="push",
        offset=0.0, tolerance=SYNCH_TOLERANCE, terminals=("screen",),
        note=f"{e.on} pushes against {player}'s screen at contact"))


def _push_rules(diagram, roles, role, k, seg, out, synch) -> None:
    """A defender running into a screen ends in contact with the screener."""
    player = role.player
    e = diagram.elements[seg.element]
    sk = _segment_of(roles[e.player], seg.element, "screen")
    out.append(Constraint("dist", player, seg.element, k, "push", partner=e.player,
                          partner_element=seg.element, partner_segment=sk,
                          partner_event="screen", high=CONTACT_DISTANCE, point=e.path[-1],
                          terminals=("push",), note=f"{player} runs into {e.player}'s screen"))


def _guard_rules(diagram, roles, role, k, seg, out, synch) -> None:
    """A defender stays near its man and, drawn in the man-to-man stance, between him and
    the rim."""
    if seg.partner is None:
        return
    player, mark = role.player, seg.partner
    out.append(Constraint("dist", player, None, k, "during", partner=mark,
                          low=GUARD_NEAR, high=GUARD_FAR, terminals=("guard",),
                          note=f"{player} stays 0.5-2 m from {mark}"))
    if (k == 0 or role.segments[k - 1].kind != "move") and \
            distance_to_segment(seg.start, diagram.player(mark).at, (0.0, 0.0)) \
            <= LINE_TOLERANCE:
        # The drawing wins over the default: a defender drawn off the line from its man to
        # the rim is denying or helping, and after a drawn move (a trap, a switch) the coach
        # placed it; only a defender drawn in its man-to-man stance is kept between its man
        # and the rim.
        out.append(Constraint("line", player, None, k, "during", partner=mark,
                              target="rim", tolerance=LINE_TOLERANCE,
                              terminals=("guard", "run", "walk"),
                              note=f"{player} stays between {mark} and the rim"))


# segment kind -> rule adding its constraints (to the player's, or to the synchronisations)
_SEGMENT_RULES = {"pass": _pass_rules, "shoot": _shot_rules, "layup": _shot_rules,
                  "screen": _screen_rules, "push": _push_rules, "guard": _guard_rules}
