"""Evaluation of an embedding on held-out takes (``embed evaluate``, bench/bench_embedding).

- Reconstruction (thesis table 4.1): mean squared error per value of standardised frames,
  autoencoder with its code against PCA with 2, 6, 7 and 10 components fitted on the same
  training frames.
- Segmentation and classification on held-out labelled takes: frame-level accuracy,
  boundary F1 (a labelled clip start or end is found when a predicted boundary lies within
  ``tolerance`` frames; each predicted boundary matches at most one), and clip precision and
  recall (a proposed clip counts when it overlaps a labelled clip of the same terminal by at
  least half of the labelled clip). Only labelled stretches of the held-out takes are scored.
- Baselines in the same run: the same heads trained on PCA features of the same size, and a
  velocity-minimum segmenter (its spans labelled by the autoencoder classifier).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .bundle import EmbeddingModel
from .corpus import Take
from .segments import label_spans, local_minima, spans_from_boundaries
from .pca import PCA

PCA_COMPONENTS = (2, 6, 7, 10)


def reconstruction_table(model: EmbeddingModel, train: list[Take], held: list[Take],
                         components: tuple[int, ...] = PCA_COMPONENTS) -> dict[str, float]:
    x_train = model.standardise(np.concatenate([t.features for t in train]))
    raw_held = np.concatenate([t.features for t in held])
    x_held = model.standardise(raw_held)
    table = {f"autoencoder ({model.code_size} codes)":
             float(np.mean((model.reconstruct(raw_held) - x_held) ** 2))}
    pca = PCA.fit(x_train, max(components))
    for k in components:
        part = PCA(pca.mean, pca.components[:k])
        table[f"PCA ({k} components)"] = float(np.mean((part.reconstruct(x_held) - x_held) ** 2))
    return table


def _labelled_runs(labels: np.ndarray) -> list[tuple[int, int]]:
    mask = labels >= 0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def boundary_f1(true: list[int], pred: list[int], tolerance: int = 5) -> tuple[int, int, int]:
    """(matched, number true, number predicted), greedy nearest matching within tolerance."""
    used: set[int] = set()
    matched = 0
    for t in true:
        best = None
        for k, p in enumerate(pred):
            if k not in used and abs(p - t) <= tolerance and (best is None or
                                                              abs(p - t) < abs(pred[best] - t)):
                best = k
        if best is not None:
            used.add(best)
            matched += 1
    return matched, len(true), len(pred)


def clip_matches(proposed: list, labelled: list[tuple[int, int, str]]) -> tuple[int, int]:
    """(proposals that count, labelled clips found)."""
    def overlaps(p, c) -> bool:
        inter = min(p.end, c[1]) - max(p.start, c[0]) + 1
        return p.terminal == c[2] and inter >= 0.5 * (c[1] - c[0] + 1)
    good = sum(any(overlaps(p, c) for c in labelled) for p in proposed)
    found = sum(any(overlaps(p, c) for p in proposed) for c in labelled)
    return good, found


@dataclass
class Proposal:
    """What a method says about one take: a terminal per frame, clips and boundary frames."""

    frame_labels: np.ndarray
    clips: list
    boundaries: list[int]


SCORES = ("frame_accuracy", "boundary_f1", "clip_precision", "clip_recall",
          "accuracy_seen", "accuracy_tolerant")
TOLERANCE = 5


@dataclass
class HeadScores:
    """Scores over the labelled stretches of held-out takes. ``accuracy_seen`` counts only
    frames whose terminal has training frames (what no method can label is left out);
    ``accuracy_tolerant`` also counts a frame right when its predicted terminal labels a
    frame within ``TOLERANCE`` frames of it (boundary placement is ambiguous by a few
    frames in the labels)."""

    frame_accuracy: float
    boundary_f1: float
    clip_precision: float
    clip_recall: float
    per_terminal_recall: dict = field(default_factory=dict)
    confusion: np.ndarray | None = None
    accuracy_seen: float = float("nan")
    accuracy_tolerant: float = float("nan")

    def row(self) -> dict[str, float]:
        return {k: round(getattr(self, k), 4) for k in SCORES}


def tolerant_hits(labels: np.ndarray, pred: np.ndarray, tolerance: int = TOLERANCE,
                  ) -> np.ndarray:
    """(F,) bool over all frames: the prediction equals the label of some labelled frame
    within ``tolerance`` frames (false on unlabelled frames)."""
    n = len(labels)
    hit = np.zeros(n, dtype=bool)
    for d in range(-tolerance, tolerance + 1):
        idx = np.clip(np.arange(n) + d, 0, n - 1)
        hit |= (labels[idx] >= 0) & (labels[idx] == pred)
    return hit & (labels >= 0)


def _f1(matched: int, n_true: int, n_pred: int) -> float:
    if matched == 0:
        return 0.0
    p, r = matched / n_pred, matched / n_true
    return 2 * p * r / (p + r)


def thesis_proposal(seg: np.ndarray, probs: np.ndarray, terminals: list[str],
                    bounds: np.ndarray | None = None) -> Proposal:
    """The thesis' discovery: argmax labels, spans between minima of the segmentation."""
    bounds = local_minima(seg) if bounds is None else bounds
    clips = label_spans(spans_from_boundaries(bounds), probs, terminals)
    return Proposal(probs.argmax(axis=1), clips, [int(b) for b in bounds])


