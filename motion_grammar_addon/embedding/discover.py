"""Candidate clips of a long take (thesis 4.4.2): spans between consecutive local minima of
the segmentation output, labelled by the classifier with a confidence."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ProposedClip:
    start: int
    end: int                    # inclusive
    terminal: str
    confidence: float

    def to_json(self) -> dict:
        return {"start": self.start, "end": self.end, "terminal": self.terminal,
                "confidence": round(self.confidence, 4)}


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


def spans_from_boundaries(boundaries: np.ndarray, min_length: int = 6) -> list[tuple[int, int]]:
    out = []
    for a, b in zip(boundaries[:-1], boundaries[1:]):
        if b - a >= min_length:
            out.append((int(a), int(b)))
    return out


def label_spans(spans: list[tuple[int, int]], probs: np.ndarray,
                terminals: list[str]) -> list[ProposedClip]:
    clips = []
    for a, b in spans:
        mean = probs[a:b + 1].mean(axis=0)
        k = int(np.argmax(mean))
        clips.append(ProposedClip(a, b, terminals[k], float(mean[k])))
    return clips


def discover(segmentation: np.ndarray, probs: np.ndarray, terminals: list[str],
             min_length: int = 6) -> list[ProposedClip]:
    boundaries = local_minima(segmentation, min_gap=min_length)
    return label_spans(spans_from_boundaries(boundaries, min_length), probs, terminals)


def velocity_boundaries(world_positions: np.ndarray, min_gap: int = 6) -> np.ndarray:
    """Baseline segmenter: local minima of the summed joint speed."""
    speed = np.linalg.norm(np.diff(world_positions, axis=0), axis=2).sum(axis=1)
    speed = np.concatenate([speed[:1], speed])
    return local_minima(speed, min_gap=min_gap, smooth=5)


def to_source_frames(clips: list[ProposedClip], source, prepared) -> list[ProposedClip]:
    """Clips found on the prepared take (30 fps, no converter T-pose) in the source's frames."""
    from ..motion.bvh import has_converter_tpose
    offset = int(has_converter_tpose(source))          # the dropped frame 0
    scale = source.fps / prepared.fps
    last = source.num_frames - 1
    return [ProposedClip(min(last, offset + round(c.start * scale)),
                         min(last, offset + round(c.end * scale)), c.terminal, c.confidence)
            for c in clips]
