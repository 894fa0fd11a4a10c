"""The ball follows the target's hands: wherever it is held, its offset from the holding
palm on the source is kept on the target's palm; in flight it keeps the source path.

Palm = the hand joint plus half the hand bone. The ball moves by the difference between the
target and source palms of the hands near it (the nearest pulling far hardest), as strongly as
the closest hand holds it (1 within ``HOLD`` metres of the source palm, 0 beyond ``FREE``),
so catches and releases blend over the frames where the ball leaves or reaches a hand.
"""

from __future__ import annotations

import numpy as np

from .records import WorldPose
from .roles import SIDES

HOLD = 0.25     # m: source ball this close to a palm moves with that palm fully
FREE = 0.6      # m: ... and this far not at all
TWO_HAND = 0.25  # m: both palms this close to the ball: a two-hand hold (their midpoint)
TWO = 0.01      # m: both palms within TWO_HAND -/+ this: from one-hand to two-hand hold
SHARP = 0.01    # m: how sharply the nearer palm (and the nearer player) takes the ball over


def source_palms(src: WorldPose, names: dict[str, str]) -> dict[str, np.ndarray]:
    """side -> (F, 3) palm centres of a source pose (``names``: role -> joint name)."""
    out = {}
    for s in SIDES:
        j = src.index(names[f"hand.{s}"])
        tip = src.tips.get(j)
        if tip is None:
            kids = [k for k, p in enumerate(src.parents) if p == j]
            tip = (src.rest_rotations[j].T @ (src.rest_positions[kids[0]] - src.rest_positions[j])
                   if kids else np.zeros(3))
        out[s] = src.positions[:, j] + 0.5 * (src.rotations[:, j] @ tip)
    return out


def target_palms(result) -> dict[str, np.ndarray]:
    """side -> (F, 3) palm centres of a ``Retargeted`` (midpoint of the hand bone)."""
    out = {}
    for s in SIDES:
        b = result.roles[f"hand.{s}"]
        out[s] = 0.5 * (result.heads[:, b] + result.tip(b))
    return out


def _softmin(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Weight of ``a`` against ``b``: 1 when ``a`` is nearer by a few ``SHARP``, 1/2 when
    equal (smooth where the nearer hand changes, the nearer one elsewhere)."""
    return 1.0 / (1.0 + np.exp(np.clip((a - b) / SHARP, -50.0, 50.0)))


def _ramp(d: np.ndarray) -> np.ndarray:
    return np.clip((FREE - d) / (FREE - HOLD), 0.0, 1.0)


def transfer_ball(ball: np.ndarray, hands: list[tuple[tuple[np.ndarray, np.ndarray],
                                                       tuple[np.ndarray, np.ndarray]]]) -> np.ndarray:
    """Ball path (F, 3) moved onto the target hands. ``hands`` holds per retargeted player
    ((source left, source right), (target left, target right)) palm paths.

    Per player the ball moves with the nearer palm, or with the midpoint of both palms as
    both come near (a two-hand hold); between players the nearest takes over (a soft
    minimum over ``SHARP``), as strongly as the closest hand holds it."""
    ball = np.asarray(ball, dtype=np.float64)
    if not hands:
        return ball.copy()
    shifts, pulls, holds, nears = [], [], [], []
    for (sl, sr), (tl, tr) in hands:
        dl = np.linalg.norm(ball - sl, axis=1)
        dr = np.linalg.norm(ball - sr, axis=1)
        wl = _softmin(dl, dr)
        one = wl[:, None] * (tl - sl) + (1.0 - wl)[:, None] * (tr - sr)
        mid = 0.5 * ((tl - sl) + (tr - sr))
        both = np.clip((TWO_HAND + TWO - np.maximum(dl, dr)) / (2 * TWO), 0.0, 1.0)[:, None]
        shifts.append(both * mid + (1.0 - both) * one)
        near = np.minimum(dl, dr)
        holds.append(_ramp(near))
        pulls.append(holds[-1])
        nears.append(near)
    nears = np.stack(nears)
    pull = np.stack(pulls) * np.exp(-(nears - nears.min(axis=0)) / SHARP)
    mix = np.einsum("pf,pfk->fk", pull, np.stack(shifts)) / np.maximum(pull.sum(0), 1e-300)[:, None]
    return ball + mix * np.max(holds, axis=0)[:, None]
