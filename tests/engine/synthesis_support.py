"""Checks shared by the synthesis test modules."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.synthesis.proposals import clip_distribution
from motion_grammar_addon.synthesis.state import with_clips

# Feasibility tests give the sampler a budget of rounds, not seconds: a seeded run with a
# round budget is the same scene on an idle machine and under load (a time limit only
# guards against a hang). 100 rounds: the slowest shipped play-seed (horns_pick_and_roll 3)
# needs 87 with 2 chains; most need 3-30.
BUDGET = dict(time_limit=900.0, max_rounds=100)


def assert_q_i_exact(ctx, players, *, seed: int = 0, min_checked: int = 10) -> None:
    """Q_I's guided clip distribution at every slot k depends only on what a clip swap at k
    leaves alone, so q(old | new) and q(new | old) come from one distribution (the Hastings
    ratio is exact): the distribution is the same before and after a random swap."""
    rng = np.random.default_rng(seed)
    checked = 0
    for i, st in enumerate(players):
        for k in range(st.n):
            table = ctx.features.table(st.tokens[k])
            if table.size < 2:
                continue
            before = clip_distribution(ctx, players, i, k, st.tokens[k], st.inst.context(k),
                                       int(st.inst.start[k]))
            clips = st.clips.copy()
            clips[k] = table.index[rng.integers(table.size)]
            moved = list(players)
            moved[i] = with_clips(ctx.problem.players[i], ctx.features, st, clips)
            after = clip_distribution(ctx, moved, i, k, st.tokens[k], moved[i].inst.context(k),
                                      int(moved[i].inst.start[k]))
            assert after == pytest.approx(before, rel=1e-9, abs=1e-12)
            checked += 1
    assert checked > min_checked
