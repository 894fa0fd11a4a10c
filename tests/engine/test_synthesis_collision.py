"""The collision factor tests bodies, not only roots (g_collision, thesis eq. 3.7): the
synthesis-side body proxy (pelvis, chest, head in the floor plane) agrees with the engine's
forward kinematics and with the rendered motion; two players whose roots are apart but
whose torsos overlap collide (and not when they are well apart, nor inside a screen's
contact window); and synthesised real plays have no torso interpenetration on the rendered,
stitched motion outside the screen contact."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from synthesis_support import BUDGET
from motion_grammar_addon.grammar import load_grammar
from motion_grammar_addon.motion.fk import pose_kinematics as forward_positions
from motion_grammar_addon.scene.poses import place_clip, player_motions
from motion_grammar_addon.scene.stitch import STITCH_FRAMES
from motion_grammar_addon.synthesis import synthesize
from motion_grammar_addon.synthesis.features import LibraryFeatures
from motion_grammar_addon.synthesis.instantiate import instantiate, place_body
from motion_grammar_addon.synthesis.plausibility import CollisionFactor, Context
from motion_grammar_addon.synthesis.problem import compile_problem
from motion_grammar_addon.synthesis.state import PlayerState
from motion_grammar_addon.synthesis.violations import Tolerances
from motion_grammar_addon.synthesis.weights import Weights
from motion_grammar_addon.tactics import analyse, load_diagram

PLAYS = Path(__file__).resolve().parents[2] / "motion_grammar_addon" / "data" / "plays"
TORSO = ("Hips", "Spine2", "Head")
# How far the sampler's proxy may be from the rendered joints: the render stitches clips at
# seams (rotations blended over 10 frames), which the proxy follows to first order only.
PROXY_SLACK = 0.1



@pytest.fixture(scope="module")
def feats(sample_library):
    return LibraryFeatures(sample_library)


@pytest.fixture(scope="module")
def ctx(feats):
    grammar = load_grammar("basketball")
    diagram = load_diagram(PLAYS / "pass_and_shoot.json")
    problem = compile_problem(diagram, analyse(diagram, grammar), grammar)
    return Context(problem, feats, Weights(), Tolerances())


def _state(feats, clip: int, pose) -> PlayerState:
    """One player performing one library clip from ``pose`` = (x, y, heading)."""
    clips = np.array([clip])
    inst = instantiate(feats, clips, np.asarray(pose, dtype=float))
    return PlayerState(tree=None, tokens=(feats.terminal_of[clip],), clips=clips, inst=inst,
                       anchor_tok=np.array([0]), extra=np.zeros(0, dtype=np.int64), g_user=0)


def _still(feats, terminal: str, metric) -> int:
    """The clip of ``terminal`` that travels less than 0.3 m and maximises ``metric(rows)``."""
    table = feats.table(terminal)
    best, score = -1, -math.inf
    for c in table.index:
        rows = slice(feats.offset[c], feats.offset[c] + feats.length[c])
        if np.hypot(*feats.path_rows[rows, :2].T).max() < 0.3 and metric(rows) > score:
            best, score = int(c), metric(rows)
    assert best >= 0, f"no {terminal} clip stays within 0.3 m"
    return best


def _torso_world(sample_library, clip: int, pose) -> np.ndarray:
    """Floor-plane Hips/Spine2/Head (F, 3) complex of a clip rigidly placed like the render
    (``scene.poses.place_clip``), from the engine's forward kinematics."""
    c = sample_library.clips[clip]
    rows = slice(c.offset, c.offset + c.length)
    root = np.asarray(sample_library.root_positions[rows], dtype=float)
    rot = np.asarray(sample_library.rotations[rows], dtype=float)
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    pr, pq, _ = place_clip(sample_library.skeleton, root, rot, *pose)
    sk = sample_library.skeleton
    pos = forward_positions(sk, pr, pq)[:, [sk.index(n) for n in TORSO], :2]
    return pos[..., 0] + 1j * pos[..., 1]


