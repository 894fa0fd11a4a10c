"""Synthesis on the real shipped sample library: every shipped play reaches a scene without
violations, and an independent checker written here (from the plan file alone, not the
sampler's bookkeeping) agrees; incremental updates, seeds, refusal and cancel."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from synthesis_support import BUDGET
from motion_grammar_addon.errors import DiagramError
from motion_grammar_addon.library import default_library_path
from motion_grammar_addon.synthesis import CancelToken, read_plan, synthesize, write_plan

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"
PLAY_NAMES = sorted(p.stem for p in PLAYS.glob("*.json"))

# The checker's own tolerances (the documented ones of docs/synthesis.md, restated here).
TOL = {"start": 0.05, "path_end": 1.0, "pass_facing": 60.0, "shot_facing": 50.0,
       "speed_min": 4.0, "speed_max": 14.0, "synch": 5, "layup_max": 2.8, "shoot_min": 1.2,
       "screen_gap": 5, "screen_contact": 1.6, "collision": 0.45, "contact_window": 30}




def _angle(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def check_plan(plan: dict) -> list[str]:
    """Recompute the violations of a plan@1 file from its own data only (the tests'
    independent checker: one function a plan@1 rule, so a failure names the rule)."""
    n = plan["frame_count"]
    players = {p["id"]: p for p in plan["players"]}
    paths = {pid: np.asarray(p["root_path"], dtype=float) for pid, p in players.items()}
    problems = _completeness_problems(plan, players, paths)
    problems += _start_problems(plan["diagram"], paths)
    events = plan["events"]
    by_element: dict[int, list[dict]] = {}
    for e in events:
        by_element.setdefault(e["element"], []).append(e)
    for idx, el in enumerate(plan["diagram"]["elements"]):
        evs = {e["type"]: e for e in by_element.get(idx, [])}
        if el["type"] == "pass":
            problems += _pass_problems(idx, el, evs, paths, plan)
        elif el["type"] == "shoot":
            problems += _shot_problems(idx, el, evs, paths, n)
        elif el["type"] == "screen":
            problems += _screen_problems(idx, el, evs, paths, n)
            if evs.get("screen") is None or evs.get("push") is None:
                continue                     # no screen events: no path end to reach either
        if el["type"] in ("move", "screen", "feint"):
            problems += _path_end_problems(idx, el, events, paths, n)
    return problems + _collision_problems(players, events, paths, n)


def _completeness_problems(plan: dict, players: dict, paths: dict) -> list[str]:
    """A root pose per frame, a ball position per frame, contiguous clips placed on the path."""
    n = plan["frame_count"]
    problems = []
    for pid, p in players.items():
        if paths[pid].shape != (n, 3):
            problems.append(f"{pid}: root_path has {len(paths[pid])} rows for {n} frames")
        frame = 0
        for c in p["clips"]:
            if c["start_frame"] != frame:
                problems.append(f"{pid}: clip {c['clip_id']} starts at {c['start_frame']}")
            frame = c["end_frame"] + 1
            if c["start_frame"] < n:
                row = paths[pid][c["start_frame"]]
                if math.hypot(row[0] - c["x"], row[1] - c["y"]) > 1e-3:
                    problems.append(f"{pid}: root path disagrees with clip placement")
        if [c["terminal"] for c in p["clips"]] != p["action_string"]:
            problems.append(f"{pid}: clips do not follow the action string")
    if np.asarray(plan["ball"]).shape != (n, 3):
        problems.append("ball path is not one [x, y, z] per frame")
    return problems


def _start_problems(diagram: dict, paths: dict) -> list[str]:
    """Start positions (f_pos): every player starts on its circle."""
    problems = []
    for d in diagram["players"]:
        pos = paths[d["id"]][0, :2]
        if np.hypot(*(pos - d["at"])) > TOL["start"]:
            problems.append(f"{d['id']}: starts {np.hypot(*(pos - d['at'])):.2f} m off its circle")
    return problems


def _pass_problems(idx: int, el: dict, evs: dict, paths: dict, plan: dict) -> list[str]:
    """A pass has its release and catch, a flight time the ball's speed allows, and a passer
    facing the receiver."""
    n = plan["frame_count"]
    rel, cat = evs.get("release"), evs.get("catch")
    if rel is None or cat is None:
        return [f"element {idx}: pass without release and catch events"]
    problems = []
    pr = paths[el["from"]][min(rel["frame"], n - 1)]
    pc = paths[el["to"]][min(cat["frame"], n - 1)]
    d = math.hypot(pc[0] - pr[0], pc[1] - pr[1])
    dt = cat["frame"] - rel["frame"]
    lo = d / TOL["speed_max"] * plan["fps"] - TOL["synch"]
    hi = d / TOL["speed_min"] * plan["fps"] + TOL["synch"]
    if not lo - 1 <= dt <= hi + 1:
        problems.append(f"element {idx}: catch {dt} frames after release, not in "
                        f"[{lo:.0f}, {hi:.0f}] for {d:.1f} m")
    face = math.degrees(math.atan2(pc[1] - pr[1], pc[0] - pr[0]))
    if _angle(face, pr[2]) > TOL["pass_facing"] + 1:
        problems.append(f"element {idx}: passer faces {_angle(face, pr[2]):.0f} deg off")
    return problems


def _shot_problems(idx: int, el: dict, evs: dict, paths: dict, n: int) -> list[str]:
    """A shot event, a layup near the rim, a jump shot not under it, the shooter facing it."""
    shot = evs.get("shot")
    if shot is None:
        return [f"element {idx}: no shot event"]
    problems = []
    ps = paths[el["player"]][min(shot["frame"], n - 1)]
    d = math.hypot(ps[0], ps[1])
    if shot["terminal"] == "layup" and d > TOL["layup_max"] + 0.05:
        problems.append(f"element {idx}: layup from {d:.2f} m")
    if shot["terminal"] == "shoot" and d < TOL["shoot_min"] - 0.05:
        problems.append(f"element {idx}: jump shot from {d:.2f} m")
    face = math.degrees(math.atan2(-ps[1], -ps[0]))
    if _angle(face, ps[2]) > TOL["shot_facing"] + 1:
        problems.append(f"element {idx}: shooter faces {_angle(face, ps[2]):.0f} deg off")
    return problems


def _screen_problems(idx: int, el: dict, evs: dict, paths: dict, n: int) -> list[str]:
    """A screen has its screen and push events close in time, screener and defender in
    contact."""
    scr, push = evs.get("screen"), evs.get("push")
    if scr is None or push is None:
        return [f"element {idx}: screen without screen and push events"]
    problems = []
    if abs(scr["frame"] - push["frame"]) > TOL["screen_gap"]:
        problems.append(f"element {idx}: push {push['frame'] - scr['frame']} frames off")
    a = paths[el["player"]][min(scr["frame"], n - 1)]
    b = paths[el["on"]][min(scr["frame"], n - 1)]
    if math.hypot(a[0] - b[0], a[1] - b[1]) > TOL["screen_contact"] + 0.01:
        problems.append(f"element {idx}: screen contact {math.hypot(a[0]-b[0], a[1]-b[1]):.2f} m")
    return problems


def _path_end_problems(idx: int, el: dict, events: list[dict], paths: dict, n: int) -> list[str]:
    """The path's end must be reached by the player's next event (or its last frame)."""
    pid = el["player"]
    later = sorted(e["frame"] for e in events if e["player"] == pid
                   and e["element"] > idx and e["type"] != "release")
    mine = [e for e in events if e["player"] == pid and e["element"] == idx]
    # the end of a drawn path is met at the first later event of this player
    # (a feint happens along its path, so its own event does not end the path)
    frames = ([mine[0]["frame"]] if mine and el["type"] != "feint" else []) + later
    end = np.asarray(el["path"][-1])
    reach = np.hypot(*(paths[pid][:, :2] - end).T)
    window = reach[: (min(frames) + 1 if frames else n)]
    if window.min() > TOL["path_end"] + 0.01:
        return [f"element {idx}: {pid} never comes within "
                f"{TOL['path_end']} m of its path end ({window.min():.2f} m)"]
    return []


def _collision_problems(players: dict, events: list[dict], paths: dict, n: int) -> list[str]:
    """Collisions between roots, except screener and screened defender around the screen."""
    problems = []
    ids = sorted(players)
    contact = []
    for e in events:
        if e["type"] == "screen":
            contact.append(({e["player"], e["on"]}, e["frame"]))
    frames = np.arange(0, n, 2)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            d = np.hypot(*(paths[a][frames, :2] - paths[b][frames, :2]).T)
            hit = d < TOL["collision"]
            for pair, f in contact:
                if pair == {a, b}:
                    hit &= np.abs(frames - f) > TOL["contact_window"]
            if hit.any():
                problems.append(f"{a} and {b} collide at frame {frames[np.argmax(hit)]}")
    return problems


@pytest.mark.parametrize("name", PLAY_NAMES)
def test_each_play_reaches_a_scene_without_violations(name, sample_library, grammar, tmp_path):
    res = synthesize(PLAYS / f"{name}.json", sample_library, grammar, seed=1, **BUDGET,
                     chains=2)
    assert res.feasible, f"{name}: {res.violations}"
    assert res.violations == []
    out = write_plan(res.plan, tmp_path / "plan.json")
    plan = read_plan(out)                           # what Blender would read
    assert plan["format"] == "motion-grammar/plan@1"
    assert check_plan(plan) == []
    # the checker is not a rubber stamp: a shifted start or a late catch is caught
    broken = copy.deepcopy(plan)
    broken["players"][0]["root_path"][0][0] += 0.5
    assert check_plan(broken)


def test_checker_catches_bad_timing(sample_library, grammar):
    res = synthesize(PLAYS / "pass_and_shoot.json", sample_library, grammar, seed=0, time_limit=20,
                     chains=1)
    plan = copy.deepcopy(res.plan)
    catch = next(e for e in plan["events"] if e["type"] == "catch")
    catch["frame"] += 60
    assert any("after release" in p for p in check_plan(plan))


def _edited(diagram: dict, dx: float) -> dict:
    """Move the first offensive player's circle (and its first path point) a little."""
    d = copy.deepcopy(diagram)
    d["players"][0]["at"][0] += dx
    for e in d["elements"]:
        if e.get("player") == d["players"][0]["id"] and "path" in e:
            e["path"][0][0] += dx
            break
    return d


