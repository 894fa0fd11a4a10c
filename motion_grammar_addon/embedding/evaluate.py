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

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..motion.fk import forward_kinematics
from .bundle import EmbeddingModel
from .corpus import Take
from .discover import discover, label_spans, local_minima, spans_from_boundaries, \
    velocity_boundaries
from .frames import WINDOW, stack_windows
from .model import TrainConfig, feature_size, head_config, train_heads
from .pca import PCA
from .torch_support import import_torch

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
class HeadScores:
    frame_accuracy: float
    boundary_f1: float
    clip_precision: float
    clip_recall: float

    def row(self) -> dict[str, float]:
        return {k: round(v, 4) for k, v in self.__dict__.items()}


def _f1(matched: int, n_true: int, n_pred: int) -> float:
    if matched == 0:
        return 0.0
    p, r = matched / n_pred, matched / n_true
    return 2 * p * r / (p + r)


def score_heads(held: list[Take], predict: Callable[[Take], tuple[np.ndarray, np.ndarray]],
                terminals: list[str], tolerance: int = 5,
                boundaries_of: Callable[[Take, np.ndarray], np.ndarray] | None = None,
                ) -> HeadScores:
    correct = total = 0
    b_match = b_true = b_pred = 0
    c_good = c_prop = c_found = c_lab = 0
    for take in held:
        seg, probs = predict(take)
        mask = take.labels >= 0
        correct += int((probs.argmax(axis=1)[mask] == take.labels[mask]).sum())
        total += int(mask.sum())
        bounds = boundaries_of(take, seg) if boundaries_of else local_minima(seg)
        spans = spans_from_boundaries(bounds)
        proposed = label_spans(spans, probs, terminals)
        for a, b in _labelled_runs(take.labels):
            clips = [c for c in take.clips if c[0] >= a and c[1] <= b]
            true = sorted({x for c in clips for x in (c[0], c[1])})
            pred = [int(x) for x in bounds if a - tolerance <= x <= b + tolerance]
            m, nt, npred = boundary_f1(true, pred, tolerance)
            b_match, b_true, b_pred = b_match + m, b_true + nt, b_pred + npred
            inside = [p for p in proposed
                      if min(p.end, b) - max(p.start, a) + 1 >= 0.5 * (p.end - p.start + 1)]
            good, found = clip_matches(inside, clips)
            c_good, c_prop, c_found, c_lab = (c_good + good, c_prop + len(inside),
                                              c_found + found, c_lab + len(clips))
    return HeadScores(correct / max(total, 1), _f1(b_match, b_true, b_pred),
                      c_good / max(c_prop, 1), c_found / max(c_lab, 1))


def evaluate_model(model: EmbeddingModel, train: list[Take], held: list[Take],
                   cfg: TrainConfig | None = None, baselines: bool = True) -> dict:
    """The tables of the issue: reconstruction and head scores with both baselines."""
    cfg = cfg or TrainConfig()
    report: dict = {"reconstruction_mse": reconstruction_table(model, train, held),
                    "held_out_takes": sorted({t.group for t in held})}

    def ae_predict(take: Take):
        return model.predict(take.features)

    report["autoencoder_heads"] = score_heads(held, ae_predict, model.terminals).row()
    if not baselines:
        return report
    torch = import_torch(cfg.threads)
    dims = min(feature_size(model.autoencoder.sizes), model.autoencoder.sizes[0])
    x_train = model.standardise(np.concatenate([t.features for t in train]))
    pca = PCA.fit(x_train, dims)

    def pca_windows(frames: np.ndarray) -> np.ndarray:
        return stack_windows(pca.transform(model.standardise(frames)).astype(np.float32), WINDOW)

    labelled = [t for t in train if (t.labels >= 0).any()]
    xs = np.concatenate([pca_windows(t.features) for t in labelled])
    seg, cls = train_heads(xs, np.concatenate([t.labels for t in labelled]),
                           np.concatenate([t.phase for t in labelled]), len(model.terminals),
                           head_config(cfg))

    def pca_predict(take: Take):
        x = torch.from_numpy(pca_windows(take.features))
        with torch.no_grad():
            return (torch.sigmoid(seg(x))[:, 0].numpy(), torch.softmax(cls(x), 1).numpy())

    report["pca_heads"] = score_heads(held, pca_predict, model.terminals).row()

    def velocity(take: Take, _seg: np.ndarray) -> np.ndarray:
        return velocity_boundaries(forward_kinematics(take.motion))

    report["velocity_segmenter"] = score_heads(held, ae_predict, model.terminals,
                                               boundaries_of=velocity).row()
    return report


def discover_take(model: EmbeddingModel, take_features: np.ndarray) -> list:
    seg, probs = model.predict(take_features)
    return discover(seg, probs, model.terminals)