def test_body_proxy_is_the_placed_torso(sample_library, feats):
    """Within a clip the proxy is exactly the placed clip's pelvis, chest and head."""
    assert feats.body_names == ("pelvis", "chest", "head")
    rng = np.random.default_rng(0)
    for clip in rng.choice(len(sample_library.clips), 8, replace=False):
        pose = (rng.uniform(-5, 5), rng.uniform(0, 8), rng.uniform(-math.pi, math.pi))
        inst = instantiate(feats, np.array([clip]), np.asarray(pose))
        want = _torso_world(sample_library, int(clip), pose)
        assert np.abs(inst.body(feats) - want).max() < 1e-4, sample_library.clips[clip].clip_id
    # a leaning torso is well away from its root: that is what the root test missed
    assert np.abs(feats.body[:, 2]).max() > 0.4


def _leaning_pair(feats):
    """A guard clip leaning far forward, facing a standing idle player at the distance
    where the roots never come within 0.5 m but the torsos overlap."""
    lean = _still(feats, "guard", lambda r: feats.body[r, 2].real.max())
    idle = _still(feats, "idle", lambda r: -np.hypot(*feats.path_rows[r, :2].T).max())
    for gap in np.arange(0.46, 1.5, 0.02):
        a = _state(feats, lean, (0.0, 0.0, 0.0))
        b = _state(feats, idle, (gap, 0.0, math.pi))
        n = max(a.inst.num_frames, b.inst.num_frames)
        za, zb = a.inst.body_at(feats, np.arange(n)), b.inst.body_at(feats, np.arange(n))
        roots = np.abs(za[:, 0] - zb[:, 0]).min()
        bodies = np.abs(za[:, :, None] - zb[:, None, :]).min()
        if roots > 0.5 and bodies < 0.2:
            return a, b, gap
    pytest.fail("no distance where a leaning guard's torso reaches a standing player "
                "while the roots stay 0.5 m apart")


def test_overlapping_torsos_collide_though_roots_are_apart(ctx, feats):
    a, b, gap = _leaning_pair(feats)
    term = CollisionFactor(0, 1).evaluate(ctx, [a, b], report=True)
    assert term.energy > 0 and term.violations == 1
    row = term.table[0]
    assert row.rule == "collision" and row.value < row.tolerance == ctx.tol.collision_body
    assert "head" in row.detail or "chest" in row.detail
    blamed = {(p, k) for p, k, _e, _amount in term.blame}
    assert blamed == {(0, 0), (1, 0)}
    # the old test, roots only, sees nothing
    roots_only = Context(ctx.problem, feats, ctx.weights, Tolerances(collision_body=0.0))
    assert CollisionFactor(0, 1).evaluate(roots_only, [a, b]).energy == 0.0
    # the same two players well apart do not collide
    far = _state(feats, int(b.clips[0]), (gap + 1.5, 0.0, math.pi))
    assert CollisionFactor(0, 1).evaluate(ctx, [a, far]).energy == 0.0
    # nor when they touch on purpose: a screen's contact window around the event
    window = [(0, 1, 0)]                  # (element, player, anchor): b's clip event
    wide = Context(ctx.problem, feats, ctx.weights, Tolerances(contact_window=10 ** 6))
    assert CollisionFactor(0, 1, window).evaluate(wide, [a, b]).energy == 0.0
    narrow = CollisionFactor(0, 1, window).evaluate(ctx, [a, b])
    assert narrow.energy <= term.energy


def test_pelvis_rule_is_the_root_rule(ctx, feats):
    """Two pelvises closer than Tolerances.collision collide even with upright torsos."""
    idle = _still(feats, "idle", lambda r: -np.hypot(*feats.path_rows[r, :2].T).max())
    a = _state(feats, idle, (0.0, 0.0, math.pi / 2))
    d = ctx.tol.collision - 0.05
    b = _state(feats, idle, (d, 0.0, math.pi / 2))    # side by side, upright
    za, zb = a.inst.body(feats), b.inst.body(feats)
    if np.abs(za[:, :, None] - zb[:, None, :]).min() < ctx.tol.collision_body:
        pytest.skip("the idle clip leans sideways: not a pure pelvis case")
    term = CollisionFactor(0, 1).evaluate(ctx, [a, b], report=True)
    assert term.energy > 0
    assert term.table[0].tolerance == ctx.tol.collision and "pelvis" in term.table[0].detail


