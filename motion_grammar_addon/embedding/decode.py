"""Grammar-constrained decoding of frame probabilities into clips (Viterbi over terminals).

Which terminal may directly follow which is read off the motion grammar: ``a`` then ``b`` is
allowed when some sentence of one of its start symbols has them side by side, or when ``a``
may end a player's part and ``b`` begin one (a long take holds several parts one after the
other, an attack then a defence). Each terminal ``k`` is a left-to-right chain of
``min_frames[k]`` states (``train.min_clip_frames``: half the library's shortest) whose last state
repeats, so no decoded clip is shorter than its terminal's minimum and every change of clip
is an allowed transition (a repeated terminal counts as a new clip only where the grammar
allows ``k`` after ``k``). Emission of frame ``t`` in a state of ``k``: ``log p_k(t)`` plus
``w log b(t)`` on a clip's first frame and ``w log(1 - b(t))`` inside it, ``b`` being the
boundary probability. The result never contains a sequence the grammar forbids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grammar.model import Grammar

EPS = 1e-6


def _last_sets(grammar: Grammar) -> dict[str, frozenset[str]]:
    """LAST(X): terminals that may end a string derived from X (first sets, mirrored)."""
    last: dict[str, set[str]] = {nt: set() for nt in grammar.nonterminals}
    changed = True
    while changed:
        changed = False
        for prod in grammar.productions:
            for sym in reversed(prod.rhs):
                new = {sym} if grammar.is_terminal(sym) else last.get(sym, set())
                if not new <= last[prod.lhs]:
                    last[prod.lhs] |= new
                    changed = True
                if sym not in grammar.nullable:
                    break
    return {k: frozenset(v) for k, v in last.items()}


def _first(grammar: Grammar, sym: str) -> frozenset[str]:
    return frozenset({sym}) if grammar.is_terminal(sym) else grammar.first.get(sym, frozenset())


def allowed_transitions(grammar: Grammar, terminals: list[str],
                        chain_parts: bool = True) -> np.ndarray:
    """(K, K) bool: ``A[a, b]`` when terminal ``b`` may directly follow ``a``."""
    last = _last_sets(grammar)

    def last_of(sym: str) -> frozenset[str]:
        return frozenset({sym}) if grammar.is_terminal(sym) else last.get(sym, frozenset())

    pairs: set[tuple[str, str]] = set()
    for prod in grammar.productions:
        rhs = prod.rhs
        for i in range(len(rhs)):
            for j in range(i + 1, len(rhs)):
                pairs |= {(a, b) for a in last_of(rhs[i]) for b in _first(grammar, rhs[j])}
                if rhs[j] not in grammar.nullable:
                    break
    if chain_parts:
        starts = list(grammar.starts.values())
        ends = set().union(*(last_of(s) for s in starts))
        begins = set().union(*(_first(grammar, s) for s in starts))
        pairs |= {(a, b) for a in ends for b in begins}
    index = {t: k for k, t in enumerate(terminals)}
    allowed = np.zeros((len(terminals), len(terminals)), dtype=bool)
    for a, b in pairs:
        if a in index and b in index:
            allowed[index[a], index[b]] = True
    return allowed


def sequence_allowed(sequence: list[str], allowed: np.ndarray, terminals: list[str]) -> bool:
    index = {t: k for k, t in enumerate(terminals)}
    return all(allowed[index[a], index[b]] for a, b in zip(sequence, sequence[1:]))


@dataclass(frozen=True)
class Segment:
    start: int
    end: int            # inclusive
    terminal: int


def viterbi_segments(probs: np.ndarray, boundary: np.ndarray, min_frames: np.ndarray,
                     allowed: np.ndarray | None = None, boundary_weight: float = 1.0,
                     ) -> list[Segment]:
    """The most probable segmentation of a take into clips (module docstring)."""
    f, k = probs.shape
    if allowed is None:
        allowed = np.ones((k, k), dtype=bool)
    lengths = np.maximum(1, np.minimum(np.asarray(min_frames, dtype=int), f))
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])          # first state of chain k
    last = first + lengths - 1
    terminal_of = np.repeat(np.arange(k), lengths)
    n = int(lengths.sum())
    logp = np.log(np.maximum(probs, EPS)).astype(np.float64)
    log_b = boundary_weight * np.log(np.maximum(boundary, EPS)).astype(np.float64)
    log_nb = boundary_weight * np.log(np.maximum(1 - boundary, EPS)).astype(np.float64)
    trans = np.where(allowed, 0.0, -np.inf)                          # (from k, to j)
    not_first = np.ones(n, dtype=bool)
    not_first[first] = False
    is_last = np.zeros(n, dtype=bool)
    is_last[last] = True
    prev_state = np.maximum(np.arange(n) - 1, 0)
    back = np.zeros((f, n), dtype=np.int32)          # predecessor state
    entered = np.zeros((f, n), dtype=bool)           # a new clip starts at (t, state)
    emit = logp[:, terminal_of]                      # (F, S)
    score = np.full(n, -np.inf)
    score[first] = logp[0] + log_b[0]
    entered[0, first] = True
    states = np.arange(n)
    columns = np.arange(k)
    no_advance = np.where(not_first, 0.0, -np.inf)
    no_stay = np.where(is_last, 0.0, -np.inf)
    for t in range(1, f):
        advance = score[prev_state] + no_advance
        stay = score + no_stay
        cont = np.maximum(advance, stay) + log_nb[t]
        back_t = np.where(stay >= advance, states, prev_state)
        cand = score[last][:, None] + trans                          # (from k, to j)
        best = cand.argmax(axis=0)
        enter = cand[best, columns] + log_b[t]
        take = enter > cont[first]
        cont[first[take]] = enter[take]
        back_t[first[take]] = last[best[take]]
        back[t] = back_t
        entered[t, first] = take
        score = cont + emit[t]
    final = np.where(is_last, score, -np.inf)
    state = int(np.argmax(final))
    segments: list[Segment] = []
    end = f - 1
    for t in range(f - 1, -1, -1):
        if entered[t, state]:
            segments.append(Segment(t, end, int(terminal_of[state])))
            end = t - 1
        state = int(back[t, state])
    return segments[::-1]


def grammar_label_spans(spans: list[tuple[int, int]], probs: np.ndarray, allowed: np.ndarray,
                        min_frames: np.ndarray | None = None) -> list[Segment]:
    """The most probable terminal of every span (a Viterbi pass over the spans) such that
    each span's terminal may follow the previous one's. A span's score for terminal ``k`` is
    the sum of ``log p_k`` over its frames; a terminal whose library minimum is longer than
    the span is excluded, unless no allowed sequence is left that way (then lengths are not
    enforced: the transitions always are)."""
    if not spans:
        return []
    k = probs.shape[1]
    logp = np.log(np.maximum(probs, EPS))
    cum = np.concatenate([np.zeros((1, k)), np.cumsum(logp, axis=0)])
    emit = np.stack([cum[b + 1] - cum[a] for a, b in spans])
    if min_frames is not None:
        lengths = np.array([b - a + 1 for a, b in spans])[:, None]
        short = np.asarray(min_frames)[None, :] > lengths
        strict = np.where(short & ~short.all(axis=1, keepdims=True), -np.inf, emit)
        labels = _span_viterbi(strict, allowed)
        if labels is not None:
            return [Segment(a, b, lab) for (a, b), lab in zip(spans, labels)]
    labels = _span_viterbi(emit, allowed)
    if labels is None:
        raise ValueError("the grammar's transitions leave no sequence for these terminals")
    return [Segment(a, b, lab) for (a, b), lab in zip(spans, labels)]


def _span_viterbi(emit: np.ndarray, allowed: np.ndarray) -> list[int] | None:
    n, k = emit.shape
    trans = np.where(allowed, 0.0, -np.inf)
    score = emit[0].copy()
    back = np.zeros((n, k), dtype=np.int64)
    for i in range(1, n):
        cand = score[:, None] + trans
        back[i] = cand.argmax(axis=0)
        score = cand[back[i], np.arange(k)] + emit[i]
    if not np.isfinite(score).any():
        return None
    labels = [int(np.argmax(score))]
    for i in range(n - 1, 0, -1):
        labels.append(int(back[i, labels[-1]]))
    return labels[::-1]
