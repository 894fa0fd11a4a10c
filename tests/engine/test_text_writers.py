"""Issue 18: scripts as writers write them. Each failure class on sentences written for these
tests (not in the tuning set), the lexicon and numpy vectors, the exit status, and the
held-out numbers of the blind-written annotated set."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.text import VerbMapper, extract_script
from motion_grammar_addon.text.evaluate import chains, evaluate_annotated
from motion_grammar_addon.text.lexicon import load_lexicon, read_lexicon
from motion_grammar_addon.text.staging import stage_script
from text_support import terminal_labels

pytestmark = pytest.mark.usefixtures("vector_cache")
REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"


def test_a_pronoun_in_a_coordinated_clause_is_the_ball_holder():
    got = chains(extract_script("Lena passes to Rosa and she shoots from the corner."))
    assert got["Rosa"][-1][0] == "shoot" and [a[0] for a in got["Lena"]] == ["pass"], got


def test_bare_verbs_share_the_subject_and_a_ball_handed_back_goes_to_the_passer():
    got = chains(extract_script("Omar passes to Lena. Lena catches it at the elbow, spins "
                                "and hands it back to him."))
    assert [a[0] for a in got["Lena"]] == ["catch", "spin", "hand"], got
    assert got["Lena"][2][1] == "Omar" and got["Omar"][-1][:2] == ["catch", "Lena"]
    got = chains(extract_script("Omar passes to Lena and she gives it right back."))
    assert got["Omar"][-1][:2] == ["catch", "Lena"], got


def test_a_short_sentence_whose_verb_is_tagged_as_a_noun_is_read():
    assert chains(extract_script("Kira shoots.")) == {"Kira": [["shoot", None, []]]}
    assert chains(extract_script("Kira curls to the elbow.")) == {
        "Kira": [["curl", None, [["to", "elbow"]]]]}


@pytest.mark.parametrize("text,who,terminal", [
    ("Dara takes a shot from the wing.", "Dara", "shoot"),
    ("Kim makes a pass to Dara.", "Kim", "pass"),
    ("D1 double-teams A2.", "D1", "guard"),
    ("D2 boxes out A4.", "D2", "push"),
    ("Kim kicks it out to Dara in the corner.", "Kim", "pass"),
    ("Kim sets a pick for Dara.", "Kim", "screen"),
    ("Dara brings the ball up the court.", "Dara", "dribble"),
    ("Kim swings the ball to Dara.", "Kim", "pass"),
])
def test_basketball_vocabulary_becomes_the_right_terminal(library_mapper, text, who, terminal):
    assert terminal_labels(text, library_mapper)[who][0] == terminal


def test_role_nouns_are_characters_and_the_ball_holder_carries_over(library_mapper):
    text = ("The point guard brings the ball up the court. The center sets a screen for her. "
            "She drives and passes to the center, who lays it up.")
    got = terminal_labels(text, library_mapper)
    assert got["point guard"] == ["dribble", "dribble", "pass"], got
    assert got["center"][-2:] == ["catch", "layup"], got


@pytest.mark.parametrize("place,xy", [
    ("the right corner", (-6.8, -0.7)), ("the left wing", (5.0, 4.5)),
    ("the top of the key", (0.0, 6.75)), ("the left elbow", (2.45, 4.225)),
    ("the free throw line", (0.0, 4.225)), ("the right block", (-2.45, 0.5)),
])
def test_court_places_land_where_a_coach_means_them(library_mapper, place, xy):
    parsed = extract_script(f"A2 dribbles to {place}.")
    staging = stage_script(parsed, library_mapper, scene={"A2": (0.0, 11.0)})
    end = staging.diagram["elements"][0]["path"][-1]
    assert np.hypot(end[0] - xy[0], end[1] - xy[1]) < 1.0, (place, end)


def test_the_lexicon_is_one_file_a_user_can_extend(tmp_path, library_mapper):
    shipped = load_lexicon()
    assert shipped.terminal("double-team") == "guard" and "elbow" in shipped.places
    extended = tmp_path / "lexicon.toml"
    extended.write_text(shipped.path.read_text() + '\n[places.logo]\nnames = ["logo"]\n'
                        'at = [0.0, 9.5]\n', encoding="utf-8")
    assert read_lexicon(extended).find_place("the logo")[0].at == (0.0, 9.5)
    bad = tmp_path / "bad.toml"
    bad.write_text('[verbs]\nyeet = "throwing"\n', encoding="utf-8")
    with pytest.raises(Exception, match="unknown terminals"):
        read_lexicon(bad)


def test_numpy_vectors_match_the_full_float32_glove(tmp_path, sample_library):
    from motion_grammar_addon.text.vectors import build_vector_file, read_vector_file
    full = read_vector_file(build_vector_file(tmp_path, words=0, dtype="float32"))
    packed = read_vector_file(build_vector_file(tmp_path, words=100_000, dtype="float16"))
    labels = sorted(sample_library.terminals())
    a, b = VerbMapper(labels, vectors=full), VerbMapper(labels, vectors=packed)
    for verb in ("stroll", "sprint", "toss", "dunk", "shove", "hop", "hurl", "glide"):
        pa, pb = a.map(verb).posterior, b.map(verb).posterior
        assert np.argmax(pa) == np.argmax(pb) and np.abs(pa - pb).max() < 0.02, verb


def test_text_animate_exits_1_and_names_the_sentence_of_a_missing_action(tmp_path):
    script = tmp_path / "s.txt"
    script.write_text("A1 passes the ball to A2. Shoots quickly.", encoding="utf-8")
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "text", "animate",
                          "--file", str(script), "--out", str(tmp_path / "p.json"),
                          "--time-limit", "3"], capture_output=True, text=True, timeout=300,
                         cwd=REPO)
    assert res.returncode == 1, res.stderr
    assert "Shoots quickly." in res.stderr and "sentence 2" in res.stderr
    assert json.loads(res.stdout.splitlines()[-1])["complete"] is False


# The one measurement per session of the final reader on the held-out half (docs/text.md,
# issue 18): session 4 115 of 141 actions right in all four fields (81.6%), 8 of 22
# scripts with every action right; session 5 119 of 141 (84.4%), 10 of 22. Short of the
# issue's goals (95%, 90%); a floor so that nothing lowers them. Session 6 (a third
# measurement, numbers only): 123 of 141 (87.2%), 12 of 22.
HELD_OUT_FLOOR = {"actions": 123 / 141, "scripts": 12}


def test_the_held_out_numbers_of_the_annotated_set(library_mapper):
    """The blind-written held-out half (never read while tuning): the numbers reported in
    docs/text.md; a change that lowers them fails here."""
    score = evaluate_annotated(DATA / "scripts_blind_heldout.json", library_mapper)
    assert len(score.scripts) == 22
    assert score.rate() >= HELD_OUT_FLOOR["actions"]
    assert sum(s.all_right for s in score.scripts) >= HELD_OUT_FLOOR["scripts"]


# The fresh blind set of session 5 (tests/data/scripts_blind_fresh.json, 24 scripts by a
# second writer, never read while changing code; measured once at the end of issue 18's
# second round): 94 of 178 actions right, 1 script entirely. Session 6 tuned on it (it is
# no held-out set any more): 157 of 178 (88.2%), 10 scripts. A floor so that nothing
# lowers them; the pass places are scored by the set's own convention ("pass_place").
FRESH_FLOOR = {"actions": 157 / 178, "scripts": 10}


def test_the_fresh_set_numbers(library_mapper):
    """The second writer's set (held out in session 5, tuned on in session 6): the numbers
    reported in docs/text.md."""
    score = evaluate_annotated(DATA / "scripts_blind_fresh.json", library_mapper)
    assert len(score.scripts) == 24
    assert score.rate() >= FRESH_FLOOR["actions"]
    assert sum(s.all_right for s in score.scripts) >= FRESH_FLOOR["scripts"]


def test_script_places_are_resolved_in_the_engine():
    """Issue 17: the Script panel's place lookup is engine data (text/places.py)."""
    from motion_grammar_addon.text.places import resolve_places, script_report
    places = resolve_places(["front door", "the left wing", "moon"],
                            {"Door.001": (1.0, 2.0), "Door": (3.0, 4.0), "Alice": (0.0, 6.0)},
                            ["Alice"])
    assert places.found == {"front door": (3.0, 4.0)} and places.objects["front door"] == "Door"
    assert places.landmarks == ["the left wing"] and places.missing == ["moon"]
    assert places.scene_mapping()["Alice"] == (0.0, 6.0)
    parsed = extract_script("Alice walks to the moon.")
    report = script_report(parsed, resolve_places(parsed.objects, {}), text_name="S")
    assert report["problems"][0]["sentence"] == 0 and report["problems"][0]["word"] == "moon"