def decoded_proposal(clips: list, n: int, terminals: list[str]) -> Proposal:
    """A decoder's clips (non-overlapping, covering the take) as labels and boundaries."""
    labels = np.full(n, -1, dtype=np.int64)
    index = {t: k for k, t in enumerate(terminals)}
    for c in clips:
        labels[c.start:c.end + 1] = index[c.terminal]
    bounds = sorted({c.start for c in clips} | ({clips[-1].end} if clips else set()))
    return Proposal(labels, clips, bounds)


def score_proposals(held: list[Take], propose: Callable[[Take], Proposal],
                    terminals: list[str], tolerance: int = TOLERANCE,
                    seen: set[int] | None = None) -> HeadScores:
    """Frame accuracy, boundary F1, clip P/R over the labelled stretches of ``held``;
    ``seen``: the terminals with training frames (for ``accuracy_seen``)."""
    k = len(terminals)
    confusion = np.zeros((k, k), dtype=np.int64)
    b_match = b_true = b_pred = 0
    c_good = c_prop = c_found = c_lab = 0
    tolerant = 0
    for take in held:
        prop = propose(take)
        mask = take.labels >= 0
        tolerant += int(tolerant_hits(take.labels, prop.frame_labels, tolerance).sum())
        pred = prop.frame_labels[mask]
        ok = pred >= 0
        np.add.at(confusion, (take.labels[mask][ok], pred[ok]), 1)
        for a, b in _labelled_runs(take.labels):
            clips = [c for c in take.clips if c[0] >= a and c[1] <= b]
            true = sorted({x for c in clips for x in (c[0], c[1])})
            pred_b = [x for x in prop.boundaries if a - tolerance <= x <= b + tolerance]
            m, nt, npred = boundary_f1(true, pred_b, tolerance)
            b_match, b_true, b_pred = b_match + m, b_true + nt, b_pred + npred
            inside = [p for p in prop.clips
                      if min(p.end, b) - max(p.start, a) + 1 >= 0.5 * (p.end - p.start + 1)]
            good, found = clip_matches(inside, clips)
            c_good, c_prop, c_found, c_lab = (c_good + good, c_prop + len(inside),
                                              c_found + found, c_lab + len(clips))
    total = max(int(sum(int((t.labels >= 0).sum()) for t in held)), 1)
    rows = confusion.sum(axis=1)
    recall = {terminals[i]: round(float(confusion[i, i] / rows[i]), 4)
              for i in range(k) if rows[i] > 0}
    seen_rows = sorted(seen) if seen is not None else list(range(k))
    seen_total = max(int(rows[seen_rows].sum()), 1)
    return HeadScores(float(np.trace(confusion)) / total, _f1(b_match, b_true, b_pred),
                      c_good / max(c_prop, 1), c_found / max(c_lab, 1), recall, confusion,
                      float(np.trace(confusion[np.ix_(seen_rows, seen_rows)])) / seen_total,
                      tolerant / total)


def score_heads(held: list[Take], predict: Callable[[Take], tuple[np.ndarray, np.ndarray]],
                terminals: list[str], tolerance: int = TOLERANCE,
                boundaries_of: Callable[[Take, np.ndarray], np.ndarray] | None = None,
                seen: set[int] | None = None) -> HeadScores:
    """The thesis heads scored with their own segmenter (or ``boundaries_of``)."""
    def propose(take: Take) -> Proposal:
        seg, probs = predict(take)
        bounds = boundaries_of(take, seg) if boundaries_of else None
        return thesis_proposal(seg, probs, terminals, bounds)
    return score_proposals(held, propose, terminals, tolerance, seen)


def evaluate_model(model: EmbeddingModel, held: list[Take]) -> dict:
    """A trained model on labelled takes it never saw: its decoder with and without the
    grammar, and the frame-level grammar Viterbi."""
    def decoded(grammar: bool, frames: bool = False) -> Callable[[Take], Proposal]:
        def propose(take: Take) -> Proposal:
            boundary, probs = model.predict(take.features, take.root)
            clips = model.decode(boundary, probs, grammar=grammar, frames=frames)
            return decoded_proposal(clips, len(take.labels), model.terminals)
        return propose

    rows = {"grammar_viterbi": score_proposals(held, decoded(True), model.terminals),
            "viterbi_no_grammar": score_proposals(held, decoded(False), model.terminals),
            "frame_viterbi": score_proposals(held, decoded(True, True), model.terminals)}
    return {"held_out_takes": sorted({t.group for t in held}),
            **{k: v.row() for k, v in rows.items()},
            "per_terminal_recall": rows["grammar_viterbi"].per_terminal_recall}


BOUNDARY_SMOOTHING = (1, 3, 5, 7, 9)


def choose_boundary_smooth(model: EmbeddingModel, val: list[Take],
                           widths: tuple[int, ...] = BOUNDARY_SMOOTHING) -> int:
    """The smoothing of the boundary output that does best on the validation takes (mean of
    boundary F1, clip precision and recall); the model's own without takes."""
    if not val:
        return model.boundary_smooth
    outputs = [(t, *model.predict(t.features, t.root)) for t in val]

    def score(width: int) -> float:
        trial = replace(model, boundary_smooth=width)
        cache = {t.name: (b, p) for t, b, p in outputs}

        def propose(take: Take) -> Proposal:
            b, p = cache[take.name]
            return decoded_proposal(trial.decode(b, p), len(take.labels), model.terminals)
        s = score_proposals(val, propose, model.terminals)
        return (s.boundary_f1 + s.clip_precision + s.clip_recall) / 3
    return max(widths, key=score)
