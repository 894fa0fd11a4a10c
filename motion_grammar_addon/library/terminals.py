"""Which grammar terminal each capture label serves, and which event its key frame marks.

The mapping is the one in ``shared/mocap/README.md`` (SNU basketball labels -> the 17
terminals of the thesis basketball grammar). Terminal names themselves are accepted as labels
too, so a labels CSV or a file-name prefix may use either vocabulary.
"""

from __future__ import annotations

# The 17 terminals of the basketball grammar (thesis appendix), in the thesis' order.
BASKETBALL_TERMINALS: tuple[str, ...] = (
    "run", "walk", "idle", "screen", "hold", "catch", "feint", "pivot_left", "pivot_right",
    "dribble", "pass", "shoot", "layup", "fake_shot", "guard", "block", "push",
)

# SNU label -> terminal.
LABEL_TO_TERMINAL: dict[str, str] = {
    "walk": "walk",
    "run": "run",
    "idle": "idle",
    "dribble": "dribble",
    "shoot": "shoot",
    "shoot_near": "layup",
    "fake_shoot": "fake_shot",
    "fake_shot": "fake_shot",
    "feint_l": "feint",
    "feint_r": "feint",
    "catch": "catch",
    "pass": "pass",
    "pass'": "catch",
    "pass_long": "pass",
    "screen": "screen",
    "screen'": "push",
    "mark": "guard",
    "block": "block",
    "pivot_l": "pivot_left",
    "pivot_r": "pivot_right",
    "hold": "hold",
    "pickup": "hold",
}

# Labels that exist in the data but serve no terminal: skipped and reported.
UNMAPPED_LABELS: frozenset[str] = frozenset({"kick"})

# Label -> name of the event its interaction frame marks (offset from the clip start).
LABEL_EVENT: dict[str, str] = {
    "pass": "release",
    "pass_long": "release",
    "pass'": "catch",
    "catch": "catch",
    "screen": "contact",
    "screen'": "contact",
    "shoot": "release",
    "shoot_near": "release",
    "fake_shoot": "release",
    "fake_shot": "release",
    "pickup": "pickup",
    "hold": "pickup",
    "block": "block",
}

# Terminal -> event, for labels given directly as terminal names (CSV, file-name prefixes).
TERMINAL_EVENT: dict[str, str] = {
    "pass": "release", "catch": "catch", "screen": "contact", "push": "contact",
    "shoot": "release", "layup": "release", "fake_shot": "release", "hold": "pickup",
    "block": "block",
}

# Reciprocal pairs within one take: active label -> labels its partner may carry.
PARTNER_LABELS: dict[str, frozenset[str]] = {
    "pass": frozenset({"pass'", "catch"}),
    "pass_long": frozenset({"pass'", "catch"}),
    "screen": frozenset({"screen'"}),
    "shoot": frozenset({"block"}),
    "shoot_near": frozenset({"block"}),
}

# A terminal with fewer clips than this is reported as thin.
THIN_CLIP_COUNT = 12


def terminal_for(label: str) -> str | None:
    """The terminal a label serves, or None when it serves none (e.g. ``kick``)."""
    key = label.strip()
    if key in LABEL_TO_TERMINAL:
        return LABEL_TO_TERMINAL[key]
    if key in BASKETBALL_TERMINALS:
        return key
    return None


def event_for(label: str) -> str | None:
    """The event name an interaction frame of this label marks, or None."""
    key = label.strip()
    if key in LABEL_EVENT:
        return LABEL_EVENT[key]
    return TERMINAL_EVENT.get(key)


def known_labels() -> list[str]:
    """Every label the mapping knows (for error hints)."""
    return sorted(set(LABEL_TO_TERMINAL) | set(BASKETBALL_TERMINALS))
