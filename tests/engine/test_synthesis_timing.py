"""Step-order timing and the starts, on the shipped sample library: a move that stops short of its
end is expected to arrive late (so the passer whose early pass set the deadline gets
blamed), Q_I's guided choice hurries a late runner, path starts are grown from the clips
covering the most ground, bootstraps avoid interactions the diagram lacks, a first catch
faces the passer, pass facing blames the clip before the pass, and the double-team play is
feasible at the defaults users get."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.synthesis import Weights, synthesize
from motion_grammar_addon.synthesis.features import LibraryFeatures
from motion_grammar_addon.synthesis.mcmc import list_terminals
from motion_grammar_addon.synthesis.plausibility import (Context, OrderFactor, PassFactor,
                                                        build_factors)
from motion_grammar_addon.synthesis.problem import compile_problem
from motion_grammar_addon.synthesis.proposals import clip_distribution
from motion_grammar_addon.synthesis.run import (_bootstrap_player, _ground_token, grow_paths,
                                               initial_players)
from motion_grammar_addon.synthesis.state import make_player_state, map_anchors
from motion_grammar_addon.synthesis.timing import (SHORTFALL_SLACK, element_span,
                                                   locomotion_pace, order_window)
from motion_grammar_addon.synthesis.violations import Tolerances
from motion_grammar_addon.tactics import analyse, load_diagram
from synthesis_support import BUDGET, assert_q_i_exact

PLAYS = Path(__file__).resolve().parents[2] / "motion_grammar_addon" / "data" / "plays"




@pytest.fixture(scope="module")
def double_team(sample_library, grammar):
    """The compiled double-team play and a bootstrapped start (A1 dribbles and passes to
    A2 at step 3; D2 runs a 6.8 m path at step 2, which must end before that pass)."""
    diagram = load_diagram(PLAYS / "double_team.json")
    problem = compile_problem(diagram, analyse(diagram, grammar), grammar)
    feats = LibraryFeatures(sample_library)
    problem.fps = feats.fps
    problem.pace = locomotion_pace(feats)
    ctx = Context(problem, feats, Weights(), Tolerances())
    players, _ = initial_players(ctx, grammar, np.random.default_rng(7),
                                 rep=list_terminals(grammar, feats))
    ids = {p.id: p.index for p in problem.players}
    move = next(e for e, owners in problem.element_owner.items()
                if owners == [(ids["D2"], 0)])
    pass_el = problem.players[ids["A1"]].anchors[0].element
    return ctx, grammar, players, ids, move, pass_el


def _restring(ctx, grammar, players, i, tokens, rng, pick=None):
    """Player i with a new action string, clips drawn uniformly (or each terminal's
    shortest / longest clip for ``pick`` = min / max)."""
    spec = ctx.problem.players[i]
    tree = grammar.parse(list(tokens), spec.start_symbol)
    assert tree is not None, tokens
    tables = [ctx.features.table(t) for t in tokens]
    if pick is None:
        clips = [int(rng.choice(tb.index)) for tb in tables]
    else:
        clips = [int(tb.index[int(pick(range(tb.size), key=lambda r: tb.length[r]))])
                 for tb in tables]
    out = list(players)
    out[i] = make_player_state(spec, ctx.features, tree, tokens, clips, 0, ctx.problem)
    return out


def _arrival(st, end, a, b):
    """Independent arrival: first sampled frame within 0.25 m of the closest approach."""
    frames = np.arange(a, b + 1, 2)
    gap = np.hypot(*(st.inst.path[np.minimum(frames, st.inst.num_frames - 1), :2] - end).T)
    return int(frames[np.argmax(gap <= gap.min() + 0.25)]), float(gap.min())


def test_a_move_that_stops_short_is_expected_late(double_team):
    ctx, grammar, players, ids, move, _pass = double_team
    d2 = ids["D2"]
    short = _restring(ctx, grammar, players, d2, ("guard", "guard"), np.random.default_rng(1))
    st = short[d2]
    end = np.asarray(ctx.problem.element_end[move])
    arrival, gap = _arrival(st, end, 0, st.inst.num_frames - 1)
    assert gap > 4.0                      # two guard shuffles do not cross the court
    span = element_span(ctx.problem, short, move, ctx.problem.pace, ctx.features.fps)
    assert span.lo == span.hi == arrival
    lacking = (gap - SHORTFALL_SLACK) / ctx.problem.pace * ctx.features.fps
    assert span.hi_e == pytest.approx(arrival + lacking)
    # the sample library's running pace is a running pace
    assert 1.5 < ctx.problem.pace < 4.0


def test_order_energy_blames_the_passer_for_a_runner_that_stops_short(double_team):
    """D2 stopping 4+ m short 'arrives' early, before A1's pass: the measured order is kept
    (no violation), but the energy counts the expected arrival and blames A1's clips too."""
    ctx, grammar, players, ids, move, pass_el = double_team
    d2, a1 = ids["D2"], ids["A1"]
    short = _restring(ctx, grammar, players, d2, ("guard", "guard"), np.random.default_rng(1))
    short = _restring(ctx, grammar, short, a1, ("hold", "dribble", "pass", "idle"),
                      np.random.default_rng(1))
    factor = next(f for f in build_factors(ctx.problem, ctx.tol)
                  if isinstance(f, OrderFactor) and (f.before, f.after) == (move, pass_el))
    span = element_span(ctx.problem, short, move, ctx.problem.pace, ctx.features.fps)
    after = element_span(ctx.problem, short, pass_el, ctx.problem.pace, ctx.features.fps)
    release = int(short[a1].inst.event_frame[short[a1].anchor_tok[0]])
    assert after.lo <= release <= after.hi            # the pass: release .. catch
    assert span.hi <= after.lo + ctx.tol.order_frames  # measured: on time
    term = factor.evaluate(ctx, short, report=True)
    assert term.violations == 0 and not term.table
    late = span.hi_e - after.lo_e                      # expected: late
    assert late > 0
    w = ctx.weights
    assert term.energy == pytest.approx(
        late / w.c_order + w.barrier * max(0.0, late - ctx.tol.order_frames) / w.c_order)
    assert any(who == a1 and amount > 0 for who, _lo, _hi, amount in term.blame)
    assert any(who == d2 and amount > 0 for who, _lo, _hi, amount in term.blame)
    # the passer's window: its pass should come after D2's expected arrival
    lo, hi = order_window(ctx, short, a1, pass_el)
    assert lo == pytest.approx(span.hi_e)


