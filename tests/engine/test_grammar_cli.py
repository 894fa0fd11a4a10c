"""`python -m motion_grammar_addon grammar ...`: exit codes and JSON of the CLI contract."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from motion_grammar_addon.cli import main
from motion_grammar_addon.grammar import load_grammar


def run(capsys, *argv):
    code = main(["grammar", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_valid_and_invalid(capsys):
    code, out, err = run(capsys, "check", "--grammar", "basketball_appendix", "--start", "S_A",
                         "run", "catch", "dribble", "shoot")
    assert code == 0 and "valid" in out
    code, out, err = run(capsys, "check", "--grammar", "basketball_appendix", "--start", "offense",
                         "run", "catch", "walk")
    assert code == 1 and "action 3 'walk'" in err and "dribble" in err
    code, out, err = run(capsys, "check", "-g", "basketball_appendix", "-s", "S_A", "--json",
                         "run", "catch")
    doc = json.loads(out)
    assert code == 1 and doc["valid"] is False and doc["fail_index"] == 2
    assert "shoot" in doc["expected"]
    code, out, _ = run(capsys, "check", "-g", "carry", "-s", "S", "--json",
                       "walk", "pickup", "putdown")
    doc = json.loads(out)
    assert code == 0 and doc["parse_tree"][0] == "S"
    assert load_grammar("carry").recognises(["walk", "pickup", "putdown"], "S")


def test_suggest_json(capsys):
    code, out, _ = run(capsys, "suggest", "--grammar", "basketball_appendix", "--start", "S_A",
                       "--json", "catch")
    assert code == 0
    assert json.loads(out) == {"next": ["dribble", "layup", "pass", "pivot_left",
                                        "pivot_right", "shoot"], "complete": False}
    code, out, _ = run(capsys, "suggest", "-g", "basketball_appendix", "-s", "S_D", "--json", "guard")
    assert json.loads(out) == {"next": ["block", "guard", "push", "run", "walk"],
                               "complete": True}
    code, out, err = run(capsys, "suggest", "-g", "basketball_appendix", "-s", "S_A", "--json", "shoot")
    assert code == 1 and json.loads(out)["next"] == [] and "action 1 'shoot'" in err


def test_sample_is_seeded_and_valid(capsys):
    g = load_grammar("basketball_appendix")
    code, out1, _ = run(capsys, "sample", "--grammar", "basketball_appendix", "--start", "S_A",
                        "--seed", "4", "--count", "5", "--json")
    code2, out2, _ = run(capsys, "sample", "--grammar", "basketball_appendix", "--start", "S_A",
                         "--seed", "4", "--count", "5", "--json")
    assert code == code2 == 0 and out1 == out2
    for sample in json.loads(out1)["samples"]:
        assert g.recognises(sample["action_string"], "S_A")
    code, out3, _ = run(capsys, "sample", "-g", "basketball_appendix", "-s", "S_A", "--seed", "5",
                        "--count", "5", "--json")
    assert out3 != out1


def test_bootstrap_and_info(capsys):
    code, out, _ = run(capsys, "bootstrap", "-s", "offense", "-p",
                       "(walk|run)* catch dribble* shoot", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["g_user"] == 0
    code, out, err = run(capsys, "bootstrap", "-s", "defense", "-p", "guard shoot")
    assert code == 1 and "element 2" in err
    code, out, _ = run(capsys, "info", "-g", "basketball_appendix", "--json")
    doc = json.loads(out)
    assert len(doc["nonterminals"]) == 19 and len(doc["terminals"]) == 17
    assert doc["rules"]["run in Defense"] == ["dir(opponent)", "line(opponent, rim)"]


def test_bad_grammar_file_and_bad_command_line(capsys, tmp_path):
    bad = tmp_path / "bad.mg"
    bad.write_text("terminals a\nstart x S\nS -> a B\n")
    code, _, err = run(capsys, "check", "--grammar", str(bad), "--start", "S", "a")
    assert code == 1 and f"{bad}:3:8" in err and "unknown symbol 'B'" in err
    code, _, err = run(capsys, "check", "-g", "basketball_appendix", "-s", "attack", "run")
    assert code == 1 and "unknown start 'attack'" in err
    with pytest.raises(SystemExit) as info:
        main(["grammar", "check", "run"])
    assert info.value.code == 2


def test_module_entry_point(repo_root):
    proc = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "grammar", "suggest",
                           "--grammar", "carry", "--start", "actor", "--json", "walk"],
                          capture_output=True, text=True, cwd=repo_root, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"next": ["pickup", "walk"], "complete": False}