def test_proxy_follows_the_rendered_stitched_motion(sample_library, feats):
    """Across seams the render blends clips; the proxy of the plan's own placements
    (steering included) follows the rendered joints within PROXY_SLACK."""
    grammar = load_grammar("basketball")
    res = synthesize(PLAYS / "pass_and_shoot.json", sample_library, grammar, seed=0,
                     time_limit=20, chains=1)
    torsos = _rendered_torsos(res.plan, sample_library)
    n = res.plan["frame_count"]
    for player in res.plan["players"]:
        # the clips inside the scene (the plan cuts the last ones at its end)
        inside = [c for c in player["clips"] if c["end_frame"] < n]
        clips = np.array([sample_library.index_of(c["clip_id"]) for c in inside])
        lengths = feats.length[clips]
        rows = np.concatenate([feats.offset[c] + np.arange(feats.length[c]) for c in clips])
        place = np.array([[c["x"], c["y"], math.radians(c["heading_deg"])]
                          for c in inside] + [[0.0, 0.0, 0.0]])
        path = np.asarray(player["root_path"], dtype=float)[:rows.shape[0]].copy()
        path[:, 2] = np.radians(path[:, 2])
        body = place_body(feats, path, rows[:path.shape[0]], clips, lengths, place)
        # where the scene cuts a clip, the render still blends the last whole clip into it
        # over the stitch window, which a proxy of the whole clips alone cannot know
        keep = body.shape[0] - (STITCH_FRAMES if len(inside) < len(player["clips"]) else 0)
        rendered = torsos[player["id"]][:keep]
        assert np.abs(body[:keep] - rendered).max() < PROXY_SLACK, player["id"]


def _rendered_torsos(plan, sample_library) -> dict[str, np.ndarray]:
    sk = sample_library.skeleton
    joints = [sk.index(n) for n in TORSO]
    out = {}
    for pid, m in player_motions(plan, sample_library).items():
        pos = forward_positions(sk, m.root_positions, m.rotations)[:, joints, :2]
        out[pid] = pos[..., 0] + 1j * pos[..., 1]
    return out


# (with the roots-only test, backdoor seed 0 and screen seed 1 came out with torsos
# 0.03 m apart for 17-57 frames; see bench/bench_collision.py)
@pytest.mark.parametrize("name,seed", [("pass_and_shoot", 0), ("backdoor", 0), ("screen", 1)])
def test_synthesised_play_has_no_torso_interpenetration(name, seed, sample_library):
    """On what Blender renders (stitched, foot-locked), no two players' torso/head joints
    come closer than the body radius (less the proxy's slack), except the screener and the
    screened defender around the screen."""
    grammar = load_grammar("basketball")
    res = synthesize(PLAYS / f"{name}.json", sample_library, grammar, seed=seed, **BUDGET,
                     chains=2)
    assert res.feasible, res.violations
    tol = Tolerances()
    torsos = _rendered_torsos(res.plan, sample_library)
    n = res.plan["frame_count"]
    frames = np.arange(n)
    screens = [({e["player"], e["on"]}, e["frame"]) for e in res.plan["events"]
               if e["type"] == "screen"]
    ids = sorted(torsos)
    worst = math.inf
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            d = np.abs(torsos[a][:, :, None] - torsos[b][:, None, :]).reshape(n, -1).min(1)
            free = np.ones(n, dtype=bool)
            for pair, f in screens:
                if pair == {a, b}:
                    free &= np.abs(frames - f) > tol.contact_window
            if free.any():
                worst = min(worst, float(d[free].min()))
                assert d[free].min() > tol.collision_body - PROXY_SLACK, (
                    f"{a} and {b} interpenetrate at frame {int(frames[free][np.argmin(d[free])])}"
                    f": {d[free].min():.2f} m")
    assert math.isfinite(worst)
