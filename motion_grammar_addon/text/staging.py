"""Action chains -> a tactics diagram the synthesiser can build (thesis 5.3-5.4).

A script says who does what, to whom and where; a diagram says the same with players,
paths, passes, shots, screens and feints, so text and sketch meet in one model and the same
multi-level MCMC builds the scene under the basketball grammar (a basketball script cannot
make a defender shoot). Each verb's motion label is chosen from P(m|w) (``VerbMapper``)
among the labels its role allows (an interaction needs a label with a partner side), and
the label decides the element:

| label                                   | element                                     |
|-----------------------------------------|---------------------------------------------|
| walk, run, dribble                      | ``move`` along a path to the target         |
| pass                                    | ``pass`` to the object character            |
| shoot, layup, fake_shot(as a shot)      | ``shoot``                                   |
| screen, push, block (with an object)    | ``screen`` on the object (who defends)      |
| guard (with an object)                  | the subject defends and ``marks`` the object|
| feint, pivot_left, pivot_right          | ``feint`` along a short path                |
| idle, hold                              | nothing drawn (standing)                    |

A handover (the object catches what the subject passes, hands, throws or swings to it) is
always ``pass``; a catch no pass explains ("A2 catches the ball and shoots") stands (idle,
hold), never a second shot; outside a ball game (no ids, court places, ball-game verbs or
ball) no shot, feint or dribble. ``Staging.describe_element`` names an element by the words
it came from, so problems found in the diagram can be told in the script's terms.

Places: a ``scene`` mapping (name -> [x, y]) from the user or the Blender scene, then the
court's landmarks (rim, corner, wing, elbow, free throw line, top of the key, baseline,
half court, paint); any other place gets a free spot on the court and a problem saying so.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..tactics import court
from .extract import PLAYER_ID, RECEIVER_PREPS
from .lexicon import Lexicon, Place, canonical_place, load_lexicon
from .mapping import MotionPrior, VerbMapper
from .model import ParsedScript, Problem, ScriptAction, Target, script_problem

log = logging.getLogger(__name__)

MOVE_LABELS = frozenset({"walk", "run", "dribble"})
SHOT_LABELS = frozenset({"shoot", "layup"})
CONTACT_LABELS = frozenset({"screen", "push", "block"})
FEINT_LABELS = frozenset({"feint", "pivot_left", "pivot_right", "fake_shot"})
STILL_LABELS = frozenset({"idle", "hold"})   # catch only as the passive side of a pass
# Labels that need a ball in the player's hands: not for an everyday scene with no ball.
BALL_LABELS = SHOT_LABELS | FEINT_LABELS | {"dribble"}
# Acted with the ball between a catch and the shot or pass (the grammar's Pivot and Fake);
# the diagram has no element for them (a feint element is the feint before a catch), so
# the sampler places them and animate.missing_actions checks the plan has them.
WITH_BALL_LABELS = frozenset({"pivot_left", "pivot_right", "fake_shot"})
PIVOT_LABELS = frozenset({"pivot_left", "pivot_right"})
# Labels a verb may take, by its role in the sentence.
WITH_OBJECT = frozenset({"pass", "guard"}) | CONTACT_LABELS
# (a defender's block or push needs no object: "jumps to block the shot", "fights through")
WITHOUT_OBJECT = MOVE_LABELS | SHOT_LABELS | FEINT_LABELS | STILL_LABELS | {"block", "push"}
STEP_LENGTH = 3.0        # metres walked when a move names no place
FEINT_LENGTH = 1.5
PIVOT_LENGTH = 0.4        # metres of a holder's feint element: a pivot turns in place
# Offensive and defensive spots for characters the script does not place.
OFFENSE_SPOTS = [(0.0, 7.8), (4.6, 5.2), (-4.6, 5.2), (5.8, 0.6), (-5.8, 0.6), (2.0, 9.5)]


def landmarks(side: float, lexicon: Lexicon | None = None) -> dict[str, tuple[float, float]]:
    """Court places by name (the lexicon's, see ``data/text/lexicon.toml``); ``side`` (+1
    the offense's left, -1 its right) picks the corner, wing or elbow."""
    lexicon = lexicon or load_lexicon()
    return {canonical_place(n): p.point(side) for p in lexicon.places.values() for n in p.names}


def read_scene_file(path) -> dict[str, tuple[float, float]]:
    """Named places and character start spots from a JSON file: ``{"door": [3.0, 8.0]}``
    (or ``{"places": {...}}``), court coordinates in metres."""
    import json
    from pathlib import Path

    from ..errors import TextError
    hint = 'write {"door": [3.0, 8.0], "Alice": [0.0, 6.0]}'
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise TextError(f"cannot read the scene: {exc}", where=str(path), hint=hint) from exc
    places = data.get("places", data) if isinstance(data, dict) else None
    if not isinstance(places, dict) or not all(
            isinstance(v, list) and len(v) == 2 and all(isinstance(c, (int, float)) for c in v)
            for v in places.values()):
        raise TextError("the scene must map names to [x, y] in metres", where=str(path),
                        hint=hint)
    return {k: (float(v[0]), float(v[1])) for k, v in places.items()}


@dataclass
class Staging:
    """The diagram built from a script, with the motion chosen for every action."""

    diagram: dict
    choices: list[dict] = field(default_factory=list)    # per action: character, verb, label, p
    steps: list[dict] = field(default_factory=list)      # per action: label, player, place
    problems: list[Problem] = field(default_factory=list)
    places: dict[str, list[float]] = field(default_factory=dict)
    domain: str = "basketball"

    @property
    def gaits(self) -> dict[int, str]:
        """Move element -> the locomotion its verb was mapped to (walk or run)."""
        return {s["element"]: max(("walk", "run"), key=lambda m: s["posterior"].get(m, 0.0))
                for s in self.steps if s.get("element") is not None
                and self.diagram["elements"][s["element"]]["type"] == "move"
                and {"walk", "run"} & set(s.get("posterior") or {})}

    def element_source(self, index: int) -> dict | None:
        """The script words a diagram element was staged from: character, verb, the word as
        written, its sentence (0-based) and the motion label; None for an unknown index."""
        return next((s for s in self.steps if s.get("element") == index), None)

    def describe_element(self, index: int, short: bool = False) -> str | None:
        """How messages name an element in the script's own words:
        ``'shoots' (Jerry's shoot, sentence 3)``; a motion other than the verb is said
        (``'drives' (A1's drive, sentence 1, acted as run)``). ``short`` leaves out
        the word and sentence (for the element a problem is already placed at):
        ``Jerry's shoot``."""
        step = self.element_source(index)
        if step is None:
            return None
        acted = "" if step["motion"] == step["verb"] else f"acted as {step['motion']}"
        implied = f"implied by '{step['word']}'" if step.get("implied") else ""
        what = f"{step['character']}'s {step['verb']}"
        if short:
            notes = ", ".join(n for n in (acted, implied) if n)
            return f"{what} ({notes})" if notes else what
        notes = ", ".join(n for n in (f"sentence {step['sentence'] + 1}", acted, implied) if n)
        word = "" if step.get("implied") else f"'{step['word']}' "
        return f"{word}({what}, {notes})"

    @property
    def f_word_energy(self) -> float:
        """-log f_word = -sum log P(m|w) over the script's actions."""
        return float(-sum(math.log(max(c["p"], 1e-12)) for c in self.choices))


# Verbs only a ball game has (a script with them is one even without ids or court places).
BALL_GAME_VERBS = frozenset({"shoot", "dribble", "dunk", "lay", "layup", "screen", "rebound",
                             "score", "pivot", "feint", "fake"})


# Terminals only a ball game has (a lexicon phrase acted as one makes the script one).
BALL_GAME_TERMINALS = frozenset({"shoot", "layup", "dribble", "screen", "pivot_left",
                                 "pivot_right", "fake_shot"})
# Lexicon places (keys) only a ball court has.
BALL_GAME_PLACES = frozenset({"rim", "paint", "free_throw_line", "corner", "wing", "elbow",
                              "block", "top_of_the_key", "three_point_line", "short_corner",
                              "high_post", "slot"})


def is_basketball(parsed: ParsedScript) -> bool:
    """A ball game: player ids, court places, ball-game verbs ("Sam passes to Mia. Mia
    shoots.") or a ball; otherwise an everyday scene (no shots, feints or dribbles)."""
    names = [c.name for c in parsed.characters]
    lexicon = load_lexicon()
    places = {found[0].key for o in parsed.objects if (found := lexicon.find_place(o))}
    verbs = {a.verb for c in parsed.characters for a in c.actions}
    # a lexicon phrase of the game ("takes one dribble", "drains the jumper")
    phrases = {lexicon.terminal(a.lexeme) for c in parsed.characters for a in c.actions
               if a.lexeme}
    return any(PLAYER_ID.match(n) for n in names) or bool(places & BALL_GAME_PLACES) \
        or bool(verbs & BALL_GAME_VERBS) or bool(phrases & BALL_GAME_TERMINALS) or any(
            re.search(r"\bball\b", s, re.IGNORECASE) for s in parsed.sentences)


class _Stage:
    """Builds the diagram element by element, tracking where each character is."""

    def __init__(self, parsed: ParsedScript, scene: Mapping[str, tuple[float, float]],
                 lexicon: Lexicon | None = None):
        self.parsed = parsed
        self.lexicon = lexicon or load_lexicon()
        self.scene = {canonical_place(k): tuple(map(float, v)) for k, v in scene.items()}
        self.problems: list[Problem] = []
        self.places: dict[str, list[float]] = {}
        self.teams: dict[str, str] = {}
        self.marks: dict[str, str] = {}
        self.position: dict[str, np.ndarray] = {}
        self.elements: list[dict] = []
        self.sides: dict[str, float] = {}          # sided place key -> the side last used
        for name in (t.name for c in parsed.characters for a in c.actions for t in a.targets
                     if not t.is_character):
            found = self.lexicon.find_place(name)   # start spots are placed before the
            if found is not None and found[1] is not None:   # story: its sides said so far
                self.sides.setdefault(found[0].key, found[1])
        self._free = iter([(x, y) for y in (9.0, 3.0, 6.0, 11.0) for x in (-3.5, 3.5, 0.0)])

    def place(self, name: str, near: np.ndarray, sentence: int) -> np.ndarray:
        """Where a named place is: the scene's, a character's spot, the lexicon's court
        place (a sided one on the side the script says, else the side nearest ``near``), or
        a free spot reported as a problem."""
        key = canonical_place(name)
        point = self.scene.get(key)
        if point is None and key in self.parsed_characters:
            point = tuple(self.position[key]) if key in self.position else None
        if point is None:
            found = self.lexicon.find_place(key)
            if found is not None:
                court_place, side = found
                other = bool({"other", "opposite"} & set(key.split()))
                if side is None and court_place.sided and other:
                    # "the other wing": opposite the one the script used last
                    side = -self.sides.get(court_place.key, self._side(court_place, near))
                elif side is None and court_place.sided:
                    side = self._side(court_place, near)
                if court_place.sided:
                    self.sides[court_place.key] = side or 1.0
                point = court_place.point(side or 1.0)
        if point is None:
            point = next(self._free, (0.0, 6.0))
            self.scene[key] = point
            self.problems.append(script_problem(
                sentence, name, f"not in the scene; placed at ({point[0]:.1f}, "
                f"{point[1]:.1f}) on the court", hint="name a court place (the elbow, the "
                "left wing, ...) or add an object of that name to the scene"))
        self.places[name] = [round(point[0], 3), round(point[1], 3)]
        return np.asarray(point, dtype=float)

    def _side(self, court_place: Place, near: np.ndarray) -> float:
        """The side of an unsided "the wing" / "the corner": the side the player is on,
        the offense's left (+x) from the middle (the coaching convention of the blind
        set's writer, tests/data/scripts_blind_README.md)."""
        side = -1.0 if near[0] <= -1.0 else 1.0
        if abs(near[0]) >= 1.0:
            return side
        # from the middle, the side where no one else stands (A1 at the top dribbling "to
        # the wing" must not end on the teammate at one wing)
        others = [p for p in self.position.values() if np.linalg.norm(p - near) > 1e-6]

        def room(s: float) -> float:
            point = np.asarray(court_place.point(s))
            return min((float(np.linalg.norm(point - p)) for p in others), default=math.inf)

        return side if room(side) >= min(room(-side), 2.0) else -side

    @property
    def parsed_characters(self) -> set[str]:
        return {c.name.lower() for c in self.parsed.characters}


PATH_PREPS = frozenset({"to", "toward", "towards", "into", "past", "through", "across",
                        "along", "around", "after", "onto", "up", "down"})


# Labels the lexicon may name for a verb without an object (a feint toward the basket,
# a screen set for a teammate, a defender's block): they need no partner to be staged.
LEXICON_ALONE = FEINT_LABELS | SHOT_LABELS | MOVE_LABELS | {"screen", "block", "push"}


def _allowed(action: ScriptAction, mapper_labels: list[str], handover: bool = False,
             ball_game: bool = True, named: str | None = None) -> list[str]:
    """Labels the action's role allows: a handover (the object catches what the subject
    hands, throws or swings to it) is a pass, whatever GloVe says of the verb; another
    interaction needs a partner side; a verb that goes somewhere ("cuts to the basket") is
    locomotion; a catch no pass explains ("A2 catches the ball and shoots") is standing
    with the ball, never a second shot or pass. Outside a ball game (``ball_game`` False:
    "Peter jumps over the fence") no shot, feint or dribble."""
    if handover and "pass" in mapper_labels:
        return ["pass"]
    lexicon_named = named in mapper_labels and named in LEXICON_ALONE and \
        not action.receives and (ball_game or named not in BALL_LABELS)
    if action.object and not action.passive:
        pool = WITH_OBJECT
    elif action.receives and not action.passive:
        pool = STILL_LABELS
    elif any(t.prep in PATH_PREPS for t in action.targets):
        pool = MOVE_LABELS
    else:
        pool = WITHOUT_OBJECT
    fallback = WITHOUT_OBJECT
    if not ball_game:
        pool, fallback = pool - BALL_LABELS, WITHOUT_OBJECT - BALL_LABELS
    if lexicon_named:
        pool = pool | {named}     # the lexicon names it: "fakes toward the basket" is a feint
    for labels in (pool, fallback, WITHOUT_OBJECT):      # the library may lack some labels
        allowed = [label for label in mapper_labels if label in labels]
        if allowed:
            return allowed
    return []


def handovers(parsed: ParsedScript) -> set[tuple[int, int]]:
    """(sentence, token) of the verbs whose object catches what they hand over: the reader
    gives the receiver a catch on the same verb."""
    return {(a.sentence, a.token) for c in parsed.characters for a in c.actions
            if a.passive and a.verb == "catch"}


def choose_labels(parsed: ParsedScript, mapper: VerbMapper,
                  priors: Mapping[str, MotionPrior] | None = None,
                  rng: np.random.Generator | None = None,
                  ) -> dict[tuple[str, int], tuple[str, float, np.ndarray, list[str]]]:
    """Per (character, action index): (label, P(label|verb), posterior, labels) from the
    posterior restricted to the labels the action's role allows; the most probable label,
    or one drawn from the posterior when ``rng`` is given (the Q_w relabelling jump)."""
    out = {}
    handed = handovers(parsed)
    ball_game = is_basketball(parsed)
    for character in parsed.characters:
        prior = (priors or {}).get(character.name)
        for k, action in enumerate(character.actions):
            if action.passive:
                continue
            allowed = _allowed(action, mapper.labels,
                               handover=bool(action.object) and
                               (action.sentence, action.token) in handed,
                               ball_game=ball_game, named=mapper.meant(action.phrase))
            mapping = mapper.map(action.phrase, prior)
            idx = [mapper.labels.index(l) for l in allowed]
            post = mapping.posterior[idx]
            post = post / post.sum()
            pick = int(rng.choice(len(idx), p=post)) if rng is not None else int(np.argmax(post))
            out[(character.name, k)] = (allowed[pick], float(post[pick]), post, allowed)
    return out


def stage_script(parsed: ParsedScript, mapper: VerbMapper,
                 scene: Mapping[str, tuple[float, float]] | None = None,
                 labels: Mapping[tuple[str, int], tuple] | None = None,
                 name: str = "Script") -> Staging:
    """The diagram for a parsed script (see the module docstring)."""
    labels = labels if labels is not None else choose_labels(parsed, mapper)
    stage = _Stage(parsed, scene or {})
    _assign_teams(stage, parsed, labels)
    _start_spots(stage, parsed)
    players = [{"id": _player_id(c.name), "team": stage.teams[c.name],
                "at": [round(float(v), 3) for v in stage.position[c.name]]}
               for c in parsed.characters]
    for p, c in zip(players, parsed.characters):
        if c.name in stage.marks:
            p["marks"] = _player_id(stage.marks[c.name])
    choices, steps = _stage_actions(stage, parsed, labels)
    _mark_with_ball_stretches(steps, stage.elements)
    stage.problems += _rebound_problems(parsed, steps, stage.elements)
    diagram = {"format": "motion-grammar/diagram@1", "name": name, "court": "fiba-half",
               "players": players, "elements": stage.elements}
    return Staging(diagram, choices, steps, stage.problems, stage.places,
                   "basketball" if is_basketball(parsed) else "everyday")


def _assign_teams(stage: _Stage, parsed: ParsedScript, labels: Mapping) -> None:
    """Teams: defenders by id (D1) or by role (guards someone, is screened or pushed), and
    whom each defender marks."""
    for character in parsed.characters:
        team = stage.lexicon.roles.get(character.name.lower(), "offense")
        if re.match(r"^D\d", character.name):
            team = "defense"
        stage.teams[character.name] = team
    for (who, k), (label, *_rest) in labels.items():
        action = parsed.character(who).actions[k]
        if label == "guard" and action.object:
            stage.teams[who] = "defense"
            stage.marks[who] = action.object
        elif label in CONTACT_LABELS and action.object:
            if stage.teams[who] == "defense":        # "D4 boxes out the center"
                stage.marks.setdefault(who, action.object)
            else:
                stage.teams[action.object] = "defense"


def _start_spots(stage: _Stage, parsed: ParsedScript) -> None:
    """Start spots: named in the scene, where the script first places a character, else
    standard offensive spots, defenders between their mark and the rim."""
    spots = iter(OFFENSE_SPOTS)
    for character in parsed.characters:
        key = canonical_place(character.name)
        first = _start_place(character.actions) or _placed_by_others(parsed, character.name)
        if key in stage.scene:
            stage.position[character.name] = np.asarray(stage.scene[key], float)
        elif first is not None:       # "passes to A2 at the right elbow": A2 stands there
            sentence = character.actions[0].sentence if character.actions else 0
            stage.position[character.name] = stage.place(first.name, np.zeros(2), sentence)
        elif stage.teams[character.name] == "offense":
            stage.position[character.name] = np.asarray(next(spots, (0.0, 9.0)), float)
    for character in parsed.characters:
        if character.name not in stage.position:
            stage.position[character.name] = _defender_spot(stage, parsed, character.name)
    _spread(stage, [c.name for c in parsed.characters])


def _defender_spot(stage: _Stage, parsed: ParsedScript, name: str) -> np.ndarray:
    """Between the marked player (``Dk`` marks ``Ak``, else the first offensive player) and
    the rim; two defenders on one player ("D3 and D4 trap him") side by side."""
    partner = "A" + name[1:] if re.match(r"^D\d", name) else None
    mark = stage.marks.get(name) or (partner if partner in stage.position else None) or next(
        (c.name for c in parsed.characters if stage.teams[c.name] == "offense"), None)
    at = stage.position.get(mark, np.array([0.0, 6.0]))
    toward_rim = -at / max(np.linalg.norm(at), 1e-6)
    sharing = sum(1 for d, m in stage.marks.items() if m == mark and d in stage.position
                  and d != name)
    side = np.array([-toward_rim[1], toward_rim[0]]) * 0.9 * (1 if sharing % 2 else -1) \
        * bool(sharing or sum(m == mark for m in stage.marks.values()) > 1)
    return at + 1.2 * toward_rim + side


def _stage_actions(stage: _Stage, parsed: ParsedScript,
                   labels: Mapping) -> tuple[list[dict], list[dict]]:
    """Elements in script order (sentence, then the reader's order within it): per action
    its choice (verb, label, P) and its step (what was staged from which words)."""
    timeline = sorted(((a.sentence, a.order, c.name, k) for c in parsed.characters
                       for k, a in enumerate(c.actions) if not a.passive))
    choices, steps = [], []
    for i, (sentence, _order, who, k) in enumerate(timeline):
        action = parsed.character(who).actions[k]
        label, p, post, allowed_labels = labels[(who, k)]
        choices.append({"character": who, "verb": action.phrase, "label": label,
                        "p": round(p, 6), "sentence": sentence})
        for mover, target in _places_to_reach(parsed, who, action, label):
            move = _move_to(stage, mover, target, sentence)
            if move is not None:       # "at the top of the key she passes": she goes there
                stage.elements.append(move)
        ahead = _next_place(parsed, timeline[i + 1:], who) if label in MOVE_LABELS else None
        element = _element_for(stage, who, action, label, ahead)
        if element is not None:
            stage.elements.append(element)
        place = next((stage.places[t.name] for t in action.targets
                      if not t.is_character and t.name in stage.places), None)
        steps.append({"label": f"{who} {action.phrase}", "player": _player_id(who),
                      "character": who, "verb": action.phrase, "motion": label,
                      "word": action.word or action.verb, "sentence": sentence,
                      "implied": action.implied, "place": place,
                      "element": len(stage.elements) - 1 if element is not None else None,
                      "posterior": dict(zip(allowed_labels, map(float, post))),
                      "key": [who, k], "token": action.token,
                      "at": [round(float(v), 3) for v in stage.position[who]],
                      "object_at": [round(float(v), 3) for v in stage.position[action.object]]
                      if action.object in stage.position else None})
    return choices, steps


def _next_place(parsed: ParsedScript, later: list[tuple], who: str) -> Target | None:
    """The place where the script next puts ``who``: its own next action's ("... and
    shoots from the corner", a catch "on the left wing") or one done on it ("trap him at
    half court"); None when its next own action goes somewhere by itself."""
    for _sentence, _order, name, k in later:
        action = parsed.character(name).actions[k]
        if name != who and action.object != who:
            continue
        if name == who and any(t.prep in PATH_PREPS for t in action.targets):
            return None
        side = action
        if name != who:     # the receiver's catch "on the left wing", not the passer's place
            side = next((a for a in parsed.character(who).actions if a.passive
                         and a.sentence == action.sentence and a.token == action.token),
                        action)
        here = next((t for t in side.targets if t.prep in START_PREPS
                     and not t.is_character), None)
        if here is not None:
            return here
    return None


def _mark_with_ball_stretches(steps: list[dict], elements: list[dict]) -> None:
    """A pivot or pump fake with the ball happens before the holder's next pass or shot:
    ``before_element`` is that element (None: at the end of the player's part), where
    ``factors.WithBallFactor`` asks the sampler for the terminal."""
    for k, step in enumerate(steps):
        if step["motion"] not in WITH_BALL_LABELS:
            continue
        if step["motion"] in PIVOT_LABELS and step.get("element") is not None:
            # its own feint element, anchored on a pivot: the pivot's side is asked there
            step["before_element"] = step["element"]
            continue
        step["before_element"] = next(
            (s["element"] for s in steps[k + 1:] if s["player"] == step["player"]
             and s.get("element") is not None
             and (elements[s["element"]]["type"] == "shoot"
                  or elements[s["element"]].get("from") == step["player"])), None)


REBOUND_HINT = ("the diagram cannot say it yet: a shot ends the ball (one holder at a time) "
                "and no element catches a free ball; end the script with the shot, or start "
                "a new script with the rebounder holding the ball")


def _rebound_problems(parsed: ParsedScript, steps: list[dict],
                      elements: list[dict]) -> list[Problem]:
    """A reception no pass explains after a shot ("takes a shot ..., but the center grabs
    the rebound") is a rebound: the ball is free after the shot and the rebounder catches
    it. The diagram's one-holder check has no free ball (a shot ends it), so the play is
    refused; this says why in the script's words instead of "two ball holders"."""
    out, shot = [], False
    for step in steps:
        element = elements[step["element"]] if step.get("element") is not None else None
        action = parsed.character(step["character"]).actions[step["key"][1]]
        if shot and action.receives and step["motion"] in STILL_LABELS:
            out.append(script_problem(
                step["sentence"], step["word"], f"{step['character']}'s rebound after the "
                "shot cannot be staged", hint=REBOUND_HINT, severity="error"))
        shot = shot or (element is not None and element["type"] == "shoot")
    return out


START_PREPS = frozenset({"at", "on", "in", "from", "under", "near", "inside"})


def _start_place(actions: list[ScriptAction]) -> Target | None:
    """The place a character's first action happens at ("catches it on the left block",
    "passes to A2 at the right elbow"), where the character starts; None for a move."""
    for action in actions:
        if any(t.prep in PATH_PREPS for t in action.targets):
            return None                 # goes somewhere first
        here = next((t for t in action.targets if t.prep in START_PREPS
                     and not t.is_character), None)
        if here is not None:
            return here
    return None


def _placed_by_others(parsed: ParsedScript, name: str) -> Target | None:
    """Where another character's action says ``name`` stands: "runs back to Leo at the
    right elbow", "D1 and D2 trap him at half court" (a place beside the character the
    action goes to or is done on), unless ``name``'s own actions go somewhere first."""
    if any(t.prep in PATH_PREPS for a in parsed.character(name).actions for t in a.targets):
        return None
    for character in parsed.characters:
        for action in character.actions:
            if character.name == name or action.passive or (action.object != name and not any(
                    t.is_character and t.name == name for t in action.targets)):
                continue
            here = next((t for t in action.targets if t.prep in START_PREPS
                         and not t.is_character), None)
            if here is not None:
                return here
    return None


REACH_DISTANCE = 1.5     # metres: farther than this from a place an action happens at, go


def _places_to_reach(parsed: ParsedScript, who: str, action: ScriptAction,
                     label: str) -> list[tuple[str, Target]]:
    """Where characters must stand for this action: the actor at the place it happens at
    ("shoots from the corner", "passes at the top of the key"), and for a pass the
    receiver where it catches ("to Jordan on the left wing")."""
    out = []
    if label not in MOVE_LABELS:
        here = next((t for t in action.targets if t.prep in START_PREPS
                     and not t.is_character), None)
        if here is not None:
            out.append((who, here))
    if label == "pass" and action.object:
        catch = next((a for a in parsed.character(action.object).actions if a.passive
                      and a.verb == "catch" and a.token == action.token
                      and a.sentence == action.sentence), None)
        there = next((t for t in (catch.targets if catch else [])
                      if t.prep in RECEIVER_PREPS and not t.is_character), None)
        if there is not None:
            out.append((action.object, there))
    return out


def _move_to(stage: _Stage, who: str, target: Target, sentence: int) -> dict | None:
    here = stage.position[who]
    end = stage.place(target.name, here, sentence)
    if np.linalg.norm(end - here) <= REACH_DISTANCE:
        return None
    stage.position[who] = end
    return {"type": "move", "player": _player_id(who), "path": _path_around(stage, who, here,
                                                                             end)}


def _screen_for(stage: _Stage, who: str, action: ScriptAction) -> dict | None:
    """"sets a pick for Ivy" names no defender: the screen is set on the defender who marks
    Ivy, if one is in the scene, else it is a move to beside Ivy (the screener stands there;
    the diagram has no screen without a defender, and a problem says so)."""
    teammate = next((t.name for t in action.targets if t.is_character and t.prep == "for"),
                    None)
    here = stage.position[who]
    defender = next((d for d, m in stage.marks.items() if m == teammate), None)
    if defender is not None:
        other = stage.position[defender]
        gap = here - other
        end = other + 0.7 * gap / max(np.linalg.norm(gap), 1e-6)
        stage.position[who] = end
        return {"type": "screen", "player": _player_id(who), "path": _path(here, end),
                "on": _player_id(defender)}
    if teammate is None or teammate not in stage.position:
        return None
    mate = stage.position[teammate]
    end = mate + 1.0 * (np.zeros(2) - mate) / max(np.linalg.norm(mate), 1e-6)
    stage.problems.append(script_problem(
        action.sentence, action.word, f"no defender to screen for {teammate}; {who} moves "
        f"beside {teammate} instead", hint=f"name the defender: 'sets a screen on D1 for "
        f"{teammate}'"))
    if np.linalg.norm(end - here) < 0.5:
        return None
    stage.position[who] = end
    return {"type": "move", "player": _player_id(who), "path": _path(here, end)}


MIN_START_GAP = 1.0      # metres between two players' start spots


def _spread(stage: _Stage, names: list[str]) -> None:
    """Players told to start at one spot ("A1 and A2 ... at the top of the key") stand
    side by side instead of inside each other."""
    placed: list[np.ndarray] = []
    for name in names:
        at = stage.position[name]
        for _ in range(4):
            if all(np.linalg.norm(at - p) >= MIN_START_GAP for p in placed):
                break
            toward_rim = -at / max(np.linalg.norm(at), 1e-6)
            at = at + 1.2 * np.array([-toward_rim[1], toward_rim[0]])
        stage.position[name] = at
        placed.append(at)


def _player_id(name: str) -> str:
    """Diagram ids are 1-16 letters, digits, ``_`` or ``-``."""
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name)[:16] or "P"


