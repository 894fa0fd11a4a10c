"""Plays that hold up frame by frame (issue 13), on the real library: every shipped play and
the five-on-five sets, several seeds, pass a checker written here from the plan file alone
(no engine code): every player has a clip on every frame but for at most 0.5 s, the ball
never jumps more than 0.6 m between frames nor sinks into the floor, and every pass is
released before it is caught, at a ball speed inside the plan's tolerance band."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from synthesis_support import BUDGET
from motion_grammar_addon.synthesis import read_plan, synthesize, write_plan
from motion_grammar_addon.synthesis.check import check_plan as engine_check

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"
FIVE_ON_FIVE = sorted(p.stem for p in PLAYS.glob("*.json")
                      if len(json.loads(p.read_text())["players"]) == 10)
THREE_ON_THREE = sorted(p.stem for p in PLAYS.glob("*.json") if p.stem not in FIVE_ON_FIVE)

FROZEN_S = 0.5          # the limits, restated here
BALL_STEP = 0.6
BALL_RADIUS = 0.12


def frame_problems(plan: dict) -> list[str]:
    """Frame-by-frame problems of a plan@1 file, from its own data only."""
    out = []
    n, fps = int(plan["frame_count"]), float(plan["fps"])
    for p in plan["players"]:
        covered = np.zeros(n, dtype=bool)
        for c in p["clips"]:
            covered[max(0, c["start_frame"]):min(n, c["end_frame"] + 1)] = True
        if not covered.any():
            out.append(f"{p['id']}: no motion at all")
            continue
        idle = ~covered
        run = longest = 0
        for f in idle:
            run = run + 1 if f else 0
            longest = max(longest, run)
        if longest > FROZEN_S * fps:
            out.append(f"{p['id']}: frozen for {longest} frames")
    ball = np.asarray(plan["ball"], dtype=float)
    if ball.shape != (n, 3):
        return out + [f"ball has shape {ball.shape}"]
    steps = np.linalg.norm(ball[1:] - ball[:-1], axis=1)
    if steps.max() > BALL_STEP:
        out.append(f"ball jumps {steps.max():.2f} m at frame {int(steps.argmax()) + 1}")
    if ball[:, 2].min() < BALL_RADIUS - 0.01:
        out.append(f"ball at z {ball[:, 2].min():.3f} m, inside the floor")
    tol = plan["tolerances"]
    catches = {(e["element"], e["to"]): e for e in plan["events"] if e["type"] == "catch"}
    for rel in (e for e in plan["events"] if e["type"] == "release"):
        cat = catches.get((rel["element"], rel["to"]))
        if cat is None:
            out.append(f"pass {rel['element']}: no catch")
            continue
        r, c = rel["frame"], cat["frame"]
        if c - r < 3:
            out.append(f"pass {rel['element']}: catch {c} not after release {r}")
            continue
        d = float(np.linalg.norm(ball[c] - ball[r]))
        speed = d * fps / (c - r)
        short_ok = (c - r) <= 0.5 * fps        # a handoff may be slower than a lob
        if speed > tol["ball_speed_max"] + 1e-6 or (speed < tol["ball_speed_min"] - 1e-6
                                                    and not short_ok):
            out.append(f"pass {rel['element']}: ball at {speed:.1f} m/s ({d:.2f} m, {c - r} "
                       f"frames)")
        # between release and catch the ball is in the air: no frame-step faster than a
        # bullet pass with gravity
        if steps[r:c].max() > (tol["ball_speed_max"] + 3) / fps:
            out.append(f"pass {rel['element']}: ball flies {steps[r:c].max() * fps:.1f} m/s")
    return out


def _plan(name: str, seed: int, sample_library, grammar, tmp_path: Path,
          feasible: bool = True) -> dict:
    res = synthesize(PLAYS / f"{name}.json", sample_library, grammar, seed=seed,
                     chains=2, **BUDGET)
    assert res.feasible or not feasible, f"{name} seed {seed}: {res.violations}"
    return read_plan(write_plan(res.plan, tmp_path / f"{name}_{seed}.plan.json"))


def test_there_are_five_on_five_sets():
    assert len(FIVE_ON_FIVE) >= 4, FIVE_ON_FIVE


CASES = [(name, seed) for name in FIVE_ON_FIVE + THREE_ON_THREE for seed in (0, 3)]


@pytest.mark.parametrize("name, seed", CASES)
def test_play_holds_up_frame_by_frame(name, seed, sample_library, grammar, tmp_path):
    plan = _plan(name, seed, sample_library, grammar, tmp_path)
    assert frame_problems(plan) == []
    assert engine_check(plan) == [] and plan["feasible"] and plan["violations"] == []
    # every player is somebody on the court: nobody stands without clips, and players with
    # no element of their own still move (offense near its spot, defense after its man)
    for p in plan["players"]:
        assert p["action_string"], p["id"]
        assert p["clips"][-1]["end_frame"] >= plan["frame_count"] - 1 - 15, p["id"]


def test_checker_is_not_a_rubber_stamp(sample_library, grammar, tmp_path):
    """Frozen players, a caught-at-release pass, a bullet pass, a ball in the floor: both
    the checker here and the engine's (which decides ``feasible``) catch each."""
    plan = _plan("pass_and_shoot", 1, sample_library, grammar, tmp_path)
    cases = {}
    frozen = copy.deepcopy(plan)
    frozen["players"][0]["clips"] = frozen["players"][0]["clips"][:1]
    cases["frozen"] = frozen
    none = copy.deepcopy(plan)
    none["players"][1]["clips"] = []
    cases["motionless"] = none
    rel = next(e for e in plan["events"] if e["type"] == "release")
    same = copy.deepcopy(plan)
    next(e for e in same["events"] if e["type"] == "catch")["frame"] = rel["frame"]
    cases["pass_order"] = same
    fast = copy.deepcopy(plan)          # 1.6 m in 3 frames: 16 m/s, steps under 0.6 m
    f = rel["frame"]
    for k in range(1, 4):
        fast["ball"][f + k] = list(np.asarray(fast["ball"][f]) + [1.6 * k / 3, 0.0, 0.0])
    next(e for e in fast["events"] if e["type"] == "catch")["frame"] = f + 3
    cases["ball_speed"] = fast
    sunk = copy.deepcopy(plan)
    sunk["ball"][5][2] = 0.02
    cases["ball_floor"] = sunk
    jump = copy.deepcopy(plan)
    jump["ball"][7] = list(np.asarray(jump["ball"][7]) + [0.0, 0.0, 0.9])
    cases["ball_jump"] = jump
    for rule, broken in cases.items():
        assert frame_problems(broken), rule
        assert rule in {v["rule"] for v in engine_check(broken)}, rule