def test_incremental_update_is_faster_and_feasible(sample_library, grammar):
    base = json.loads((PLAYS / "screen.json").read_text())
    first = synthesize(base, sample_library, grammar, seed=1, chains=2, **BUDGET)
    assert first.feasible
    edited = _edited(base, 0.3)
    scratch = synthesize(edited, sample_library, grammar, seed=4, chains=2, **BUDGET)
    inc = synthesize(edited, sample_library, grammar, seed=4, chains=2, init=first.plan,
                     **BUDGET)
    assert inc.feasible, inc.violations
    assert check_plan(inc.plan) == []
    assert inc.stats["reused_players"] == len(base["players"])
    assert inc.stats["rounds"] < scratch.stats["rounds"]
    assert inc.plan["players"][0]["root_path"][0][0] == pytest.approx(
        edited["players"][0]["at"][0], abs=1e-3)


def test_seeded_runs_reproduce(sample_library, grammar):
    a = synthesize(PLAYS / "backdoor.json", sample_library, grammar, seed=7, chains=2, **BUDGET)
    b = synthesize(PLAYS / "backdoor.json", sample_library, grammar, seed=7, chains=2, **BUDGET)
    assert a.feasible and b.feasible
    strip = lambda plan: [(p["action_string"], [c["clip_id"] for c in p["clips"]])
                          for p in plan["players"]]
    assert strip(a.plan) == strip(b.plan)
    assert a.neg_log_p == pytest.approx(b.neg_log_p)
    assert a.plan["players"][0]["root_path"] == b.plan["players"][0]["root_path"]


