"""Scripts become scene plans through the same synthesiser as the tactics board.

Real library (the shipped SNU sample), real spaCy and GloVe; each animation runs a short,
seeded synthesis.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.errors import TextError
from motion_grammar_addon.progress import Progress
from motion_grammar_addon.scene.evaluate import evaluate_plan
from motion_grammar_addon.text import extract_script
from motion_grammar_addon.text.animate import ScriptPlayError, animate_script
from motion_grammar_addon.text.staging import stage_script
from motion_grammar_addon.tactics import analyse, load_diagram

REPO = Path(__file__).resolve().parents[2]


pytestmark = pytest.mark.usefixtures("vector_cache")


def _player(plan: dict, pid: str) -> dict:
    return next(p for p in plan["players"] if p["id"] == pid)


def test_basketball_script_stages_a_valid_diagram(library_mapper):
    parsed = extract_script("A3 sets a screen on D2 and A2 cuts to the basket. "
                            "A1 passes the ball to A2. A2 shoots.")
    staging = stage_script(parsed, library_mapper)
    diagram = load_diagram(staging.diagram)          # valid diagram@1
    analysis = analyse(diagram, "basketball")        # and a feasible play
    assert analysis.ball_holder == "A1"
    kinds = [(e.type, e.player) for e in diagram.elements]
    assert ("screen", "A3") in kinds and ("move", "A2") in kinds and ("shoot", "A2") in kinds
    assert {p.id: p.team for p in diagram.players}["D2"] == "defense"
    labels = {(c["character"], c["verb"]): c["label"] for c in staging.choices}
    assert labels[("A2", "cut")] in {"run", "walk"} and labels[("A3", "screen")] == "screen"


def test_script_to_plan_acts_out_the_pass_and_layup(sample_library, library_mapper):
    reports = []
    result = animate_script("A1 passes the ball to A2, who drives to the basket and lays it in.",
                            sample_library, mapper=library_mapper, seed=1, time_limit=8.0,
                            progress=reports.append)
    plan = result.plan
    # one progress record all the way (reading, then the sampler's rounds)
    assert all(isinstance(r, Progress) for r in reports)
    assert {"reading", "sampling"} <= {r.stage for r in reports}
    # the scene Blender writes (ScriptResult.scene) is the plan's own evaluation, made once
    # by the synthesiser, with the script's plan (its text section) as its plan
    again = evaluate_plan(plan, sample_library)
    assert result.scene.plan is plan and list(result.scene.players) == list(again.players)
    for pid in again.players:
        assert np.array_equal(result.scene.world_positions(pid), again.world_positions(pid))
    assert np.array_equal(result.scene.ball, again.ball)
    assert plan["format"] == "motion-grammar/plan@1" and result.feasible, plan["violations"]
    a1, a2 = _player(plan, "A1"), _player(plan, "A2")
    assert "pass" in a1["action_string"]
    assert a2["action_string"].index("catch") < a2["action_string"].index("layup")
    events = {(e["type"], e["player"]) for e in plan["events"]}
    assert {("release", "A1"), ("catch", "A2"), ("shot", "A2")} <= events
    shot = next(e for e in plan["events"] if e["type"] == "shot")
    assert np.hypot(*shot["at"]) <= 2.5 + 0.3            # a layup is near the rim
    assert plan["text"]["f_word"] > 0 and len(plan["text"]["choices"]) == 3


def test_everyday_script_walks_to_the_named_place(sample_library, library_mapper):
    door = (3.0, 8.5)
    result = animate_script("Alice walks to the door.", sample_library, mapper=library_mapper,
                            scene={"door": door}, seed=0, time_limit=6.0)
    path = np.asarray(_player(result.plan, "Alice")["root_path"])
    assert np.hypot(*(path[-1, :2] - door)) < 1.0
    assert np.hypot(*(path[0, :2] - door)) > 1.5
    assert result.plan["text"]["places"]["door"] == list(door)


def test_unknown_place_is_reported_and_placed(library_mapper):
    parsed = extract_script("Bob runs to the fountain.")
    staging = stage_script(parsed, library_mapper)
    assert any(p.word == "fountain" and "not in the scene" in p.message
               for p in staging.problems)
    assert "fountain" in staging.places


def test_script_without_actions_is_refused(sample_library, library_mapper):
    with pytest.raises(TextError, match="no action"):
        animate_script("The sky is blue.", sample_library, mapper=library_mapper)


def test_cli_text_animate_writes_a_plan(tmp_path):
    script = tmp_path / "play.txt"
    script.write_text("A1 passes to A2. A2 shoots.")
    out = tmp_path / "play.plan.json"
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "text", "animate",
                          "--file", str(script), "--out", str(out), "--time-limit", "6"],
                         capture_output=True, text=True, timeout=300, cwd=REPO,
                         env={**__import__("os").environ,
                              "MOTION_GRAMMAR_CACHE": str(tmp_path / "cache")})
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    plan = json.loads(out.read_text())
    assert summary["feasible"] == plan["feasible"]
    assert {p["id"] for p in plan["players"]} == {"A1", "A2"}
    assert "'shoots'" in res.stderr                       # the parser mistake is reported


def test_cli_text_map_lists_labels_top_first(tmp_path):
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "text", "map",
                          "stroll", "dunk", "--json"], capture_output=True, text=True,
                         timeout=300, cwd=REPO,
                         env={**__import__("os").environ,
                              "MOTION_GRAMMAR_CACHE": str(tmp_path / "cache")})
    assert res.returncode == 0, res.stderr
    verbs = json.loads(res.stdout)["verbs"]
    stroll = verbs[0]["posterior"]
    assert stroll[0]["label"] == "walk"
    assert all(a["p"] >= b["p"] for a, b in zip(stroll, stroll[1:]))
    assert verbs[1]["posterior"][0]["label"] == "layup"


EXAMPLE = ("Tom dribbles toward the basket while Jerry runs to the corner. "
           "Tom passes the ball to Jerry. Jerry catches it and shoots.")


def test_the_brief_example_animates_tom_to_jerry_to_the_shot(sample_library, library_mapper):
    result = animate_script(EXAMPLE, sample_library, mapper=library_mapper, seed=0,
                            time_limit=5.0)
    plan = result.plan
    assert result.feasible, plan["violations"]
    ball = [(e["type"], e["player"]) for e in plan["events"]
            if e["type"] in {"release", "catch", "shot"}]
    assert ball == [("release", "Tom"), ("catch", "Jerry"), ("shot", "Jerry")]
    tom = _player(plan, "Tom")["action_string"]
    assert "dribble" in tom and tom.index("dribble") < tom.index("pass")
    labels = {(c["character"], c["verb"]): c["label"] for c in plan["text"]["choices"]}
    assert labels[("Tom", "dribble")] == "dribble" and labels[("Jerry", "shoot")] == "shoot"
    assert ("Jerry", "catch") not in labels           # the catch is the pass's other side


@pytest.mark.parametrize("text,receiver", [("A1 passes the ball to A2.", "A2"),
                                           ("Emma hands the cup to Liam.", "Liam")])
def test_a_script_may_end_with_the_ball_held(text, receiver, sample_library, library_mapper):
    """The shipped grammar lets a catch end a player's part (the thesis appendix does not:
    there the receiver had to pass or shoot, and the scene was infeasible)."""
    result = animate_script(text, sample_library, mapper=library_mapper, seed=0,
                            time_limit=5.0)
    plan = result.plan
    assert result.feasible, plan["violations"]
    assert [e["type"] for e in plan["events"] if e["type"] in {"release", "catch", "shot"}] \
        == ["release", "catch"]
    tokens = _player(plan, receiver)["action_string"]
    assert {"catch", "hold"} & set(tokens) and not {"pass", "shoot", "layup"} & set(tokens)


def test_an_impossible_play_is_reported_at_the_sentence_and_word(sample_library,
                                                                 library_mapper):
    """A1 shoots after giving the ball away: the problem is the diagram's record placed at
    'shoots' in sentence 2 (its element, sentence and word set, nothing parsed back out of
    the message), named by its words, with the diagram's fix as the hint."""
    with pytest.raises(ScriptPlayError) as info:
        animate_script("A1 passes the ball to A2. A1 shoots from the wing.", sample_library,
                       mapper=library_mapper, time_limit=2.0)
    exc = info.value
    assert isinstance(exc, TextError) and len(exc.script_problems) == 1
    problem = exc.script_problems[0]
    assert (problem.sentence, problem.word) == (1, "shoots")
    assert problem.message.startswith("A1's shoot: ") and "two ball holders" in \
        problem.message
    staging = stage_script(extract_script("A1 passes the ball to A2. A1 shoots from the "
                                          "wing."), library_mapper)
    assert staging.diagram["elements"][problem.element]["type"] == "shoot"
    assert problem.player == "A1" and "pass from A2 to A1" in problem.hint
    assert problem.severity == "error" and exc.problems == [str(problem)]


