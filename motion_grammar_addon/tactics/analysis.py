"""``analyse``: from a valid diagram to what the synthesiser needs, or every reason it cannot.

Order of checks: the diagram itself (as ``load_diagram``, for diagrams built in code), the
time order (cycles), then the ball (two holders, acting before the catch) and the grammar
(can each player's role be played?) together; a player already blamed for the ball is not
blamed again by the grammar. A cycle stops the analysis (nothing has a time then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import DiagramError
from ..problems import Problem
from .constraints import PASS_SPEED, Constraint, build_constraints
from .grammar_check import check_roles, resolve_grammar, role_patterns
from .infer import Edge, ball_flow, time_order
from .model import Diagram
from .roles import PlayerRole, Segment, build_roles
from .validate import diagram_from_dict, load_diagram


@dataclass(frozen=True)
class DiagramAnalysis:
    """Everything inferred from a feasible diagram.

    ``order``: element indices in one time order consistent with ``precedence`` (pairs
    ``(before, after)``; ``reasons`` says why each exists). ``roles[player].segments`` is the
    player's timeline; ``patterns`` the role patterns (grammar ``RolePattern``s) and
    ``pattern_text`` the same as text; ``constraints`` every auxiliary rule, the cross-player
    ``synch`` ones last. ``starts`` maps player -> grammar start symbol; ``sequences`` player
    -> the elements on its timeline in time order (a pass is on both players', a screen also
    on the screened defender's).
    """

    diagram: Diagram
    ball_holder: str | None
    order: tuple[int, ...]
    precedence: tuple[Edge, ...]
    patterns: dict[str, Any]
    constraints: tuple[Constraint, ...]
    roles: dict[str, PlayerRole]
    ball_events: tuple[int, ...]
    starts: dict[str, str] = field(default_factory=dict)
    reasons: dict[Edge, str] = field(default_factory=dict)
    sequences: dict[str, tuple[int, ...]] = field(default_factory=dict)

    @property
    def pattern_text(self) -> dict[str, str]:
        return {pid: role.pattern_text for pid, role in self.roles.items()}

    @property
    def synchs(self) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if c.kind == "synch")

    def segments(self, player: str) -> tuple[Segment, ...]:
        return self.roles[player].segments

    def to_json(self) -> dict:
        """What ``diagram check --json`` prints."""
        return {
            "name": self.diagram.name,
            "feasible": True,
            "ball_holder": self.ball_holder,
            "order": list(self.order),
            "precedence": [[a, b, self.reasons.get((a, b), "")] for a, b in self.precedence],
            "ball_events": list(self.ball_events),
            "pass_speed": PASS_SPEED,
            "players": {
                pid: {"team": role.team, "start_symbol": self.starts.get(pid),
                      "pattern": role.pattern_text, "opponent": role.opponent,
                      "start": list(role.start),
                      "facing_deg": round(math.degrees(role.facing), 6),
                      "segments": [s.to_json() for s in role.segments]}
                for pid, role in self.roles.items()},
            "patterns": self.pattern_text,
            "constraints": [c.to_json() for c in self.constraints],
        }


def _fail(diagram: Diagram, problems: list[Problem]) -> DiagramError:
    what = f"diagram '{diagram.name}'" if diagram.name else "the diagram"
    n = len(problems)
    return DiagramError(f"{what} is infeasible ({n} problem{'s' if n != 1 else ''})",
                        where=diagram.source, hint="fix each problem listed", problems=problems)


def analyse(diagram: Diagram | str | Path | dict, grammar: Any = "basketball") -> DiagramAnalysis:
    """Infer the ball holder, time order, roles and constraints; check them against
    ``grammar`` (a Grammar, a shipped name or a path; None skips the grammar check).
    Raises ``DiagramError(problems=[...])`` when the diagram is infeasible."""
    if not isinstance(diagram, Diagram):          # a path or a parsed dict
        diagram = load_diagram(diagram)
    diagram = diagram_from_dict(diagram.to_json(), source=diagram.source)  # built by hand?
    order = time_order(diagram)
    if order.problems:
        raise _fail(diagram, list(order.problems))
    ball = ball_flow(diagram, order)
    problems = list(ball.problems)
    roles = build_roles(diagram, order, ball)
    starts: dict[str, str] = {}
    grammar = resolve_grammar(grammar)
    if grammar is not None:
        final = ball.holder_after[ball.events[-1]] if ball.events else ball.holder
        # players already blamed for the ball would only repeat it as a grammar problem
        skip = {pid for pid, role in roles.items()
                if ball.blamed & {s.element for s in role.segments}}
        role_problems, starts = check_roles(diagram, roles, grammar, final, skip=skip)
        problems.extend(role_problems)
    if problems:
        raise _fail(diagram, problems)
    constraints = build_constraints(diagram, roles)
    return DiagramAnalysis(diagram=diagram, ball_holder=ball.holder, order=order.order,
                           precedence=order.edges, patterns=role_patterns(roles),
                           constraints=tuple(constraints), roles=roles,
                           ball_events=ball.events, starts=starts, reasons=dict(order.reasons),
                           sequences=dict(order.sequences))
