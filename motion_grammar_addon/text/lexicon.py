"""The basketball lexicon: verbs -> grammar terminals, light-verb phrases, court places with
court coordinates, and role nouns, read from one TOML data file a user can extend.

The shipped file is ``motion_grammar_addon/data/text/lexicon.toml`` (its comments say what
each table means); ``$MOTION_GRAMMAR_LEXICON`` or an explicit path picks another one.
"""

from __future__ import annotations

import functools
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import TextError

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "text" / "lexicon.toml"
LEXICON_ENV = "MOTION_GRAMMAR_LEXICON"
SIDES = {"left": 1.0, "right": -1.0}
TERMINALS = frozenset({"block", "catch", "dribble", "fake_shot", "feint", "guard", "hold",
                       "idle", "layup", "pass", "pivot_left", "pivot_right", "push", "run",
                       "screen", "shoot", "walk"})


def canonical_place(name: str) -> str:
    """"the free-throw line" -> "free throw line": case, "the" and hyphens do not matter."""
    return re.sub(r"[\s\-]+", " ", re.sub(r"\bthe\b", " ", name.lower())).strip()


@dataclass(frozen=True)
class Place:
    """A court place: ``at`` on the offense's left (+x) when ``sided``."""

    key: str
    names: tuple[str, ...]
    at: tuple[float, float]
    sided: bool = False

    def point(self, side: float = 1.0) -> tuple[float, float]:
        return (self.at[0] * side, self.at[1]) if self.sided else self.at


@dataclass(frozen=True)
class Phrase:
    """A head verb (any of ``heads``) with one dependent from each set of ``deps`` (a
    direct dependent, or anywhere below the head when ``within``: "takes one dribble",
    where the parser hangs "dribble" on "one")."""

    heads: tuple[str, ...]
    deps: tuple[tuple[str, ...], ...]
    action: str
    within: bool = False


@dataclass(frozen=True)
class Lexicon:
    verbs: dict[str, str]
    phrases: tuple[Phrase, ...]
    norms: dict[str, str]
    places: dict[str, Place]
    roles: dict[str, str]
    retag: tuple[str, ...] = ()
    path: Path | None = None
    _names: dict[str, Place] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for place in self.places.values():
            for name in place.names:
                self._names.setdefault(canonical_place(name), place)

    def place_names(self) -> list[str]:
        """Every way a script may say a place, sides included ("left wing"), as written
        (lower case, "top of the key"), longest first."""
        names = set()
        for place in self.places.values():
            for name in place.names:
                for written in {name.lower(), re.sub(r"[\s\-]+", " ", name.lower())}:
                    names.add(written)
                    if place.sided:
                        names.update(f"{side} {written}" for side in SIDES)
        return sorted(names, key=lambda n: (-len(n.split()), n))

    def find_place(self, name: str) -> tuple[Place, float | None] | None:
        """The place a name says and the side it names (+1 left, -1 right, None: unsaid);
        also the last word alone ("the far left wing" -> wing, left)."""
        key = canonical_place(name)
        words = key.split()
        side = next((SIDES[w] for w in words if w in SIDES), None)
        bare = " ".join(w for w in words if w not in set(SIDES) | {"far", "near", "weak", "strong",
                                                             "side", "opposite", "other"}) or key
        for candidate in (key, bare, bare.split()[-1] if bare else key):
            if candidate in self._names:
                return self._names[candidate], side
        return None

    def terminal(self, phrase: str) -> str | None:
        """The terminal a verb or "verb particle" is acted as, if the lexicon says."""
        return self.verbs.get(phrase.lower())

    def verb_forms(self) -> set[str]:
        """Third-person forms of the lexicon's one-word verbs ("shoots", "passes",
        "curls"), which the small parser tends to tag as plural nouns."""
        forms = set()
        for verb in [*self.verbs, *self.retag]:
            head = verb.split()[0]
            if head.endswith(("s", "sh", "ch", "x", "z")):
                forms.add(head + "es")
            elif head.endswith("y") and head[-2:-1] not in "aeiou":
                forms.add(head[:-1] + "ies")
            else:
                forms.add(head + "s")
        return forms


def _phrase(entry: dict, where: str) -> Phrase:
    try:
        heads = tuple(entry["head"].split("|"))
        deps = tuple(tuple(d.split("|")) for d in entry.get("with", []))
        return Phrase(heads, deps, str(entry["action"]), bool(entry.get("within", False)))
    except (KeyError, AttributeError, TypeError) as exc:
        raise TextError(f"a [[phrases]] entry needs 'head', 'with' and 'action': {entry}",
                        where=where) from exc


def read_lexicon(path: Path | str) -> Lexicon:
    """Read and check a lexicon file (TextError naming the file and entry when it is wrong)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise TextError(f"cannot read the lexicon: {exc}", where=str(path),
                        hint="fix the TOML syntax (see docs/text.md, 'The lexicon')") from exc
    verbs = {str(k).lower(): str(v) for k, v in data.get("verbs", {}).items()}
    bad = sorted(k for k, v in verbs.items() if v not in TERMINALS)
    if bad:
        raise TextError(f"verbs {bad} map to unknown terminals", where=str(path),
                        hint=f"use one of {sorted(TERMINALS)}")
    places = {}
    for key, entry in data.get("places", {}).items():
        at = entry.get("at")
        if not (isinstance(at, list) and len(at) == 2):
            raise TextError(f"place '{key}' needs at = [x, y] in metres", where=str(path))
        places[key] = Place(key, tuple(entry.get("names", [key.replace("_", " ")])),
                            (float(at[0]), float(at[1])), bool(entry.get("sided", False)))
    roles = {str(k).lower(): str(v) for k, v in data.get("roles", {}).items()}
    bad = sorted(k for k, v in roles.items() if v not in {"offense", "defense"})
    if bad:
        raise TextError(f"roles {bad} need team 'offense' or 'defense'", where=str(path))
    return Lexicon(verbs=verbs,
                   phrases=tuple(_phrase(e, str(path)) for e in data.get("phrases", [])),
                   norms={str(k): str(v) for k, v in data.get("norms", {}).items()},
                   places=places, roles=roles,
                   retag=tuple(str(w).lower() for w in data.get("retag", [])), path=path)


@functools.lru_cache(maxsize=4)
def load_lexicon(path: Path | str | None = None) -> Lexicon:
    """The lexicon at ``path``, ``$MOTION_GRAMMAR_LEXICON`` or the shipped one (cached)."""
    return read_lexicon(path or os.environ.get(LEXICON_ENV) or SHIPPED)
