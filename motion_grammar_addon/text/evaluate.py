"""Extraction accuracy of the script reader against scripts with expected action chains.

Each expected action is ``[verb, object, [[prep, target], ...]]`` under its character. An
expected action counts per field (character, verb, object, targets) when the reader produced
an action at the same position of the same character's chain with that field equal.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .extract import extract_script
from .model import ParsedScript

FIELDS = ("character", "verb", "object", "targets")


def chains(parsed: ParsedScript) -> dict[str, list[list[Any]]]:
    """The reader's chains in the expectation format (characters with no action left out)."""
    return {c.name: [[a.verb, a.object, [[t.prep, t.name] for t in a.targets]]
                     for a in c.actions]
            for c in parsed.characters if c.actions}


@dataclass
class Accuracy:
    scripts: int = 0
    exact_scripts: int = 0
    actions: int = 0
    correct: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FIELDS, 0))
    spurious_actions: int = 0
    mismatches: list[tuple[str, dict, dict]] = field(default_factory=list)

    def rate(self, name: str) -> float:
        return self.correct[name] / self.actions if self.actions else 1.0

    def table(self) -> str:
        rows = [f"scripts {self.scripts}, exactly right {self.exact_scripts}",
                f"expected actions {self.actions}, spurious actions {self.spurious_actions}"]
        rows += [f"{name:<10} {self.rate(name):6.1%}" for name in FIELDS]
        return "\n".join(rows)


def evaluate(path: Path, nlp: Any | None = None) -> Accuracy:
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    acc = Accuracy()
    for script in data["scripts"]:
        got = chains(extract_script(script["text"], nlp=nlp))
        want = script["expect"]
        acc.scripts += 1
        if got == want:
            acc.exact_scripts += 1
        else:
            acc.mismatches.append((script["text"], got, want))
        for name, expected in want.items():
            produced = got.get(name, [])
            for k, action in enumerate(expected):
                acc.actions += 1
                if k >= len(produced):
                    continue
                acc.correct["character"] += 1
                acc.correct["verb"] += produced[k][0] == action[0]
                acc.correct["object"] += produced[k][1] == action[1]
                acc.correct["targets"] += produced[k][2] == action[2]
        acc.spurious_actions += sum(max(0, len(v) - len(want.get(n, []))) for n, v in got.items())
    return acc


# --------------------------------------------------------------------------- annotated sets
# The blind-written sets (tests/data/scripts_blind_*.json, format in scripts_blind_README.md):
# each action is (character, terminal, object, place) in story order.
PLACE_TOLERANCE = 1.6      # metres between the annotated spot and where the action happens
# Where an annotated set puts a pass (its top-level "pass_place"): "thrower" (the first
# writer, scripts_blind_README.md: the passer's spot, named only when the text says where
# the pass is made) or "receiver" (the second writer, scripts_blind_fresh_README.md: the
# receiver's spot when the pass's sentence names it, else the thrower's if it names that).
PASS_PLACES = ("thrower", "receiver")
NUMBER_WORDS = frozenset("one two three four five both".split())


def character_key(name: str | None) -> str | None:
    """"the point guard" -> "point guard", "two defenders" -> "defender": the annotation's
    keys and the reader's names compared alike."""
    if name is None:
        return None
    words = [w for w in name.lower().split() if w not in {"the", "a"} | NUMBER_WORDS]
    if words and len(words[-1]) > 3 and words[-1].endswith("s") and not name[:1].isupper():
        words[-1] = words[-1][:-1]
    return " ".join(words)


