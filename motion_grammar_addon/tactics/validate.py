"""Reading a ``diagram@1`` JSON object into the model, collecting every problem at once.

Each problem names the player (``player 'D1'``) or the element (``element 3 (shoot A1)``)
and says how to fix it; all of them are raised together in one ``DiagramError``.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from pathlib import Path
from typing import Any

from ..errors import DiagramError
from . import court
from .infer import path_start_problems, time_order
from .model import ELEMENT_TYPES, FORMAT, PATH_TYPES, TEAMS, Diagram, Element, Player, Point

ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,16}$")
TOP_KEYS = ("format", "name", "court", "players", "elements")
PLAYER_KEYS = ("id", "team", "at", "facing", "marks")
ELEMENT_KEYS = {
    "move": ("type", "player", "path", "step"),
    "pass": ("type", "from", "to", "step"),
    "shoot": ("type", "player", "step"),
    "screen": ("type", "player", "path", "on", "step"),
    "feint": ("type", "player", "path", "step"),
}
REQUIRED_ELEMENT_KEYS = {t: tuple(k for k in keys if k != "step") for t, keys in ELEMENT_KEYS.items()}
AT_TOLERANCE = 0.1        # m outside the lines still counts as on the court (line width, sketch noise)
PATH_MARGIN = 1.0         # m a path may run outside the lines (players step out while cutting)
PATH_START_TOLERANCE = 1.0


def _unknown(keys, allowed, where: str) -> list[str]:
    out = []
    for key in keys:
        if key not in allowed:
            swapped = [k for k in allowed if sorted(k) == sorted(str(key))]   # typed letters swapped
            close = swapped or difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"allowed keys: {', '.join(allowed)}"
            out.append(f"{where}: unknown key '{key}'; {hint}")
    return out


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _point(value: Any) -> Point | None:
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(_number(v) for v in value):
        return (float(value[0]), float(value[1]))
    return None


def _read_players(raw: Any, problems: list[str]) -> list[Player]:
    if not isinstance(raw, list) or not raw:
        problems.append("'players' must be a non-empty list of player objects "
                        "(the circles: {\"id\": \"A1\", \"team\": \"offense\", \"at\": [x, y]})")
        return []
    players: list[Player] = []
    seen: set[str] = set()
    for k, item in enumerate(raw):
        if not isinstance(item, dict):
            problems.append(f"player {k}: must be an object; fix: write it like "
                            f"{{\"id\": \"A1\", \"team\": \"offense\", \"at\": [x, y]}}")
            continue
        pid = item.get("id")
        where = f"player '{pid}'" if isinstance(pid, str) else f"player {k}"
        problems.extend(_unknown(item, PLAYER_KEYS, where))
        ok = True
        if not isinstance(pid, str) or not ID_PATTERN.match(pid):
            problems.append(f"{where}: id must be 1-16 letters, digits, '_' or '-' (got {pid!r}); "
                            f"fix: name it like 'A1' or 'D2'")
            ok = False
        elif pid in seen:
            problems.append(f"{where}: the id is used twice; fix: give every player its own id")
            ok = False
        team = item.get("team")
        if team not in TEAMS:
            problems.append(f"{where}: team must be 'offense' or 'defense' (got {team!r}); fix: "
                            f"use offense (red circles) or defense (blue circles)")
            ok = False
        at = _point(item.get("at"))
        if at is None:
            problems.append(f"{where}: 'at' must be the start position [x, y] in metres "
                            f"(got {item.get('at')!r}); fix: give two numbers")
            ok = False
        elif not court.on_court(*at, margin=AT_TOLERANCE):
            problems.append(
                f"{where}: start position ({at[0]:.2f}, {at[1]:.2f}) is off the court (x within "
                f"+-{court.SIDELINE_X}, y from {court.BASELINE_Y} to {court.HALF_COURT_Y}); "
                f"fix: move the circle onto the half court")
            ok = False
        facing = item.get("facing")
        if facing is not None and not _number(facing):
            problems.append(f"{where}: 'facing' must be a heading in degrees (got {facing!r}); "
                            f"fix: a number, counter-clockwise from +x, or leave it out")
            ok = False
        marks = item.get("marks")
        if marks is not None:
            if team == "offense":
                problems.append(f"{where}: only defenders mark a player; fix: remove 'marks'")
                ok = False
            elif not isinstance(marks, str):
                problems.append(f"{where}: 'marks' must be the id of an offensive player "
                                f"(got {marks!r}); fix: write it like \"A1\" or leave it out")
                ok = False
        if isinstance(pid, str):
            seen.add(pid)
        if ok:
            players.append(Player(id=pid, team=team, at=at,
                                  facing=float(facing) if facing is not None else None,
                                  marks=marks))
    # Declared ids, valid or not: a defender marking a player whose own entry is rejected
    # (off the court, bad 'at') must not get a second, misleading "not a player" problem.
    teams = {item["id"]: item.get("team") for item in raw
             if isinstance(item, dict) and isinstance(item.get("id"), str)}
    for p in players:
        if p.marks is not None and teams.get(p.marks) != "offense":
            what = "is not an offensive player" if p.marks in teams else "is not a player"
            problems.append(f"player '{p.id}': marks '{p.marks}', which {what}; fix: name the "
                            f"offensive player this defender guards, or drop 'marks'")
    return players


def _read_path(value: Any, label: str, problems: list[str]) -> tuple[Point, ...] | None:
    if not isinstance(value, list) or len(value) < 2:
        problems.append(f"{label}: 'path' must list at least two [x, y] points; fix: draw the "
                        f"stroke from the player to where it goes")
        return None
    points = [_point(v) for v in value]
    bad = [k for k, p in enumerate(points) if p is None]
    if bad:
        problems.append(f"{label}: path point {bad[0]} is not [x, y] in metres "
                        f"(got {value[bad[0]]!r}); fix: give each point as two numbers")
        return None
    off = [k for k, p in enumerate(points) if not court.on_court(*p, margin=PATH_MARGIN)]
    if off:
        p = points[off[0]]
        problems.append(f"{label}: path point {off[0]} ({p[0]:.2f}, {p[1]:.2f}) is off the "
                        f"court; fix: keep the path on the half court")
        return None
    if all(math.dist(points[0], p) < 1e-9 for p in points[1:]):
        problems.append(f"{label}: the path has no length (all points equal); fix: draw where "
                        f"the player goes")
        return None
    return tuple(points)  # type: ignore[arg-type]


def _read_elements(raw: Any, teams: dict[str, str], problems: list[str]) -> list[Element]:
    if not isinstance(raw, list):
        problems.append("diagram: 'elements' must be a list of element objects (the strokes); "
                        "fix: use [] for a diagram with players only")
        return []
    elements: list[Element] = []
    for k, item in enumerate(raw):
        if not isinstance(item, dict):
            problems.append(f"element {k}: must be an object with a 'type'; fix: write it "
                            f"like {{\"type\": \"move\", \"player\": \"A1\", \"path\": [...]}}")
            continue
        etype = item.get("type")
        if etype not in ELEMENT_TYPES:
            problems.append(f"element {k}: type must be one of {', '.join(ELEMENT_TYPES)} "
                            f"(got {etype!r})")
            continue
        label = f"element {k} ({etype})"
        problems.extend(_unknown(item, ELEMENT_KEYS[etype], label))
        missing = [key for key in REQUIRED_ELEMENT_KEYS[etype] if key not in item]
        if missing:
            problems.append(f"{label}: missing {', '.join(repr(m) for m in missing)}; fix: a "
                            f"{etype} has {', '.join(REQUIRED_ELEMENT_KEYS[etype])}")
            continue
        ok = True
        actor = item["from"] if etype == "pass" else item["player"]
        if actor not in teams:
            role = "passer 'from'" if etype == "pass" else "'player'"
            problems.append(f"{label}: {role} {actor!r} is not a player of the diagram; fix: "
                            f"use one of {', '.join(sorted(teams))}")
            ok = False
        to = on = None
        if etype == "pass":
            to = item["to"]
            if to not in teams:
                problems.append(f"{label}: receiver 'to' {to!r} is not a player of the diagram; "
                                f"fix: end the pass at one of {', '.join(sorted(teams))}")
                ok = False
            elif to == actor:
                problems.append(f"{label}: {actor} passes to itself; fix: end the pass at a "
                                f"teammate")
                ok = False
            elif actor in teams and teams[to] != teams[actor]:
                problems.append(f"{label}: {actor} ({teams[actor]}) passes to {to} "
                                f"({teams[to]}); fix: a pass goes to a teammate")
                ok = False
        if etype == "screen":
            on = item["on"]
            if on not in teams:
                problems.append(f"{label}: 'on' {on!r} is not a player of the diagram; fix: "
                                f"name the defender the screen blocks")
                ok = False
            elif teams[on] != "defense":
                problems.append(f"{label}: 'on' {on!r} is not a defender; a screen blocks a "
                                f"defender. Fix: name a defender")
                ok = False
        path: tuple[Point, ...] = ()
        if etype in PATH_TYPES:
            got = _read_path(item["path"], label, problems)
            if got is None:
                ok = False
            else:
                path = got
        step = item.get("step")
        if step is not None and (isinstance(step, bool) or not isinstance(step, int) or step < 1):
            problems.append(f"{label}: step must be a whole number >= 1 (got {step!r}); fix: "
                            f"number the phases 1, 2, 3 ...")
            ok = False
        if ok:
            elements.append(Element(index=k, type=etype, player=actor, path=path, to=to,
                                    on=on, step=step))
    return elements


def diagram_from_dict(raw: Any, *, source: str = "") -> Diagram:
    """Validate a parsed ``diagram@1`` object and build the model; raises ``DiagramError``."""
    problems: list[str] = []
    if not isinstance(raw, dict):
        raise DiagramError("a diagram must be a JSON object", where=source,
                           problems=["the top level must be an object with format, name, "
                                     "court, players and elements"])
    problems.extend(_unknown(raw, TOP_KEYS, "diagram"))
    fmt = raw.get("format")
    if fmt != FORMAT:
        problems.append(f"diagram: 'format' is {fmt!r}; this reader reads '{FORMAT}'. Fix: set "
                        f"\"format\": \"{FORMAT}\"")
    name = raw.get("name", "")
    if not isinstance(name, str):
        problems.append(f"diagram: 'name' must be text (got {name!r}); fix: put it in quotes")
        name = str(name)
    court_id = raw.get("court", court.COURT_ID)
    if court_id != court.COURT_ID:
        problems.append(f"diagram: court {court_id!r} is not known; version 1 has only "
                        f"'{court.COURT_ID}'")
    players = _read_players(raw.get("players"), problems)
    raw_players = raw.get("players") if isinstance(raw.get("players"), list) else []
    teams = {p["id"]: p.get("team") for p in raw_players
             if isinstance(p, dict) and isinstance(p.get("id"), str)}
    if "elements" in raw:
        elements = _read_elements(raw["elements"], teams, problems)
    else:
        elements = []
        problems.append("diagram: missing 'elements' (use [] for players only)")
    if problems:
        raise _error(name, source, problems)
    diagram = Diagram(name=name, players=tuple(players), elements=tuple(elements),
                      court=court_id, source=source)
    order = time_order(diagram)
    if not order.problems:       # a cycle is reported by analyse(); positions need an order
        problems.extend(path_start_problems(diagram, order.sequences, PATH_START_TOLERANCE))
    if problems:
        raise _error(name, source, problems)
    return diagram


def _error(name: str, source: str, problems: list[str]) -> DiagramError:
    what = f"diagram '{name}'" if name else "the diagram"
    count = f"{len(problems)} problem" + ("s" if len(problems) != 1 else "")
    return DiagramError(f"{what} is not valid ({count})", where=source,
                        hint="fix each problem listed", problems=problems)


def load_diagram(source: str | Path | dict) -> Diagram:
    """Load a diagram from a JSON file path or an already parsed dict."""
    if isinstance(source, dict):
        return diagram_from_dict(source)
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DiagramError(f"cannot read the diagram file: {exc.strerror}", where=str(path),
                           hint="check the path") from exc
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DiagramError(f"not valid JSON: {exc.msg}", where=f"{path}:{exc.lineno}:{exc.colno}",
                           hint="fix the JSON syntax", problems=[f"line {exc.lineno} column "
                                                                  f"{exc.colno}: {exc.msg}"]) from exc
    return diagram_from_dict(raw, source=str(path))
