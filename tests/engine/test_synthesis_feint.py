"""A feint element drawn for the ball holder is a pivot (tactics/roles.py gives it the pattern
``(pivot_left|pivot_right)``); the sampler anchors it on those terminals, so "pass, feint with
the ball, shoot" becomes a scene, checked by the independent plan checker of
test_synthesis.py (before, the anchor was always ``feint``: missing_action + extra_action)."""

from __future__ import annotations

from synthesis_support import BUDGET
from test_synthesis import check_plan

from motion_grammar_addon.synthesis import synthesize
from motion_grammar_addon.synthesis.problem import compile_problem
from motion_grammar_addon.tactics import analyse, diagram_from_dict

FEINT_WITH_BALL = {
    "format": "motion-grammar/diagram@1", "name": "catch, pivot, shoot", "court": "fiba-half",
    "players": [{"id": "A1", "team": "offense", "at": [0.0, 8.5]},
                {"id": "A2", "team": "offense", "at": [4.6, 5.2]},
                {"id": "D1", "team": "defense", "at": [3.2, 3.9], "marks": "A2"}],
    "elements": [{"type": "pass", "from": "A1", "to": "A2", "step": 1},
                 {"type": "feint", "player": "A2", "path": [[4.6, 5.2], [4.1, 4.7]], "step": 2},
                 {"type": "shoot", "player": "A2", "step": 3}]}


def test_a_holders_feint_is_anchored_on_a_pivot_and_one_without_the_ball_on_feint(grammar):
    diagram = diagram_from_dict(FEINT_WITH_BALL)
    problem = compile_problem(diagram, analyse(diagram), grammar)
    a2 = next(p for p in problem.players if p.id == "A2")
    assert [sorted(a.terminals) for a in a2.anchors if a.kind == "feint"] == [
        ["pivot_left", "pivot_right"]]
    without = dict(FEINT_WITH_BALL, elements=[
        {"type": "feint", "player": "A2", "path": [[4.6, 5.2], [4.1, 4.7]], "step": 1},
        {"type": "pass", "from": "A1", "to": "A2", "step": 2}])
    diagram = diagram_from_dict(without)
    a2 = next(p for p in compile_problem(diagram, analyse(diagram), grammar).players
              if p.id == "A2")
    assert [sorted(a.terminals) for a in a2.anchors if a.kind == "feint"] == [["feint"]]


def test_pass_feint_with_the_ball_and_shoot_is_a_checked_scene(sample_library, grammar):
    res = synthesize(FEINT_WITH_BALL, sample_library, grammar, seed=0, chains=2, **BUDGET)
    assert res.feasible and res.violations == [], res.violations
    a2 = next(p for p in res.plan["players"] if p["id"] == "A2")["action_string"]
    catch = a2.index("catch")
    assert a2[catch + 1] in {"pivot_left", "pivot_right"} and "shoot" in a2[catch + 2:], a2
    assert check_plan(res.plan) == []