def produced_actions(parsed: ParsedScript, staging: Any, labels: dict,
                     pass_place: str = "thrower") -> list[dict]:
    """The reader's actions as the annotation states them: active actions with the label
    staged for them, and the catches passes imply; where each happens (the character's
    staged spot; for a pass under the "receiver" convention the receiver's spot when the
    reader put the catch at a named place)."""
    if pass_place not in PASS_PLACES:
        raise ValueError(f"pass_place {pass_place!r}: use one of {PASS_PLACES}")
    steps = {tuple(s["key"]): s for s in staging.steps}
    placed_catches = {(a.sentence, a.token) for c in parsed.characters for a in c.actions
                      if a.passive and a.verb == "catch"
                      and any(not t.is_character for t in a.targets)}
    defenders = {p["id"] for p in staging.diagram["players"] if p["team"] == "defense"}
    by_token: dict[tuple, dict] = {}
    for s in staging.steps:     # the pass, not the layup its words imply ("for the layup")
        by_token.setdefault((s["sentence"], s["token"]), s)
    out = []
    for character in parsed.characters:
        for k, action in enumerate(character.actions):
            if action.passive and action.verb != "catch":
                continue            # a screen's pushed side is not a described action
            if action.passive:
                step = by_token.get((action.sentence, action.token))
                at = step.get("object_at") if step else None
                terminal = "catch"
            else:
                step = steps.get((character.name, k))
                at = step.get("at") if step else None
                terminal = labels[(character.name, k)][0]
            obj = action.object
            if action.receives and not action.passive:
                terminal = "catch"     # a reception no pass explains (a rebound), held
            if obj is None and terminal in {"run", "block", "push", "guard"} and \
                    step is not None and step["player"] in defenders:
                # the annotation's object of a defender's run/block: who it goes at
                obj = next((t.name for t in action.targets if t.is_character), None)
            if obj is None and terminal == "screen" and step is not None and \
                    step.get("element") is not None:
                # "sets a pick for Sam": the scene's screen is on Sam's defender
                obj = staging.diagram["elements"][step["element"]].get("on")
            if terminal == "guard" and step is not None and step.get("object_at"):
                at = step["object_at"]      # a defender guards where the mark is
            if terminal == "pass" and pass_place == "receiver" and step is not None and \
                    step.get("object_at") and (action.sentence, action.token) in placed_catches:
                at = step["object_at"]      # "swings it to Jordan on the left wing"
            out.append({"character": character_key(character.name), "terminal": terminal,
                        "object": character_key(obj), "at": at,
                        "sentence": action.sentence, "word": action.word})
    return out


def _right(want: dict, got: dict) -> dict[str, bool]:
    place = want.get("place")
    place_ok = place is None or (got["at"] is not None and math.dist(
        place["xy"], got["at"]) <= PLACE_TOLERANCE)
    return {"terminal": want["terminal"] == got["terminal"],
            "object": character_key(want.get("object")) == got["object"], "place": place_ok}


def _align(want: list[dict], got: list[dict]) -> list[tuple[dict, dict | None]]:
    """Expected actions of one character paired with the reader's (longest common
    subsequence by terminal, so one extra or missing action does not shift the rest)."""
    n, m = len(want), len(got)
    best = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n - 1, -1, -1):
        for j in range(m - 1, -1, -1):
            score = sum(_right(want[i], got[j]).values()) + 1 \
                if want[i]["terminal"] == got[j]["terminal"] else 0
            best[i][j] = max(best[i + 1][j], best[i][j + 1],
                             best[i + 1][j + 1] + score if score else 0)
    pairs, i, j = [], 0, 0
    while i < n:
        if j < m and want[i]["terminal"] == got[j]["terminal"] and best[i][j] == \
                best[i + 1][j + 1] + sum(_right(want[i], got[j]).values()) + 1:
            pairs.append((want[i], got[j]))
            i, j = i + 1, j + 1
        elif j < m and best[i][j] == best[i][j + 1]:
            j += 1
        else:
            pairs.append((want[i], None))
            i += 1
    return pairs


@dataclass
class ScriptScore:
    id: str
    expected: int
    right: int
    spurious: int
    fields: dict[str, int]
    misses: list[str]

    @property
    def all_right(self) -> bool:
        return self.right == self.expected and self.spurious == 0