def test_the_vector_file_is_written_for_the_build_and_found_first(tmp_path, monkeypatch):
    """Issue 19's word vectors: ``text vectors`` writes the packaged file; an explicit path
    (``$MOTION_GRAMMAR_VECTORS``) wins over the cache and needs neither gensim nor pyarrow."""
    from motion_grammar_addon.text import vectors
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "text", "vectors",
                          "--out", str(tmp_path), "--words", "5000"], capture_output=True,
                         text=True, timeout=300, cwd=REPO)
    assert res.returncode == 0, res.stderr
    path = Path(json.loads(res.stdout)["vectors"])
    assert path.name == "glove-6b-50d-5k-float16.npy"
    monkeypatch.setenv("MOTION_GRAMMAR_VECTORS", str(path))
    vectors.load_vectors.cache_clear()
    try:
        loaded = vectors.load_vectors()
        assert loaded.path == path and len(loaded) == 5000 and loaded.matrix.dtype == np.float16
        assert abs(float(np.linalg.norm(loaded["ball"])) - 1.0) < 1e-2
    finally:
        vectors.load_vectors.cache_clear()


def test_spacy_loads_without_importing_torch_and_torch_still_imports_after():
    """Cold start: thinc's torch import is skipped while spaCy loads (nlp._without_torch)."""
    code = ("import sys\nfrom motion_grammar_addon.text.nlp import load_pipeline\n"
            "nlp = load_pipeline()\nassert 'torch' not in sys.modules, 'torch imported'\n"
            "assert [t.pos_ for t in nlp('Ivy shoots.')][1] == 'VERB'\n"
            "import importlib.util\nassert importlib.util.find_spec('torch') is None or "
            "__import__('torch') is not None\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=REPO)
    assert res.returncode == 0, res.stderr


# The third writer's set (tests/data/scripts_blind_fresh3.json, 24 scripts, held out: never
# read while changing code; measured once at the end of session 6): 95 of 170 actions right,
# 3 scripts entirely. Far short of the goals; a floor so that nothing lowers them.
FRESH3_FLOOR = {"actions": 95 / 170, "scripts": 3}


def test_the_third_writers_held_out_numbers(library_mapper):
    """The third writer's held-out set: the numbers reported in docs/text.md."""
    score = evaluate_annotated(DATA / "scripts_blind_fresh3.json", library_mapper)
    assert len(score.scripts) == 24
    assert score.rate() >= FRESH3_FLOOR["actions"]
    assert sum(s.all_right for s in score.scripts) >= FRESH3_FLOOR["scripts"]
