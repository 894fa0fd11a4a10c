"""What the tactics-diagram tests share: where the examples and plays live, and the spec's
own give-and-go example (so those tests also run without ../shared)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO.parent / "shared" / "specs" / "examples"
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"

# The example of the spec text itself, so these tests also run without ../shared.
GIVE_AND_GO = {
    "format": "motion-grammar/diagram@1",
    "name": "Give and go, one defender",
    "court": "fiba-half",
    "players": [
        {"id": "A1", "team": "offense", "at": [-3.0, 7.5]},
        {"id": "A2", "team": "offense", "at": [3.5, 6.0]},
        {"id": "D1", "team": "defense", "at": [-2.4, 6.4], "marks": "A1"},
    ],
    "elements": [
        {"type": "pass", "from": "A1", "to": "A2"},
        {"type": "move", "player": "A1", "path": [[-3.0, 7.5], [-1.2, 4.0], [-0.4, 1.6]]},
        {"type": "pass", "from": "A2", "to": "A1"},
        {"type": "shoot", "player": "A1"},
    ],
}
