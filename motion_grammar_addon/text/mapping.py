"""Words to motions, thesis 5.3.1: P(w|m) by softmax of similarities, P(m|w) with a prior.

    P(w|m) = exp(m.w / tau) / sum_m' exp(m'.w / tau)
    P(m|w) = P(w|m) P(m) / sum_m' P(w|m') P(m')

``m`` and ``w`` are unit-length GloVe vectors (so m.w is the cosine: raw dot products favour
frequent words). A label that is a phrase (``fake_shot``, ``pivot_left``) is the mean of its
words' vectors; a label none of whose words has a vector is left out of the softmax and
reported. A verb with no vector falls back to the character's prior P(m), with a message.
The prior expresses the character (aggressiveness, activeness) as in the thesis.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

log = logging.getLogger(__name__)

# Words that qualify a label but do not describe the motion itself.
QUALIFIERS = frozenset({"left", "right", "l", "r", "long", "near", "short", "fast", "slow"})
# Everyday verb phrases whose meaning is not the head verb's; the basketball words (verbs
# and phrases -> terminals) are the lexicon's (``data/text/lexicon.toml``), which wins.
PHRASES = {"pick up": "pickup", "put down": "putdown", "cut in": "run", "fake out": "feint",
           "spin around": "pivot", "turn around": "pivot", "back up": "walk",
           "take off": "run", "jump shot": "shoot", "drive in": "dribble"}
AGGRESSIVE = frozenset({"push", "block", "screen", "guard", "punch", "kick", "shove", "hit"})
ACTIVE = frozenset({"run", "dribble", "layup", "shoot", "feint", "block", "jump", "pass"})
PASSIVE = frozenset({"walk", "idle", "hold", "catch", "stand"})


def label_words(label: str) -> list[str]:
    """The words of a label that carry meaning: ``pivot_left`` -> ``["pivot"]``."""
    words = [w for w in re.split(r"[_\s\-.']+", label.lower()) if w]
    meaning = [w for w in words if w not in QUALIFIERS]
    return meaning or words


@dataclass(frozen=True)
class MotionPrior:
    """P(m) for one character: log-prior = a * aggressive(m) + b * active(m) - b * passive(m)."""

    aggressiveness: float = 0.0
    activeness: float = 0.0

    def log_prior(self, labels: Iterable[str]) -> np.ndarray:
        scores = []
        for label in labels:
            words = set(label_words(label))
            scores.append(self.aggressiveness * bool(words & AGGRESSIVE)
                          + self.activeness * (bool(words & ACTIVE) - bool(words & PASSIVE)))
        scores = np.asarray(scores, dtype=float)
        return scores - np.log(np.exp(scores).sum())


@dataclass
class VerbMapping:
    verb: str
    labels: list[str]
    posterior: np.ndarray
    likelihood: np.ndarray
    note: str | None = None

    def ranked(self) -> list[tuple[str, float]]:
        order = np.argsort(-self.posterior, kind="stable")
        return [(self.labels[i], float(self.posterior[i])) for i in order]

    def to_json(self) -> dict:
        data: dict[str, Any] = {"verb": self.verb,
                                "posterior": [{"label": l, "p": round(p, 6)}
                                              for l, p in self.ranked()]}
        if self.note:
            data["note"] = self.note
        return data


@dataclass
class VerbMapper:
    """Maps verbs to a library's motion labels. ``vectors`` is a ``vectors.WordVectors``
    (or anything with ``in`` and ``[word]``, such as gensim KeyedVectors); a verb the
    ``lexicon`` maps to a terminal the library has gets similarity 1 with it."""

    labels: list[str]
    vectors: Any = None
    tau: float = 0.1
    notes: list[str] = field(default_factory=list)
    lexicon: Any = None

    def __post_init__(self) -> None:
        if self.vectors is None:
            from .vectors import load_vectors
            self.vectors = load_vectors()
        if self.lexicon is None:
            from .lexicon import load_lexicon
            self.lexicon = load_lexicon()
        if self.tau <= 0:
            raise ValueError("tau must be positive")
        rows, kept = [], []
        for label in dict.fromkeys(self.labels):
            vec = self._phrase_vector(label_words(label))
            if vec is None:
                self.notes.append(f"label '{label}' has no word vector; it is matched only "
                                  "by name")
                continue
            rows.append(vec)
            kept.append(label)
        if not kept:
            raise ValueError("none of the library's labels has a word vector")
        self.labels = kept
        self._matrix = np.vstack(rows)

    def _phrase_vector(self, words: list[str]) -> np.ndarray | None:
        vecs = [np.asarray(self.vectors[w], dtype=float) for w in words if w in self.vectors]
        if not vecs:
            return None
        v = np.mean([x / np.linalg.norm(x) for x in vecs], axis=0)
        return v / np.linalg.norm(v)

    def meant(self, verb: str) -> str:
        """The word a verb or phrase is looked up as: the lexicon's terminal for it
        ("kick out" -> pass), an everyday phrase's meaning, the lexicon's terminal for its
        head verb ("swings it over" -> pass), else the verb itself."""
        lower = verb.lower()
        term = self.lexicon.terminal(lower)
        if term is None and lower not in PHRASES:
            term = self.lexicon.terminal(lower.split()[0]) if " " in lower else None
        return term or PHRASES.get(lower, lower)

    def similarities(self, verb: str) -> np.ndarray | None:
        phrase = self.meant(verb)
        vec = self._phrase_vector(label_words(phrase))
        if vec is None and " " in verb:
            vec = self._phrase_vector([verb.split()[0].lower()])
        return None if vec is None else self._matrix @ vec

    def map(self, verb: str, prior: MotionPrior | None = None) -> VerbMapping:
        log_prior = (prior or MotionPrior()).log_prior(self.labels)
        sims = self.similarities(verb)
        if sims is None:
            posterior = np.exp(log_prior)
            return VerbMapping(verb, self.labels, posterior / posterior.sum(),
                               np.full(len(self.labels), 1.0 / len(self.labels)),
                               note=f"no word vector for '{verb}'; using the character's "
                                    "prior (reword the verb, e.g. a common synonym)")
        wanted = self.meant(verb)
        exact = np.array([verb.lower() == l.lower() or wanted == l for l in self.labels])
        # the named label wins ties with labels of the same words (pivot_left/right)
        sims = np.where(exact, 1.05, np.minimum(sims, 1.0))
        logits = sims / self.tau
        likelihood = np.exp(logits - logits.max())
        likelihood /= likelihood.sum()                      # P(w|m), softmax over motions
        joint = np.log(likelihood) + log_prior
        posterior = np.exp(joint - joint.max())
        posterior /= posterior.sum()                         # P(m|w)
        return VerbMapping(verb, self.labels, posterior, likelihood)

    def best(self, verb: str, prior: MotionPrior | None = None) -> str:
        return self.map(verb, prior).ranked()[0][0]

