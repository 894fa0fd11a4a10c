"""A sampled scene Z = (X, Y, T): per player a parse tree, its action string, its clips and
their instantiation, plus the mapping of the diagram's anchors onto the string's tokens."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .features import LibraryFeatures
from .instantiate import Instance, instantiate
from .problem import EVENT_TERMINALS, PlayerSpec


@dataclass
class PlayerState:
    """Immutable by convention: a jump builds a new one (arrays are never written in place)."""

    tree: object                 # grammar ParseNode
    tokens: tuple[str, ...]
    clips: np.ndarray            # (n,) library clip indices, one per token
    inst: Instance
    anchor_tok: np.ndarray       # (num anchors,) token index of each anchor, -1 = missing
    extra: np.ndarray            # token indices of interaction tokens no anchor asked for
    g_user: int
    steer: object = None         # steering.SteerPlan for this structure
    # derived values filled on first use (when its diagram elements happen, timing.py; the
    # first missing anchor): a state is never changed, so a jump that leaves a player alone
    # reuses them
    memo: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.tokens)

    def segment_tokens(self, j: int) -> tuple[int, int]:
        """Token range [lo, hi) of segment j (ends with anchor j's token)."""
        na = self.anchor_tok.shape[0]
        lo = 0 if j == 0 else int(self.anchor_tok[j - 1]) + 1
        hi = int(self.anchor_tok[j]) + 1 if j < na else self.n
        return lo, max(hi, lo)

    def segment_frames(self, j: int) -> tuple[int, int]:
        """Scene frames [a, b] of segment j (anchor events, or 0 / the last frame)."""
        na = self.anchor_tok.shape[0]
        a = 0 if j == 0 else int(self.inst.event_frame[self.anchor_tok[j - 1]])
        b = (int(self.inst.event_frame[self.anchor_tok[j]]) if j < na
             else self.inst.num_frames - 1)
        return a, max(a, b)

    def anchors_ok(self, upto: int | None = None) -> bool:
        """Whether the first ``upto`` anchors (all by default) have tokens."""
        na = int(self.anchor_tok.shape[0])
        missing = self.memo.get("first_missing")
        if missing is None:
            gaps = np.flatnonzero(self.anchor_tok < 0)
            missing = self.memo["first_missing"] = int(gaps[0]) if gaps.size else na
        return missing >= (na if upto is None else min(upto, na))


def map_anchors(spec: PlayerSpec, tokens: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Earliest in-order match of the anchors onto the tokens; unmatched interaction tokens."""
    out = np.full(len(spec.anchors), -1, dtype=np.int64)
    pos = 0
    for k, anchor in enumerate(spec.anchors):
        while pos < len(tokens) and tokens[pos] not in anchor.terminals:
            pos += 1
        if pos >= len(tokens):
            break
        out[k] = pos
        pos += 1
    used = set(int(t) for t in out if t >= 0)
    extra = np.array([i for i, t in enumerate(tokens) if t in EVENT_TERMINALS and i not in used],
                     dtype=np.int64)
    return out, extra


def make_player_state(spec: PlayerSpec, features: LibraryFeatures, tree, tokens, clips,
                      g_user: int, problem=None) -> PlayerState:
    tokens = tuple(tokens)
    clips = np.asarray(clips, dtype=np.int64)
    anchor_tok, extra = map_anchors(spec, tokens)
    steer = None
    if problem is not None:
        from .steering import steer_plan
        steer = steer_plan(spec, problem, tokens, anchor_tok)
    inst = instantiate(features, clips, spec.start, steer_plan=steer)
    return PlayerState(tree=tree, tokens=tokens, clips=clips, inst=inst, anchor_tok=anchor_tok,
                       extra=extra, g_user=g_user, steer=steer)


def with_clips(spec: PlayerSpec, features: LibraryFeatures, state: PlayerState,
               clips: np.ndarray) -> PlayerState:
    """Same structure, new clips (a Q_I jump): only the instantiation is recomputed."""
    inst = instantiate(features, clips, spec.start, steer_plan=state.steer)
    return PlayerState(tree=state.tree, tokens=state.tokens, clips=clips, inst=inst,
                       anchor_tok=state.anchor_tok, extra=state.extra, g_user=state.g_user,
                       steer=state.steer)
