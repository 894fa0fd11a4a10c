"""A farm task launched the Blender way: ``farm run --blender BLENDER`` with a Blender binary
runs ``BLENDER -b --python-exit-code 1 --python batch_render.py -- ...``. There is no Blender
binary here, so BLENDER is a small wrapper script around ``fake_blender.py``, which handles
Blender's arguments in Blender's order with the bpy module (see its docstring)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


REPO = Path(__file__).resolve().parents[2]
FAKE_BLENDER = Path(__file__).resolve().parent / "fake_blender.py"
QUICK_PASS = REPO / "tests" / "data" / "quick_pass.json"


def _blender(tmp_path: Path) -> Path:
    """A ``blender`` executable: a wrapper around fake_blender.py with this Python."""
    blender = tmp_path / "bin" / "blender"
    blender.parent.mkdir()
    blender.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{FAKE_BLENDER}" blender "$@"\n')
    blender.chmod(0o755)
    return blender


def test_farm_task_through_blenders_command_line(tmp_path):
    blender = _blender(tmp_path)
    out = tmp_path / "out"
    res = subprocess.run(
        ["timeout", "500", sys.executable, "-m", "motion_grammar_addon", "farm", "run",
         "--diagram", str(QUICK_PASS), "--seeds", "4", "--out", str(out), "--backend", "local",
         "--blender", str(blender), "--resolution", "64x36", "--time-limit", "20",
         "--chains", "1", "--no-video", "--task-timeout", "400", "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=530,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    [task] = json.loads(res.stdout)["tasks"]
    assert task["status"] == "ok" and task["feasible"] is True
    folder = out / "quick_pass" / "seed-4"
    record = json.loads((folder / "farm-task.json").read_text())
    assert record["argv"][:6] == [str(blender), "-b", "--python-exit-code", "1", "--python",
                                  str(REPO / "batch_render.py")]
    assert {"quick_pass.plan.json", "quick_pass.blend", "quick_pass.still.png"} <= {
        p.name for p in folder.iterdir()}
    assert json.loads((folder / "quick_pass.plan.json").read_text())["seed"] == 4
    assert (out / "contact_sheet.png").is_file()


HORNS = REPO / "motion_grammar_addon" / "data" / "plays" / "horns_pick_and_roll.json"


def test_an_infeasible_play_is_rendered_not_retried_and_allowed(tmp_path):
    """The real batch_render.py through Blender's command line: a five-on-five play given
    0.2 s finds no violation-free scene, exits 1 and still renders; the farm calls the task
    infeasible after one attempt, with the plan's count of violations, and exits 1, or 0
    with --allow-infeasible (passed to the task, which then exits 0)."""
    blender = _blender(tmp_path)
    reports = {}
    for allow in (False, True):
        res = subprocess.run(
            ["timeout", "500", sys.executable, "-m", "motion_grammar_addon", "farm", "run",
             "--diagram", str(HORNS), "--seeds", "0", "--out", str(tmp_path / f"out-{allow}"),
             "--backend", "local", "--blender", str(blender), "--resolution", "64x36",
             "--time-limit", "0.2", "--chains", "1", "--no-video", "--retries", "1",
             "--task-timeout", "400", "--json", *(["--allow-infeasible"] if allow else [])],
            cwd=REPO, capture_output=True, text=True, timeout=530,
            env={**os.environ, "PYTHONPATH": str(REPO)})
        assert res.returncode == (0 if allow else 1), res.stdout[-2000:] + res.stderr[-3000:]
        [task] = json.loads(res.stdout)["tasks"]
        reports[allow] = task
        folder = Path(task["out"])
        plan = json.loads((folder / "horns_pick_and_roll.plan.json").read_text())
        assert plan["feasible"] is False and plan["violations"], "the play became feasible"
        assert task["status"] == "infeasible" and task["attempts"] == 1
        assert task["violations"] == len(plan["violations"])
        assert task["exit_code"] == (0 if allow else 1)
        assert {"horns_pick_and_roll.blend", "horns_pick_and_roll.still.png"} <= {
            p.name for p in folder.iterdir()}
        assert (folder / "farm.log").read_text().count("# farm attempt ") == 1
    assert "--allow-infeasible" in json.loads(
        (Path(reports[True]["out"]) / "farm-task.json").read_text())["argv"]