def score_script(script: dict, parsed: ParsedScript, staging: Any, labels: dict,
                 pass_place: str = "thrower") -> ScriptScore:
    """How many of a script's annotated actions the reader got right in every field."""
    got = produced_actions(parsed, staging, labels, pass_place)
    fields = dict.fromkeys(("character", "terminal", "object", "place"), 0)
    right, misses, used = 0, [], 0
    for name in dict.fromkeys(character_key(a["character"]) for a in script["actions"]):
        want = [dict(a, character=name) for a in script["actions"]
                if character_key(a["character"]) == name]
        mine = [g for g in got if g["character"] == name]
        for w, g in _align(want, mine):
            if g is None:
                misses.append(f"{name}: missing {w['terminal']} ('{w['words']}')")
                continue
            used += 1
            ok = _right(w, g)
            fields["character"] += 1
            for key, value in ok.items():
                fields[key] += value
            if all(ok.values()):
                right += 1
            else:
                misses.append(f"{name}: {w['terminal']} ('{w['words']}') wrong "
                              f"{[k for k, v in ok.items() if not v]}: object {g['object']}, "
                              f"at {g['at']}")
    spurious = len(got) - used
    if spurious:
        misses.append(f"{spurious} action(s) the annotation does not have")
    return ScriptScore(script["id"], len(script["actions"]), right, spurious, fields, misses)


@dataclass
class AnnotatedScore:
    scripts: list[ScriptScore] = field(default_factory=list)
    feasible: dict[str, bool] = field(default_factory=dict)

    @property
    def expected(self) -> int:
        return sum(s.expected for s in self.scripts)

    @property
    def right(self) -> int:
        return sum(s.right for s in self.scripts)

    def rate(self) -> float:
        return self.right / self.expected if self.expected else 1.0

    def complete_and_feasible(self) -> int:
        """Scripts read with every action right and (when animated) a feasible scene."""
        return sum(s.all_right and self.feasible.get(s.id, True) for s in self.scripts)

    def table(self) -> str:
        fields = {k: sum(s.fields[k] for s in self.scripts) for k in self.scripts[0].fields} \
            if self.scripts else {}
        rows = [f"scripts {len(self.scripts)}, every action right "
                f"{sum(s.all_right for s in self.scripts)}"
                + (f", feasible {sum(self.feasible.values())}, feasible with every action "
                   f"right {self.complete_and_feasible()}" if self.feasible else ""),
                f"actions {self.expected}, right in all fields {self.right} ({self.rate():.1%}),"
                f" extra {sum(s.spurious for s in self.scripts)}"]
        rows += [f"  {k:<10} {v / max(self.expected, 1):6.1%}" for k, v in fields.items()]
        return "\n".join(rows)


def evaluate_annotated(path: Path, mapper: Any, library: Any = None, nlp: Any = None,
                       time_limit: float = 3.0) -> AnnotatedScore:
    """Score the reader (and, with ``library``, the animated scene's feasibility) on an
    annotated set; the reader's labels are those the staging chooses."""
    from .staging import choose_labels, stage_script
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    out = AnnotatedScore()
    for script in data["scripts"]:
        parsed = extract_script(script["text"], nlp=nlp)
        labels = choose_labels(parsed, mapper)
        staging = stage_script(parsed, mapper, labels=labels)
        out.scripts.append(score_script(script, parsed, staging, labels,
                                        data.get("pass_place", "thrower")))
        if library is not None:
            from ..errors import MotionGrammarError
            from .animate import animate_script
            try:
                result = animate_script(script["text"], library, mapper=mapper, seed=0,
                                        time_limit=time_limit, relabel_jumps=0, parsed=parsed)
                out.feasible[script["id"]] = result.feasible and not result.missing
            except MotionGrammarError:
                out.feasible[script["id"]] = False
    return out