def test_infeasible_diagram_is_refused_before_sampling(sample_library, grammar, tmp_path):
    two_holders = {
        "format": "motion-grammar/diagram@1", "name": "two balls", "court": "fiba-half",
        "players": [{"id": "A1", "team": "offense", "at": [-2.0, 6.0]},
                    {"id": "A2", "team": "offense", "at": [2.0, 6.0]},
                    {"id": "A3", "team": "offense", "at": [0.0, 8.0]}],
        "elements": [{"type": "pass", "from": "A1", "to": "A3"},
                     {"type": "shoot", "player": "A2"}]}
    t = time.perf_counter()
    with pytest.raises(DiagramError) as err:
        synthesize(two_holders, sample_library, grammar, time_limit=30)
    assert time.perf_counter() - t < 5.0
    assert any(p.element == 0 and p.player == "A1" and "A2 holds the ball" in p.message
               for p in err.value.problems)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(two_holders))
    out = tmp_path / "plan.json"
    proc = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "synthesize", str(path),
                           "--library", str(default_library_path()), "--out", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "element" in proc.stderr
    assert not out.exists()


def test_cancel_stops_quickly_with_the_best_so_far(sample_library, grammar):
    token = CancelToken()
    box = {}
    worker = threading.Thread(target=lambda: box.update(res=synthesize(
        PLAYS / "weave_pass.json", sample_library, grammar, seed=0, time_limit=60, chains=2,
        cancel=token, until_feasible=False)))     # keeps sampling until cancelled
    worker.start()
    time.sleep(1.5)
    token.cancel()
    t = time.perf_counter()
    worker.join(10)
    assert not worker.is_alive()
    res = box["res"]
    assert res.stats["stop_latency"] < 0.2
    assert time.perf_counter() - t < 2.0
    assert res.stats["stopped_by"] == "cancelled"
    assert len(res.plan["players"]) == 3 and res.plan["frame_count"] > 0
    # a callback works too
    calls = {"n": 0}

    def stop_soon() -> bool:
        calls["n"] += 1
        return calls["n"] > 3
    res2 = synthesize(PLAYS / "weave_pass.json", sample_library, grammar, seed=0, time_limit=60,
                      chains=1, cancel=CancelToken(stop_soon), until_feasible=False)
    assert res2.stats["stopped_by"] == "cancelled" and res2.seconds < 10


def test_cli_writes_plan_and_summary(tmp_path):
    out = tmp_path / "plan.json"
    proc = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "synthesize",
                           str(PLAYS / "pass_and_shoot.json"), "--library",
                           str(default_library_path()), "--out", str(out), "--seed", "2",
                           "--time-limit", "20", "--chains", "2", "--json"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(summary) == {"feasible", "violations", "seconds", "neg_log_p"}
    assert summary["feasible"] is True
    assert "round" in proc.stderr and "accept" in proc.stderr
    plan = json.loads(out.read_text())
    assert check_plan(plan) == []
    proc2 = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "synthesize",
                            str(PLAYS / "pass_and_shoot.json"), "--library",
                            str(default_library_path()), "--out", str(tmp_path / "p2.json"),
                            "--init", str(out), "--json"],
                           cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc2.returncode == 0, proc2.stderr
    assert json.loads(proc2.stdout.strip().splitlines()[-1])["feasible"] is True
