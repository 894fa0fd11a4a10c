"""Locomotion clips cut automatically from unlabelled takes (e.g. the CMU 69 walks).

The SNU annotation labels only one of the retargeted CMU 69 takes; the others are long walks
and turns. A frame is forward locomotion when the root moves faster than ``min_speed`` in a
direction within ``max_angle`` of the heading; runs of such frames are cut into windows of
``window`` frames (the SNU walk clips are about one step long) labelled walk or run by speed.
"""

from __future__ import annotations

import numpy as np

RUN_SPEED = 2.2   # m/s; SNU walk clips rarely exceed it, runs rarely fall below


def forward_locomotion_windows(root_positions: np.ndarray, headings: np.ndarray, fps: float,
                               first: int = 0, last: int | None = None, *, window: int = 15,
                               min_speed: float = 0.4,
                               max_angle: float = np.radians(30.0),
                               exclude: np.ndarray | None = None) -> list[tuple[int, int, str]]:
    """Inclusive ``(start, end, "walk"|"run")`` windows of steady forward locomotion.

    ``exclude`` (bool per frame) marks frames that must not be used (e.g. ball in hand).
    """
    n = root_positions.shape[0]
    last = n - 1 if last is None else min(last, n - 1)
    if last - first + 1 < window:
        return []
    velocity = np.gradient(np.asarray(root_positions, dtype=np.float64)[:, :2], axis=0) * fps
    speed = np.linalg.norm(velocity, axis=1)
    off = np.arctan2(velocity[:, 1], velocity[:, 0]) - headings
    off = np.abs((off + np.pi) % (2.0 * np.pi) - np.pi)
    good = (speed > min_speed) & (off < max_angle)
    if exclude is not None:
        good &= ~np.asarray(exclude, dtype=bool)
    good[:first] = False
    good[last + 1:] = False
    out: list[tuple[int, int, str]] = []
    edges = np.diff(np.concatenate([[0], good.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        for s in range(int(start), int(stop) - window + 1, window):
            e = s + window - 1
            label = "run" if float(np.median(speed[s:e + 1])) > RUN_SPEED else "walk"
            out.append((s, e, label))
    return out
