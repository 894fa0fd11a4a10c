"""Issue 18, session 6: the failure classes the second blind writer's scripts showed
(tests/data/scripts_blind_fresh.json, now a tuning set), each tested on sentences written
for these tests, in no measured set: vocabulary the reader did not know, possessive
defenders, pass verbs whose object is the receiver, "there", defenders at the ball, a push
through a screen, a pass's place by the annotation's convention."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motion_grammar_addon.text import extract_script
from motion_grammar_addon.text.evaluate import chains, evaluate_annotated
from motion_grammar_addon.text.staging import stage_script
from text_support import terminal_labels

pytestmark = pytest.mark.usefixtures("vector_cache")


@pytest.mark.parametrize("text,who,terminals", [
    ("Kai flashes to the high post.", "Kai", ["run"]),
    ("Rui comes free on the left wing.", "Rui", ["run"]),
    ("Bo splits the two defenders and scores.", "Bo", ["dribble", "shoot"]),
    ("Lee reverses it to Kim.", "Kim", ["catch"]),
    ("Ada feeds Bo in the post.", "Ada", ["pass"]),
    ("Cy inbounds the ball. Dee catches it near the sideline.", "Dee", ["catch"]),
    ("Eve lobs it to Ron, who drop-steps and lays it in.", "Ron",
     ["catch", "pivot_right", "layup"]),
    ("Abe pump fakes and drives to the rim.", "Abe", ["fake_shot", "dribble"]),
    ("Tim takes one dribble to his left and drains the jumper.", "Tim", ["dribble", "shoot"]),
    ("The two bigs crash the boards.", "big", ["run"]),
    ("D4 chases Ola around the screen.", "D4", ["run"]),
    ("Quinn posts up on the right block.", "Quinn", []),
])
def test_fresh_basketball_words_become_their_terminals(library_mapper, text, who, terminals):
    got = terminal_labels(text, library_mapper)
    assert got.get(who, []) == terminals, got


def test_a_pass_verb_names_its_receiver_and_the_receivers_place():
    got = chains(extract_script("Ada has the ball. Tess finds Ada in the corner. Ada feeds "
                                "Bo on the right block."))
    assert got["Ada"][1] == ["catch", "Tess", [["in", "corner"]]], got
    assert got["Bo"] == [["catch", "Ada", [["on", "right block"]]]], got
    # "there" is where the script last put the receiver
    got = chains(extract_script("Kim has the ball. Ivy slips to the short corner. Kim hits "
                                "her there."))
    assert got["Ivy"][-1] == ["catch", "Kim", [["at", "short corner"]]], got
    # a contact verb's object is still the one it happens to, off the court
    assert chains(extract_script("Alice kicks the ball to Bob."))["Bob"][0][0] == "catch"


def test_possessive_defenders_are_characters_of_their_own():
    got = chains(extract_script("Noa screens Eli's defender, and Eli curls to the elbow."))
    assert got["Noa"][0][:2] == ["screen", "Eli's defender"], got
    assert "Eli's defender" in got and got["Eli"][0][0] == "curl", got
    got = chains(extract_script("Max walks to the left block, with his defender playing "
                                "behind him."))
    assert got["his defender"] == [["play", "Max", []]], got


def test_defenders_go_at_the_ball_and_through_the_screen_against_the_screener():
    got = chains(extract_script("Pat sets a pick for Ann, and D2 runs into it. Ann shoots and "
                                "D3 goes up to block it. D5 rotates over."))
    assert got["D2"][-1][:2] == ["run", "Pat"], got
    assert got["Pat"][0][:2] == ["screen", "D2"], got      # the screen is on who hits it
    assert got["D3"] == [["block", None, [["on", "Ann"]]]], got
    assert got["D5"][0][2][-1] == ["on", "Ann"], got
    got = chains(extract_script("D1 and D2 trap Sol near half court."))
    assert got["D1"][0][:2] == ["trap", "Sol"] and got["D2"][0][:2] == ["trap", "Sol"], got


def test_names_outside_ascii_and_a_where_clause():
    got = chains(extract_script("Joaquín dribbles to the right wing, where Zoë sets a screen "
                                "for him."))
    assert got["Joaquín"][0] == ["dribble", None, [["to", "right wing"]]], got
    assert got["Zoë"][0][0] == "screen" and ["at", "right wing"] in got["Zoë"][0][2], got


def test_the_pass_place_convention_of_an_annotated_set(tmp_path, library_mapper):
    """The first writer puts a pass where it is thrown, the second where it is caught: the
    set says which (``pass_place``) and the evaluator scores the pass by it."""
    script = {"id": "x1", "text": "Ari has the ball at the top of the key. Ari passes to Ben "
                                  "in the left corner.",
              "characters": {"Ari": {"team": "offense"}, "Ben": {"team": "offense"}},
              "ball_starts_with": "Ari",
              "actions": [{"sentence": 0, "character": "Ari", "terminal": "hold",
                           "object": None, "place": None, "words": "has the ball"},
                          {"sentence": 1, "character": "Ari", "terminal": "pass",
                           "object": "Ben", "words": "passes to Ben",
                           "place": {"name": "left corner", "xy": [6.9, -0.5]}},
                          {"sentence": 1, "character": "Ben", "terminal": "catch",
                           "object": "Ari", "words": "passes to Ben",
                           "place": {"name": "left corner", "xy": [6.9, -0.5]}}]}
    scores = {}
    for convention in ("thrower", "receiver"):
        path = tmp_path / f"{convention}.json"
        path.write_text(json.dumps({"pass_place": convention, "scripts": [script]}))
        scores[convention] = evaluate_annotated(path, library_mapper).scripts[0]
    assert scores["receiver"].all_right, scores["receiver"].misses
    assert not scores["thrower"].all_right and "place" in scores["thrower"].misses[0]


def test_a_trap_goes_on_the_ball_holder_not_the_last_name(library_mapper):
    text = ("The point guard dribbles to the left elbow, where the center screens for her. "
            "Two defenders trap her.")
    parsed = extract_script(text)
    group = next(c for c in parsed.characters if c.name.startswith("defender"))
    assert group.actions[0].object == "point guard", chains(parsed)
    staging = stage_script(parsed, library_mapper)
    guard = next(e for e in staging.diagram["elements"] if e.get("type") == "move"
                 and e["player"].startswith("defender")) if any(
        e.get("player", "").startswith("defender") and e.get("type") == "move"
        for e in staging.diagram["elements"]) else None
    assert guard is None or np.hypot(*np.subtract(guard["path"][-1], (2.45, 4.2))) < 2.5


def test_a_path_bent_around_a_player_stays_on_the_court():
    """A cut along the baseline past a player standing on it bent its middle point 3 m
    behind the baseline, and the diagram refused the script ("path point ... is off the
    court"): it bends the other way, onto the court."""
    from motion_grammar_addon.tactics import court
    from motion_grammar_addon.text.staging import _path_around, _Stage
    stage = _Stage(extract_script("A2 cuts to the right corner."), {})
    stage.position = {"A2": np.array([6.8, -0.7]), "D1": np.array([5.0, -0.4])}
    path = _path_around(stage, "A2", stage.position["A2"], np.array([-6.8, -0.7]))
    assert abs(path[1][1] + 0.7) > 1.0, path                     # it bends around D1
    assert all(court.on_court(x, y, margin=0.5) for x, y in path), path


def test_a_receiver_named_as_the_subject_of_a_participle_and_a_thing_as_subject():
    got = chains(extract_script("The point guard finds the shooting guard streaking down the "
                                "left side. He lays it in."))
    assert got["point guard"][-1][:2] == ["find", "shooting guard"], got
    assert [a[0] for a in got["shooting guard"]] == ["streak", "catch", "lay"], got
    parsed = extract_script("A5 catches it and scores before the help arrives.")
    assert [a[0] for a in chains(parsed)["A5"]] == ["catch", "score"], chains(parsed)
    assert any("help arrives" in p.message and p.severity == "warning"
               for p in parsed.problems), parsed.problems


def test_a_screen_used_and_a_defender_going_under_it(library_mapper):
    got = terminal_labels("Kim sets a ball screen for Jo. Jo uses it and drives to the rim. Her "
                  "defender goes under the screen.", library_mapper)
    assert got["Jo"] == ["dribble"] and got["her defender"] == ["run"], got


def test_a_first_verb_the_parser_makes_a_subject_shares_its_subject():
    got = chains(extract_script("Sara dribbles hard to her right, draws two defenders and "
                                "kicks it out to Mia in the corner."))
    assert [a[0] for a in got["Sara"]] == ["dribble", "kick"], got
    assert got["Mia"] == [["catch", "Sara", [["in", "corner"]]]], got
