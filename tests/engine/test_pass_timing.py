"""The sampler times a pass with the ball the finished plan shows (issue 13).

``synthesis.plan.event_ball`` evaluates the held ball at a release or a catch on the few clips
around it; the plan's ``ball`` comes from ``scene.ball.ball_path`` over the whole scene. On
real plays and real library clips the two must be the same numbers, and the sampler's pass
factor must flag exactly the passes ``synthesis.check`` flags on the written plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.grammar import load_grammar
from motion_grammar_addon.scene.ball import HAND_SWITCH_FRAMES, ball_path
from motion_grammar_addon.scene.stitch import STITCH_FRAMES
from motion_grammar_addon.synthesis.check import check_plan, flight_error, flight_window
from motion_grammar_addon.synthesis.mcmc import list_terminals
from motion_grammar_addon.scene.evaluate import evaluate_plan
from motion_grammar_addon.scene.poses import player_motions
from motion_grammar_addon.synthesis.plan import (HAND_REACH, build_plan, event_ball,
                                                 event_window, set_ball)
from motion_grammar_addon.synthesis.plausibility import Context, PassFactor, scene_end
from motion_grammar_addon.synthesis.problem import compile_problem
from motion_grammar_addon.synthesis.run import initial_players, library_features
from motion_grammar_addon.synthesis.timing import locomotion_pace
from motion_grammar_addon.synthesis.violations import Tolerances
from motion_grammar_addon.synthesis.weights import Weights
from motion_grammar_addon.tactics import analyse, load_diagram

PLAYS = Path(__file__).resolve().parents[2] / "motion_grammar_addon" / "data" / "plays"


@pytest.fixture(scope="module")
def features(sample_library):
    return library_features(sample_library)


def _start_scene(name: str, seed: int, features, grammar):
    """The sampler's greedy start for a play (its states) and the plan written from it."""
    diagram = load_diagram(PLAYS / f"{name}.json")
    problem = compile_problem(diagram, analyse(diagram, grammar), grammar)
    problem.fps, problem.pace = features.fps, locomotion_pace(features)
    ctx = Context(problem=problem, features=features, weights=Weights(), tol=Tolerances())
    players, _ = initial_players(ctx, grammar, np.random.default_rng(seed), None,
                                 rep=list_terminals(grammar, features))
    kw = dict(seed=seed, library_ref="library", terms={}, neg_log_p=0.0, violations=[],
              feasible=True, weights={}, tolerances=Tolerances().to_dict(),
              grammar_name="basketball", frame_count=scene_end(problem, players, features.fps))
    plan = build_plan(problem, features, players, **kw)
    exact = build_plan(problem, features, players, exact=True, **kw)
    # as synthesize writes it: the ball holders' hands on the unrounded twin
    ball = ball_path(exact, features.library, headings=features.clip_headings)
    # the same ball as a full evaluation of the twin (foot lock included) gives, to the
    # plan's 0.1 mm: the foot lock leaves the arms alone
    full = evaluate_plan(exact, features.library,
                         players=player_motions(exact, features.library)).ball
    assert np.array_equal(set_ball({}, ball), set_ball({}, full)), name
    set_ball(plan, ball)
    return ctx, players, plan


@pytest.mark.parametrize("name", ["passing_drills", "weave_pass", "horns_pick_and_roll",
                                  "down_screen"])
def test_event_ball_is_the_plans_ball_and_both_judge_a_pass_alike(name, features, grammar):
    compared = judged = 0
    for seed in range(3):
        ctx, players, plan = _start_scene(name, seed, features, grammar)
        found = check_plan(plan)
        if {v["rule"] for v in found} & {"ball_order", "pass_order"}:
            continue        # a start whose passes are out of order: the ball is elsewhere
        ball = np.asarray(plan["ball"])
        for spec, st in zip(ctx.problem.players, players):
            for anchor, k in zip(spec.anchors, st.anchor_tok):
                if k >= 0 and anchor.kind in ("pass", "catch"):
                    f = int(st.inst.event_frame[k])
                    assert np.array_equal(event_ball(features, st, int(k)), ball[f]), \
                        (name, seed, spec.id, anchor.kind, f)
                    compared += 1
        speed = {v["element"] for v in found if v["rule"] == "ball_speed"}
        for link in ctx.problem.passes:
            term = PassFactor(link).evaluate(ctx, players, report=True)
            timing = any(v.rule == "pass_timing" for v in term.table)
            assert timing == (link.element in speed), (name, seed, link.element)
            judged += 1
    assert compared >= 4 and judged >= 2, (compared, judged)


def test_event_window_covers_what_the_frame_reads():
    assert HAND_REACH == HAND_SWITCH_FRAMES // 2
    start = np.array([0, 40, 45, 52, 90, 130])          # clips 1 and 2 are short
    # far from both seams: the clip alone
    assert event_window(start, 3, 70) == (3, 3)
    # near its start: back over the short clips to one the Stitch cannot reach through
    assert event_window(start, 3, 55) == (0, 3)
    # near its end: the next clip joins
    assert event_window(start, 3, 85) == (3, 4)
    assert event_window(start, 0, 5) == (0, 0)
    assert event_window(start, 4, 125)[1] == 4       # the last clip has no next one
    assert STITCH_FRAMES + 1 < 40


def test_flight_error_is_zero_exactly_inside_the_window():
    tol = Tolerances()
    lo, hi = flight_window(6.0, 30.0, tol)
    assert flight_error(6.0, int(np.ceil(lo)), 30.0, tol) == 0.0
    assert flight_error(6.0, int(np.floor(hi)), 30.0, tol) == 0.0
    assert flight_error(6.0, int(np.ceil(lo)) - 1, 30.0, tol) > 0.0
    assert flight_error(6.0, int(np.floor(hi)) + 1, 30.0, tol) > 0.0