def _mean_speed(ctx, probs, table):
    speed = table.step / table.length * ctx.features.fps
    return float(np.dot(probs, speed))


def test_guided_run_clips_hurry_when_the_pass_comes_early(double_team):
    """The same D2 run slot, once with A1 and A2 quick (an early pass) and once slow (a
    late pass, but A1 also ends its step-1 dribble late): the guided clip distribution
    prefers faster run clips than without a deadline in the first case, slower ones in the
    second (D2's step 2 should not end before A1's step 1)."""
    ctx, grammar, players, ids, move, _pass = double_team
    d2, a1, a2 = ids["D2"], ids["A1"], ids["A2"]
    rng = np.random.default_rng(2)
    base = _restring(ctx, grammar, players, d2, ("guard",) + ("run",) * 6 + ("guard",), rng)
    early = _restring(ctx, grammar, base, a1, ("hold", "dribble", "pass", "idle"), rng, min)
    early = _restring(ctx, grammar, early, a2, ("walk", "catch", "shoot"), rng, min)
    late = _restring(ctx, grammar, base, a1, ("hold",) + ("dribble",) * 7 + ("pass", "idle"),
                     rng, max)
    late = _restring(ctx, grammar, late, a2, ("walk",) * 9 + ("catch", "shoot"), rng, max)
    table = ctx.features.table("run")
    st = base[d2]
    k = 2
    speeds, deadlines = [], []
    for scene in (early, late):
        deadlines.append(order_window(ctx, scene, d2, move)[1])
        probs = clip_distribution(ctx, scene, d2, k, "run", st.inst.context(k),
                                  int(st.inst.start[k]))
        speeds.append(_mean_speed(ctx, probs, table))
    assert deadlines[0] + 100 < deadlines[1]
    assert speeds[0] > speeds[1] + 0.05
    # the same slot without order links
    saved = ctx.problem.order_links
    try:
        ctx.problem.order_links = {}
        free = clip_distribution(ctx, late, d2, k, "run", st.inst.context(k),
                                 int(st.inst.start[k]))
    finally:
        ctx.problem.order_links = saved
    free_speed = _mean_speed(ctx, free, table)
    assert speeds[0] > free_speed + 0.05
    assert speeds[1] < free_speed


def test_q_i_stays_exact_with_order_windows(double_team):
    """The order windows read only the other players and the slot's context, so Q_I's
    guided distribution is still the same before and after a clip swap (exact ratio)."""
    ctx, _grammar, players, _ids, _move, _pass = double_team
    assert_q_i_exact(ctx, players)