def _target(stage: _Stage, who: str, action: ScriptAction) -> np.ndarray | None:
    here = stage.position[who]
    for target in action.targets:
        if target.prep in PATH_PREPS | {"at", "near", "by"}:
            if target.is_character:
                other = stage.position.get(target.name)
                if other is not None:
                    return other + 0.8 * (here - other) / max(np.linalg.norm(here - other), 1e-6)
            else:
                return stage.place(target.name, here, action.sentence)
    return None


def _path(start: np.ndarray, end: np.ndarray) -> list[list[float]]:
    mid = (start + end) / 2
    return [[round(float(v), 3) for v in pt] for pt in (start, mid, end)]


CLEARANCE = 1.2          # metres a moving player keeps from where the others stand
MAX_BEND = 3.0           # metres the middle of a path may go aside


def _path_around(stage: _Stage, who: str, start: np.ndarray,
                 end: np.ndarray) -> list[list[float]]:
    """A move's path bent around the players standing on its straight line ("A2 cuts to
    the basket" past the screened defender between A2 and the rim): the middle point goes
    aside, on the side of the line the nearest such player is not on, far enough to clear
    it."""
    gap = end - start
    length = float(np.linalg.norm(gap))
    if length < 1e-6:
        return _path(start, end)
    along, normal = gap / length, np.array([-gap[1], gap[0]]) / length
    bend, sign = 0.0, 1.0
    for name, at in stage.position.items():
        u = float(np.dot(at - start, along))
        # a defender the script has on this player goes with it ("D3 and D4 trap him")
        if name == who or stage.marks.get(name) == who or not 0.3 <= u <= length - 0.3 or \
                np.linalg.norm(at - end) < CLEARANCE:
            continue
        side = float(np.dot(at - start, normal))
        # the path through the bent middle point is aside by bend * u / (length / 2) there
        need = (CLEARANCE - abs(side)) * (length / 2) / min(u, length - u)
        if abs(side) < CLEARANCE and need > bend:
            bend, sign = need, (1.0 if side >= 0 else -1.0)
    if bend == 0.0:
        return _path(start, end)
    mid = (start + end) / 2 - normal * sign * min(bend, MAX_BEND)
    if not court.on_court(*mid, margin=0.5):
        # along the baseline: bend the other way, or keep the middle on the court
        other = (start + end) / 2 + normal * sign * min(bend, MAX_BEND)
        mid = other if court.on_court(*other, margin=0.5) else np.clip(
            mid, [-court.SIDELINE_X, court.BASELINE_Y], [court.SIDELINE_X, court.HALF_COURT_Y])
    return [[round(float(v), 3) for v in pt] for pt in (start, mid, end)]