def test_two_elements_of_the_same_verb_are_told_apart_by_their_sentences(library_mapper):
    """The brief's message named "element 2 (shoot Jerry)" and "element 3 (shoot Jerry)":
    every element now says which words it was staged from."""
    parsed = extract_script("Tom shoots. Jerry runs to the corner. Tom passes the ball to "
                            "Jerry. Jerry shoots.")
    staging = stage_script(parsed, library_mapper)
    names = [staging.describe_element(i) for i in range(len(staging.diagram["elements"]))]
    assert len(set(names)) == len(names), names
    assert names[0] == "'shoots' (Tom's shoot, sentence 1)"


def test_a_catch_no_pass_explains_is_not_staged_as_a_second_shot(library_mapper):
    staging = stage_script(extract_script("A2 catches the ball and shoots from the wing."),
                           library_mapper)
    kinds = [e["type"] for e in staging.diagram["elements"]]
    assert kinds == ["shoot"], staging.diagram["elements"]
    analyse(load_diagram(staging.diagram), "basketball")      # a feasible play


@pytest.mark.parametrize("text", ["Emma hands the cup to Liam.",
                                  "A1 passes to A3. A3 swings the ball to A4."])
def test_a_handover_is_staged_as_a_pass_whatever_the_verb(library_mapper, text):
    staging = stage_script(extract_script(text), library_mapper)
    assert all(c["label"] == "pass" for c in staging.choices), staging.choices
    assert all(p["team"] == "offense" for p in staging.diagram["players"])
