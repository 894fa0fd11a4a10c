"""Clips from a take's per-frame outputs: spans, their terminals and confidences.

What the model's decoding (``bundle``), the discovery of a take (``discover``) and the
evaluation baselines (``evaluate``, ``crossval``: the thesis' local-minima segmenter, 4.4.2, and
the velocity-minimum one) share; numpy only, no model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ProposedClip:
    start: int
    end: int                    # inclusive
    terminal: str
    confidence: float
    second: str = ""            # the runner-up terminal
    second_confidence: float = 0.0

    def to_json(self) -> dict:
        return {"start": self.start, "end": self.end, "terminal": self.terminal,
                "confidence": round(self.confidence, 4), "second": self.second,
                "second_confidence": round(self.second_confidence, 4)}


def _ranked(mean: np.ndarray, terminals: list[str], start: int, end: int,
            first: int | None = None) -> ProposedClip:
    order = np.argsort(-mean, kind="stable")
    k = int(order[0]) if first is None else first
    other = next(int(j) for j in order if int(j) != k) if len(order) > 1 else k
    return ProposedClip(int(start), int(end), terminals[k], float(mean[k]), terminals[other],
                        float(mean[other]))


def clips_from_segments(segments, probs: np.ndarray, terminals: list[str]) -> list[ProposedClip]:
    """Decoded segments as clips; confidence = mean probability of the decoded terminal."""
    return [_ranked(probs[s.start:s.end + 1].mean(axis=0), terminals, s.start, s.end,
                    s.terminal) for s in segments]


def local_minima(signal: np.ndarray, min_gap: int = 6, smooth: int = 7) -> np.ndarray:
    """Frames that are local minima of the smoothed signal (a ``smooth``-frame box filter;
    7 was chosen on training takes: 3 over-segments), at least ``min_gap`` frames apart (the
    lower of two close minima wins); the ends count as boundaries."""
    s = np.asarray(signal, dtype=float)
    if smooth > 1 and len(s) > smooth:
        kernel = np.ones(smooth) / smooth
        s = np.convolve(np.pad(s, smooth // 2, mode="edge"), kernel, mode="valid")[:len(signal)]
    interior = np.flatnonzero((s[1:-1] <= s[:-2]) & (s[1:-1] < s[2:])) + 1
    chosen: list[int] = []
    for i in interior[np.argsort(s[interior], kind="stable")]:
        if all(abs(i - j) >= min_gap for j in chosen):
            chosen.append(int(i))
    return np.array(sorted({0, len(s) - 1, *chosen}), dtype=np.int64)


def boundary_spans(boundary: np.ndarray, smooth: int = 7, min_length: int = 6,
                   ) -> list[tuple[int, int]]:
    """Back-to-back spans covering the take, cut at local minima of ``1 - boundary`` (the
    peaks of the boundary output, smoothed over ``smooth`` frames, at least ``min_length``
    apart); a span shorter than ``min_length`` at either end joins its neighbour."""
    n = len(boundary)
    if n == 0:
        return []
    cuts = [int(c) for c in local_minima(1.0 - np.asarray(boundary, dtype=float),
                                         min_gap=min_length, smooth=smooth)[1:-1]]
    cuts = [c for c in cuts if min_length <= c <= n - min_length]
    starts = [0, *cuts]
    ends = [c - 1 for c in cuts] + [n - 1]
    return list(zip(starts, ends))


def spans_from_boundaries(boundaries: np.ndarray, min_length: int = 6) -> list[tuple[int, int]]:
    out = []
    for a, b in zip(boundaries[:-1], boundaries[1:]):
        if b - a >= min_length:
            out.append((int(a), int(b)))
    return out


def label_spans(spans: list[tuple[int, int]], probs: np.ndarray,
                terminals: list[str]) -> list[ProposedClip]:
    return [_ranked(probs[a:b + 1].mean(axis=0), terminals, a, b) for a, b in spans]


def velocity_boundaries(world_positions: np.ndarray, min_gap: int = 6) -> np.ndarray:
    """Baseline segmenter: local minima of the summed joint speed."""
    speed = np.linalg.norm(np.diff(world_positions, axis=0), axis=2).sum(axis=1)
    speed = np.concatenate([speed[:1], speed])
    return local_minima(speed, min_gap=min_gap, smooth=5)