def test_path_starts_repeat_the_token_covering_most_ground(double_team):
    ctx, grammar, players, ids, _move, _pass = double_team
    feats = ctx.features
    steps = {t: float(np.median(feats.table(t).step)) for t in ("guard", "run", "walk")}
    assert steps["run"] > steps["guard"]
    assert _ground_token(feats, ("guard", "run", "guard"), [0, 1, 2]) == 1
    assert _ground_token(feats, ("run", "guard", "run"), [0, 1, 2]) == 2
    # D2's start covers its 6.8 m path with runs, not with a dozen guard shuffles
    d2 = ids["D2"]
    seg = ctx.problem.players[d2].segments[0]
    for seed in range(3):
        rng = np.random.default_rng(seed)
        start = list(players)
        start[d2] = _bootstrap_player(ctx, grammar, start, d2, rng)
        boot = start[d2].tokens
        grown = grow_paths(ctx, grammar, list_terminals(grammar, feats), start, d2, rng)
        covered = float(np.hypot(*feats.advance[grown.clips, :2].T).sum())
        assert covered >= seg.cum[-1] - 0.4
        assert grown.tokens.count("guard") == boot.count("guard")
        assert grown.tokens.count("run") >= 5


@pytest.mark.parametrize("seed", [0, 2])
def test_double_team_is_feasible_within_the_default_budget(seed, sample_library, grammar):
    """The seeds that were infeasible at the defaults (10 s, 4 chains): D2 stopped 2-4 m
    short of its path end while A1 passed too early for it. A seeded run's rounds do not
    depend on machine load (the time limit here is only a safety cap), so the budget is
    counted in rounds: 10 s gave 15-24 rounds on the 2-core development machine, where
    these seeds took 64+ (seed 0, still infeasible at 40 s) and 53 rounds before the fix
    and now take 18 and 12 (two of them the polish after the first feasible scene)."""
    res = synthesize(PLAYS / "double_team.json", sample_library, grammar, seed=seed,
                     chains=4, **BUDGET)
    assert res.feasible, res.violations
    assert res.stats["rounds"] <= 24


def _compiled(sample_library, grammar, name):
    diagram = load_diagram(PLAYS / f"{name}.json")
    problem = compile_problem(diagram, analyse(diagram, grammar), grammar)
    feats = LibraryFeatures(sample_library)
    problem.fps = feats.fps
    problem.pace = locomotion_pace(feats)
    return diagram, Context(problem, feats, Weights(), Tolerances())


def test_bootstrap_avoids_interactions_the_diagram_lacks(sample_library, grammar):
    """Give-and-go's A2 (catch, pass) is bootstrapped without a screen as its move after
    the pass: list jumps cannot delete one, so it would stay an extra action."""
    _diagram, ctx = _compiled(sample_library, grammar, "give_and_go")
    players, _ = initial_players(ctx, grammar, np.random.default_rng(7),
                                 rep=list_terminals(grammar, ctx.features))
    for seed in range(6):
        for i, spec in enumerate(ctx.problem.players):
            st = _bootstrap_player(ctx, grammar, players, i, np.random.default_rng(seed))
            assert map_anchors(spec, st.tokens)[1].size == 0, (spec.id, st.tokens)


def test_a_first_catch_faces_the_passer(sample_library, grammar):
    """Passing drills' A2 first catches A1's pass, then passes on: it starts facing A1 (the
    ball), not the rim; a player whose first action is a pass faces its receiver."""
    diagram, ctx = _compiled(sample_library, grammar, "passing_drills")
    at = {p.id: np.asarray(p.at, dtype=float) for p in diagram.players}
    for spec in ctx.problem.players:
        first = spec.anchors[0]
        if spec.segments[0].path is not None or first.kind not in ("pass", "catch"):
            continue
        d = at[first.partner] - at[spec.id]
        assert spec.start[2] == pytest.approx(np.arctan2(d[1], d[0]))


def test_pass_facing_blames_the_clip_before_the_pass(double_team):
    """The heading a pass starts with comes from the clip before it: a passer facing away
    from the receiver puts part of the facing error on that clip too."""
    ctx, grammar, players, ids, _move, pass_el = double_team
    a1 = ids["A1"]
    factor = next(f for f in build_factors(ctx.problem, ctx.tol)
                  if isinstance(f, PassFactor) and f.link.element == pass_el)
    rng = np.random.default_rng(4)
    for _ in range(20):
        scene = _restring(ctx, grammar, players, a1, ("hold", "dribble", "pass", "idle"), rng)
        term = factor.evaluate(ctx, scene)
        kp = int(scene[a1].anchor_tok[0])
        if term.energy > 2.0:
            break
    assert any(who == a1 and (lo, hi) == (kp - 1, kp) and amount > 0
               for who, lo, hi, amount in term.blame)