def _pivot_for(stage: _Stage, who: str) -> dict | None:
    """A pivot or pump fake with the ball is the diagram's feint element ("a feint or rapid
    pivot"), which the sampler anchors on pivot_left|pivot_right for the holder; a pump
    fake follows that pivot in the grammar (Pivot -> PivotL Fake), asked for by
    ``factors.WithBallFactor``. One element per stretch with the ball: a second pivot
    before the next pass, shot or dribble would need a dribble in between (the grammar's
    Dribble -> Dribbles Pivot), so it is asked for by the factor alone."""
    pid = _player_id(who)
    last = next((e for e in reversed(stage.elements) if pid in (
        e.get("player"), e.get("from"), e.get("to"))), None)
    if last is not None and last["type"] == "feint" and last["player"] == pid:
        return None
    here = stage.position[who]
    end = _forward(stage, who, PIVOT_LENGTH)
    stage.position[who] = end
    return {"type": "feint", "player": pid, "path": _path(here, end)}


def _forward(stage: _Stage, who: str, length: float) -> np.ndarray:
    here = stage.position[who]
    direction = -here / max(np.linalg.norm(here), 1e-6)          # toward the rim
    end = here + direction * min(length, max(np.linalg.norm(here) - 1.2, 0.5))
    return end


def _element_for(stage: _Stage, who: str, action: ScriptAction, label: str,
                 ahead: Target | None = None) -> dict | None:
    """The element acting one action (None: nothing drawn); ``ahead`` is where the script
    next places a character that moves without a place ("brings the ball up ... D1 and D2
    trap him at half court": up to half court)."""
    pid = _player_id(who)
    here = stage.position[who]
    if label in MOVE_LABELS:
        end = _target(stage, who, action)
        if end is None and ahead is not None:
            end = stage.place(ahead.name, here, action.sentence)
        if end is None:
            end = _forward(stage, who, STEP_LENGTH)
        if np.linalg.norm(end - here) < 0.5:
            return None
        stage.position[who] = end
        return {"type": "move", "player": pid, "path": _path_around(stage, who, here, end)}
    if label == "pass" and action.object:
        return {"type": "pass", "from": pid, "to": _player_id(action.object)}
    if label in SHOT_LABELS:
        return {"type": "shoot", "player": pid}
    if label == "screen" and not action.object:
        return _screen_for(stage, who, action)
    if label in CONTACT_LABELS and stage.teams.get(who) == "defense":
        return None      # a defender's push or block: the grammar's defence, on its mark
    if label in CONTACT_LABELS and action.object:
        other = stage.position[action.object]
        gap = here - other
        end = other + 0.7 * gap / max(np.linalg.norm(gap), 1e-6)
        stage.position[who] = end
        return {"type": "screen", "player": pid, "path": _path(here, end),
                "on": _player_id(action.object)}
    if label in WITH_BALL_LABELS:
        return _pivot_for(stage, who)
    if label in FEINT_LABELS:
        # a feint is a step or two toward where it points ("fakes toward the basket"), not
        # a run there: the player comes back or goes on with the next element
        toward = _target(stage, who, action)
        if toward is None or np.linalg.norm(toward - here) < 0.5:
            end = _forward(stage, who, FEINT_LENGTH)
        else:
            gap = toward - here
            end = here + gap * min(1.0, FEINT_LENGTH / float(np.linalg.norm(gap)))
        stage.position[who] = end
        return {"type": "feint", "player": pid, "path": _path(here, end)}
    return None
