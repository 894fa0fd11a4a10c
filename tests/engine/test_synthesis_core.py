"""The synthesis core on small inputs: instantiation math on a synthetic three-clip library,
the invariance that makes Q_I's Hastings ratio exact, factors and weights."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.errors import SynthesisError
from motion_grammar_addon.grammar import load_grammar
from motion_grammar_addon.library import default_library_path, load_library
from motion_grammar_addon.synthesis import Weights
from motion_grammar_addon.library.build import LIBRARY_FPS
from motion_grammar_addon.synthesis.check import check_plan, plan_fps
from motion_grammar_addon.synthesis.features import LibraryFeatures
from motion_grammar_addon.synthesis.instantiate import compose, instantiate
from motion_grammar_addon.synthesis.mcmc import Chain, SceneEval, list_terminals
from motion_grammar_addon.synthesis.plan import init_structures
from motion_grammar_addon.synthesis.plausibility import Context, build_factors
from motion_grammar_addon.synthesis.problem import compile_problem
from motion_grammar_addon.synthesis.run import initial_players
from motion_grammar_addon.synthesis.violations import Tolerances
from motion_grammar_addon.tactics import analyse, load_diagram
from synthesis_support import assert_q_i_exact

PLAYS = Path(__file__).resolve().parents[2] / "motion_grammar_addon" / "data" / "plays"


@dataclass
class _Clip:
    clip_id: str
    terminal: str
    offset: int
    length: int
    events: dict = field(default_factory=dict)


class _TinyLibrary:
    """Three synthetic clips: 10 frames straight at 0.1 m/frame, a 90-degree left arc, idle."""

    def __init__(self) -> None:
        n = 10
        straight = np.stack([0.1 * np.arange(n), np.zeros(n), np.zeros(n)], 1)
        a = np.linspace(0, math.pi / 2, n)
        arc = np.stack([np.sin(a), 1 - np.cos(a), a], 1)          # radius 1 m, turning left
        idle = np.zeros((n, 3))
        self.local_path_rows = np.concatenate([straight, arc, idle])
        self.clips = [_Clip("w", "walk", 0, n), _Clip("t", "walk", n, n, {"release": 4}),
                      _Clip("i", "idle", 2 * n, n)]
        self.fps = 30.0
        self.transition_cost = np.ones((3, 3))


def test_instantiation_composes_advance_and_heading():
    feats = LibraryFeatures(_TinyLibrary())
    # advance = last frame + one frame of end velocity
    assert feats.advance[0] == pytest.approx([1.0, 0.0, 0.0])
    inst = instantiate(feats, np.array([0, 1, 0]), np.array([1.0, 2.0, 0.0]))
    assert inst.start.tolist() == [0, 10, 20, 30]
    assert inst.path.shape == (30, 3)
    # after the straight clip the player is 1 m further along +x
    assert inst.place[1] == pytest.approx([2.0, 2.0, 0.0])
    # the arc turns left by 90 deg (+ one frame of its end turn rate)
    step = math.pi / 2 / 9
    assert inst.place[2][2] == pytest.approx(math.pi / 2 + step)
    # the last straight clip runs along the new heading
    h = inst.place[2][2]
    assert inst.place[3][:2] == pytest.approx(inst.place[2][:2] + [math.cos(h), math.sin(h)])
    # per-frame path is the local path moved to the placement
    assert inst.path[10] == pytest.approx(inst.place[1])
    assert inst.event_frame[1] == 14
    # rotating the start rotates everything
    inst2 = instantiate(feats, np.array([0, 1, 0]), np.array([1.0, 2.0, math.pi / 2]))
    assert inst2.place[1] == pytest.approx([1.0, 3.0, math.pi / 2])


def test_compose_with_steering_turns_each_clip():
    adv = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    place = compose(np.zeros(3), adv, steer=np.array([0.1, -0.1]))
    assert place[0][2] == pytest.approx(0.1)
    assert place[1][:2] == pytest.approx([math.cos(0.1), math.sin(0.1)])
    assert place[1][2] == pytest.approx(0.0)
    assert place[2][2] == pytest.approx(0.0)


@pytest.fixture(scope="module")
def setup():
    library = load_library(default_library_path())
    grammar = load_grammar("basketball")
    diagram = load_diagram(PLAYS / "give_and_go.json")
    problem = compile_problem(diagram, analyse(diagram, grammar), grammar)
    feats = LibraryFeatures(library)
    ctx = Context(problem, feats, Weights(), Tolerances())
    players, _ = initial_players(ctx, grammar, np.random.default_rng(5),
                                 rep=list_terminals(grammar, feats))
    return ctx, grammar, players


def test_q_i_clip_distribution_is_unchanged_by_the_jump(setup):
    """Q_I's guided distribution at slot k depends only on what the jump leaves alone, so
    q(old | new) and q(new | old) come from one distribution (exact Hastings ratio)."""
    ctx, _grammar, players = setup
    assert_q_i_exact(ctx, players)


def test_incremental_energy_matches_full_evaluation(setup):
    ctx, grammar, players = setup
    factors = build_factors(ctx.problem, ctx.tol)
    chain = Chain(ctx, grammar, factors, players, np.random.default_rng(3), temperature=0.5)
    for _ in range(8):
        chain.outer_step()
    fresh = SceneEval(ctx, factors, chain.scene.players)
    assert chain.scene.energy == pytest.approx(fresh.energy, rel=1e-9, abs=1e-9)
    assert chain.scene.viol == fresh.viol
    for a, b in zip(chain.scene.blame, fresh.blame):
        assert a == pytest.approx(b, rel=1e-6, abs=1e-6)
    # every state the chain visits is structurally valid
    for spec, st in zip(ctx.problem.players, chain.scene.players):
        assert grammar.recognises(list(st.tokens), spec.start_symbol)


def test_weights_are_overridable_and_checked():
    w = Weights.from_dict({"c_path": 0.3})
    assert w.c_path == 0.3 and w.c_pos == Weights().c_pos
    with pytest.raises(SynthesisError):
        Weights.from_dict({"c_nonsense": 1})


def test_an_init_plan_with_clips_the_library_lacks_is_bootstrapped(setup):
    """``init_structures`` reuses every player whose clips this library holds; a clip it lacks
    (the LibraryError ``index_of`` raises) drops that player only; a bug still raises."""
    ctx, grammar, players = setup
    library = ctx.features.library
    plan = {"players": [
        {"id": spec.id, "team": spec.team, "action_string": list(st.tokens),
         "clips": [{"clip_id": library.clips[int(c)].clip_id} for c in st.clips]}
        for spec, st in zip(ctx.problem.players, players)]}
    reused = init_structures(plan, ctx.problem, library, grammar)
    assert set(reused) == {spec.id for spec in ctx.problem.players}
    first = plan["players"][0]
    first["clips"][0]["clip_id"] = "s_999_9_9:0-9:walk"
    reused = init_structures(plan, ctx.problem, library, grammar)
    assert first["id"] not in reused and len(reused) == len(ctx.problem.players) - 1
    with pytest.raises(AttributeError):          # not a missing clip: surfaces
        init_structures(plan, ctx.problem, None, grammar)


def test_plan_checks_read_the_plans_fps():
    """A 20-frame still run is frozen at the library's 30 fps (the default when a plan has no
    ``fps``: 0.67 s > 0.5 s) and not at 60 fps (0.33 s)."""
    plan = {"frame_count": 30, "players": [
        {"id": "A", "clips": [{"start_frame": 0, "end_frame": 9}]}]}
    frozen = lambda p: [v for v in check_plan(p) if v["rule"] == "frozen"]
    assert plan_fps(plan) == LIBRARY_FPS
    (row,) = frozen(plan)
    assert row["value"] == pytest.approx(20 / LIBRARY_FPS, abs=1e-4)     # rounded in JSON
    assert frozen({**plan, "fps": 60.0}) == []