def test_shot_ball_reaches_the_rim_then_falls_bounces_and_rolls(sample_library, grammar,
                                                                  tmp_path):
    plan = _plan("pass_and_shoot", 0, sample_library, grammar, tmp_path, feasible=False)
    shot = next(e for e in plan["events"] if e["type"] == "shot")
    ball = np.asarray(plan["ball"], dtype=float)[shot["frame"]:]
    near_rim = np.linalg.norm(ball - [0.0, 0.0, 3.05], axis=1)
    top = int(near_rim.argmin())
    assert near_rim[top] < 0.05                              # the ball gets to the rim
    after = ball[top:]
    z = after[:, 2]
    low = int(z.argmin())
    # and then reaches the floor: frames sample the bounce, so the contact lies within one
    # frame step of the lowest frame (a ball falling at 5 m/s moves 0.17 m a frame)
    step = max(abs(z[max(low - 1, 0)] - z[low]), abs(z[min(low + 1, len(z) - 1)] - z[low]))
    assert z[low] < BALL_RADIUS + max(0.05, step), (z[low], step)
    assert z[low:].max() > z[low] + 0.3, "no bounce"         # falls, then bounces up again
    assert np.all(np.diff(after[:, :2], axis=0) ** 2 < 0.6 ** 2)


def test_players_without_elements_act_and_the_ball_follows_them(sample_library, grammar,
                                                                 tmp_path):
    """A five-on-five set: the players no element names are animated all play (offense
    near its spot, defense near its man), and nobody's string is empty."""
    name = FIVE_ON_FIVE[0]
    diagram = json.loads((PLAYS / f"{name}.json").read_text())
    named = set()
    for e in diagram["elements"]:
        named |= {e.get("player"), e.get("from"), e.get("to"), e.get("on")}
    plan = _plan(name, 1, sample_library, grammar, tmp_path, feasible=False)
    spots = {p["id"]: np.asarray(p["at"]) for p in diagram["players"]}
    marks = {p["id"]: p.get("marks") for p in diagram["players"]}
    roots = {p["id"]: np.asarray(p["root_path"])[:, :2] for p in plan["players"]}
    idle = [p for p in plan["players"] if p["id"] not in named]
    assert idle, "the set has off-ball players"
    for p in idle:
        travel = np.linalg.norm(np.diff(roots[p["id"]], axis=0), axis=1).sum()
        if p["team"] == "offense":
            assert np.linalg.norm(roots[p["id"]] - spots[p["id"]], axis=1).max() < 2.5
        else:
            man = marks[p["id"]]
            assert np.median(np.linalg.norm(roots[p["id"]] - roots[man], axis=1)) < 3.0
        assert travel > 0.05 or set(p["action_string"]) == {"idle"}, p["id"]
        assert math.isfinite(travel)


def test_loose_ball_meets_backboard_rim_and_floor():
    """The loose-ball physics on its own: thrown at the backboard it bounces back off the
    board's face, dropped on the rim's front it is knocked away, and each ends on the
    floor (never in it), rolling ever slower."""
    from motion_grammar_addon.scene.ball import loose_ball
    from motion_grammar_addon.tactics import court
    r = court.BALL_RADIUS
    board = loose_ball(np.array([0.2, 0.8, 3.4]), np.array([0.0, -5.0, 0.5]), 360, 30.0)
    assert board[:, 1].min() >= court.BACKBOARD_Y + r - 1e-6
    assert board[-1, 1] > board[:, 1].min() + 0.3            # it came back off the board
    rim_front = np.array([0.0, court.RIM_INNER_RADIUS + court.RIM_TUBE_RADIUS + 0.02, 3.6])
    rim = loose_ball(rim_front, np.zeros(3), 360, 30.0)
    assert rim[:, 1].max() > rim_front[1] + 0.1               # knocked off the front rim
    for path in (board, rim):
        assert path[:, 2].min() >= r - 1e-6
        assert abs(path[-1, 2] - r) < 1e-3                    # on the floor at the end
        speed = np.linalg.norm(np.diff(path[-30:], axis=0), axis=1)
        assert speed[-1] <= speed[0] + 1e-9
        assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() < BALL_STEP
