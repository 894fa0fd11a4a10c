"""From read scripts to feasible scenes (issue 18): what made correctly read scripts of the
blind writer's tuning half infeasible or incomplete, each on new scripts written for these
tests (none of them in any script set): pivots and pump fakes with the ball, feints, a
character placed by another's words, a rebound after a shot."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.text import extract_script
from motion_grammar_addon.text.animate import ScriptPlayError, animate_script
from motion_grammar_addon.text.factors import with_ball_wanted
from motion_grammar_addon.text.staging import stage_script


def _tokens(plan: dict, player: str) -> list[str]:
    return next(p["action_string"] for p in plan["players"] if p["id"] == player)


@pytest.mark.parametrize("text, player, terminal", [
    ("Rosa passes to Ben at the left elbow. Ben pivots left and shoots.", "Ben",
     "pivot_left"),
    ("Ben catches it in the right corner, spins and lays it in.", "Ben", "pivot_right"),
])
def test_a_pivot_with_the_ball_is_in_the_scene(text, player, terminal, sample_library,
                                               library_mapper):
    """A pivot with the ball is the holder's feint element (anchored on a pivot by the
    sampler); the with-ball factor asks for its side, and the scene acts it."""
    result = animate_script(text, sample_library, mapper=library_mapper, seed=0,
                            time_limit=8.0, relabel_jumps=0)
    tokens = _tokens(result.plan, player)
    assert result.feasible and not result.missing, (result.plan["violations"],
                                                    [str(m) for m in result.missing])
    shot = max(i for i, t in enumerate(tokens) if t in {"shoot", "layup"})
    assert terminal in tokens[:shot], tokens


def test_a_pivot_is_a_feint_element_and_a_pump_fake_is_asked_after_it(library_mapper):
    """The pivot is staged as the holder's feint element (the diagram's "feint or rapid
    pivot") and its side asked at that element; a pump fake after it is asked in the
    stretch that ends at the holder's next pass, where the grammar puts it (Pivot -> PivotR
    Fake), and gets no second element."""
    staging = stage_script(extract_script(
        "Rosa passes to Ben. Ben pivots right, pump fakes and passes to Ivy. Ivy shoots."),
        library_mapper)
    elements = staging.diagram["elements"]
    wanted = with_ball_wanted(staging)
    feint = next(i for i, e in enumerate(elements) if e["type"] == "feint")
    assert elements[feint]["player"] == "Ben" and sum(
        e["type"] == "feint" for e in elements) == 1, elements
    assert wanted[("Ben", feint)] == {"pivot_right": 1}
    after = next(i for i, e in enumerate(elements) if e["type"] == "pass" and e["from"] == "Ben")
    assert feint < after and wanted[("Ben", after)] == {"fake_shot": 1}


def test_a_feint_is_a_short_step_toward_its_target(library_mapper):
    """'fakes toward the basket' from the top used to be a feint path all the way to the
    rim (7 m), which no feint clip follows."""
    staging = stage_script(extract_script(
        "Ben fakes toward the basket and cuts to the right wing."), library_mapper)
    feint = next(e for e in staging.diagram["elements"] if e["type"] == "feint")
    start, end = np.asarray(feint["path"][0]), np.asarray(feint["path"][-1])
    assert 0.5 <= np.linalg.norm(end - start) <= 1.6
    assert np.linalg.norm(end) < np.linalg.norm(start)          # toward the rim


def test_a_character_stands_where_anothers_words_place_it(library_mapper):
    """'runs back to Leo at the right elbow': Leo stands at the right elbow (the offense's
    right, -x), so the defender's run ends at the player it now guards."""
    staging = stage_script(extract_script(
        "Rosa dribbles to the top of the key. D1 runs back to Ben at the right elbow. "
        "Rosa passes to Ben."), library_mapper)
    ben = next(p for p in staging.diagram["players"] if p["id"] == "Ben")
    assert np.allclose(ben["at"], [-2.45, 4.225], atol=0.6), ben


def test_a_rebound_after_a_shot_is_told_as_such(sample_library, library_mapper):
    """The diagram's one-holder check ends the ball at a shot; the rebound is reported at
    its own words with what to do, before the diagram's 'two ball holders'."""
    with pytest.raises(ScriptPlayError) as info:
        animate_script("Ben shoots from the left corner. Ivy grabs the rebound and lays it "
                       "in.", sample_library, mapper=library_mapper, time_limit=2.0)
    first = info.value.script_problems[0]
    assert (first.sentence, first.word) == (1, "grabs")
    assert "rebound" in first.message and "a shot ends the ball" in first.hint


# ---------------------------------------------------------------- reading (new scripts)
def _chain(parsed, name: str) -> list[tuple]:
    return [(a.verb, a.object, [(t.prep, t.name) for t in a.targets], a.passive)
            for a in parsed.character(name).actions]


def test_a_sentence_opening_place_goes_to_the_first_action_after_it():
    """The small parser hangs "he swings it" on "the right elbow" as a relative clause:
    the place is still the swing's, not the next verb's."""
    parsed = extract_script("Omar dribbles up the court. At the right elbow he swings it to "
                            "Lena and she drives to the basket.")
    assert ("at", "right elbow") in _chain(parsed, "Omar")[1][2]
    assert all(("at", "right elbow") not in c[2] for c in _chain(parsed, "Lena"))


def test_the_other_wing_is_opposite_the_wing_said_before(library_mapper):
    staging = stage_script(extract_script(
        "Omar passes to Lena on the right wing. Lena swings it back and Omar sends it to "
        "Pia on the other wing."), library_mapper)
    at = {p["id"]: p["at"] for p in staging.diagram["players"]}
    assert at["Lena"][0] < -3 and at["Pia"][0] > 3, at        # right is -x, left +x


def test_a_court_place_as_the_object_of_a_move_is_its_way(library_mapper):
    parsed = extract_script("Pia catches it on the left wing and drives baseline.")
    assert ("along", "baseline") in _chain(parsed, "Pia")[-1][2]
    staging = stage_script(parsed, library_mapper)
    end = staging.diagram["elements"][-1]["path"][-1]
    assert end[1] < 0 and end[0] > 0, end     # on the baseline, on her (the left) side


def test_running_off_a_screen_from_someone_gives_them_the_screen(library_mapper):
    parsed = extract_script("Lena, who is guarded by D2, runs off a screen from Omar at the "
                            "left block. Pia passes to Lena.")
    screen = parsed.character("Omar").actions[0]
    assert screen.verb == "screen" and screen.implied
    assert ("for", "Lena") in [(t.prep, t.name) for t in screen.targets]
    staging = stage_script(parsed, library_mapper)
    assert {"type": "screen", "player": "Omar", "on": "D2"}.items() <= next(
        e for e in staging.diagram["elements"] if e["type"] == "screen").items()


def test_a_pass_for_the_layup_gives_the_receiver_the_layup():
    parsed = extract_script("Omar drives to the paint and dishes it to Pia for the layup.")
    assert [(a.verb, a.passive) for a in parsed.character("Pia").actions] == \
        [("catch", True), ("layup", False)]


def test_places_after_a_receiver_the_parser_tags_as_a_verb():
    """"sends it to A4 on the left wing": the small model reads "to" as an auxiliary and
    "A4" as a verb; the place is still where A4 catches."""
    parsed = extract_script("A2 holds the ball at the top of the key. A2 sends it to A4 on "
                            "the left wing.")
    catch = next(a for a in parsed.character("A4").actions if a.passive)
    assert ("on", "left wing") in [(t.prep, t.name) for t in catch.targets]
