"""The tactics diagram as plain frozen dataclasses (format ``motion-grammar/diagram@1``).

The JSON file, the Grease Pencil reader and the synthesiser all meet in this model; it holds
exactly what the file holds (no inferred values), so ``to_json`` round-trips.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

FORMAT = "motion-grammar/diagram@1"
TEAMS = ("offense", "defense")
ELEMENT_TYPES = ("move", "pass", "shoot", "screen", "feint")
PATH_TYPES = ("move", "screen", "feint")

Point = tuple[float, float]


@dataclass(frozen=True)
class Player:
    """A circle on the board. ``facing`` is degrees as written (None: the default applies)."""

    id: str
    team: str
    at: Point
    facing: float | None = None
    marks: str | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "team": self.team, "at": [self.at[0], self.at[1]]}
        if self.facing is not None:
            out["facing"] = self.facing
        if self.marks is not None:
            out["marks"] = self.marks
        return out


@dataclass(frozen=True)
class Element:
    """A stroke. For a pass ``player`` is the passer (JSON ``from``) and ``to`` the receiver."""

    index: int
    type: str
    player: str
    path: tuple[Point, ...] = ()
    to: str | None = None
    on: str | None = None
    step: int | None = None

    def label(self) -> str:
        """How messages name the element: ``element 2 (pass A2->A1)``."""
        who = f"{self.player}->{self.to}" if self.type == "pass" else self.player
        step = f", step {self.step}" if self.step is not None else ""
        return f"element {self.index} ({self.type} {who}{step})"

    def participants(self) -> tuple[str, ...]:
        """Players whose own timeline contains this element (a pass belongs to both ends)."""
        return (self.player, self.to) if self.type == "pass" and self.to else (self.player,)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": self.type}
        if self.type == "pass":
            out["from"] = self.player
            out["to"] = self.to
        else:
            out["player"] = self.player
        if self.type in PATH_TYPES:
            out["path"] = [[p[0], p[1]] for p in self.path]
        if self.type == "screen":
            out["on"] = self.on
        if self.step is not None:
            out["step"] = self.step
        return out


@dataclass(frozen=True)
class Diagram:
    """A whole play: players (circles) and elements (strokes) in listed order."""

    name: str
    players: tuple[Player, ...]
    elements: tuple[Element, ...]
    court: str = "fiba-half"
    source: str = field(default="", compare=False)   # file it came from, for messages

    def player(self, player_id: str) -> Player:
        for p in self.players:
            if p.id == player_id:
                return p
        raise KeyError(player_id)

    @property
    def player_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.players)

    def to_json(self) -> dict[str, Any]:
        """The ``diagram@1`` JSON object (``json.dumps`` it to write a file)."""
        return {
            "format": FORMAT,
            "name": self.name,
            "court": self.court,
            "players": [p.to_json() for p in self.players],
            "elements": [e.to_json() for e in self.elements],
        }
