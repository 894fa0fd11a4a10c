"""The Open Job Description template of a batch, checked and run by the reference runner
``openjd`` (PyPI openjd-cli): two diagrams x three seeds, each task the builder's argv.

The tasks run the TEST-ONLY stand-in for batch_render.py (farm_support), which records the
argv it received."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from motion_grammar_addon.cli import main
from motion_grammar_addon.farm import build_tasks
from motion_grammar_addon.farm.openjd import job_template

from farm_support import FAKE_SCRIPT, PYTHON, fake_diagram, fake_spec

OPENJD = shutil.which("openjd") or str(Path(sys.executable).with_name("openjd"))
pytestmark = pytest.mark.skipif(not Path(OPENJD).exists(), reason="openjd-cli not installed")


def openjd(*args, timeout=120):
    return subprocess.run([OPENJD, *args], capture_output=True, text=True, timeout=timeout)


def test_template_runs_with_openjd_two_diagrams_by_three_seeds(tmp_path, capsys):
    diagrams = [fake_diagram(tmp_path / "plays", n) for n in ("alpha", "beta")]
    template = tmp_path / "batch.yaml"
    code = main(["farm", "openjd-template", "--diagram", *diagrams, "--seeds", "0-2",
                 "--out", str(tmp_path / "out"), "--time-limit", "4", "--task-timeout", "60",
                 "--script", str(FAKE_SCRIPT), "--blender", PYTHON.exe,
                 "--template", str(template)])
    assert code == 0
    params = tmp_path / "batch.params.json"
    assert capsys.readouterr().out.split() == [str(template), str(params)]
    check = openjd("check", str(template))
    assert check.returncode == 0, check.stderr
    ran = openjd("run", str(template), "-p", f"file://{params}")
    assert ran.returncode == 0, ran.stdout[-2000:] + ran.stderr[-2000:]
    assert "Chunks run: 6" in ran.stdout or "Tasks run: 6" in ran.stdout
    tasks = build_tasks(fake_spec(diagrams, [0, 1, 2], tmp_path / "out", time_limit=4))
    assert len(tasks) == 6
    for task in tasks:
        recorded = json.loads((Path(task.out) / "argv.json").read_text())
        assert recorded == task.argv(PYTHON)[1:]       # sys.argv: the script onwards
        assert (Path(task.out) / f"{task.play}.plan.json").is_file()


def test_variants_become_task_parameters_and_blender_argv(tmp_path):
    diagrams = [fake_diagram(tmp_path, "screen")]
    spec = fake_spec(diagrams, [3, 4], tmp_path / "out", engines=("workbench", "cycles"),
                     resolutions=("320x180",), blend="/scenes/court.blend",
                     allow_infeasible=True, rigs=("/chars/hero.glb", "D1=/chars/ue.fbx:UE"),
                     rig_map="/chars/map.json", exports=("fbx",), keep_nla=True)
    from motion_grammar_addon.farm import Launcher
    template = job_template(spec, Launcher("blender", "blender"), task_timeout=90.5)
    step = template["steps"][0]
    space = step["parameterSpace"]
    assert space["combination"] == "(Play, Diagram) * Seed * Engine"
    assert [p["name"] for p in space["taskParameterDefinitions"]] == [
        "Play", "Diagram", "Seed", "Engine"]
    action = step["script"]["actions"]["onRun"]
    assert action["timeout"] == 91 and action["cancelation"] == {"mode": "TERMINATE"}
    # Instantiating the format strings by hand gives each task's builder argv.
    for task in build_tasks(spec):
        values = {"Param.Blender": "blender", "Param.Script": spec.script,
                  "Param.OutDir": spec.out, "Task.Param.Play": task.play,
                  "Task.Param.Diagram": task.diagram, "Task.Param.Seed": str(task.seed),
                  "Task.Param.Engine": task.engine}

        def fill(text):
            for key, value in values.items():
                text = text.replace("{{" + key + "}}", value)
            return text
        assert [fill(action["command"]), *map(fill, action["args"])] == task.argv(
            Launcher("blender", "blender"))
        assert "--allow-infeasible" in task.script_args
        assert task.script_args[-9:] == ("--rig", "/chars/hero.glb", "--rig", "D1=/chars/ue.fbx:UE",
                                         "--rig-map", "/chars/map.json", "--export", "fbx",
                                         "--keep-nla")
    path = tmp_path / "variants.json"
    path.write_text(json.dumps(template))
    check = openjd("check", str(path))
    assert check.returncode == 0, check.stderr


def test_allow_infeasible_lets_openjd_finish_a_rendered_infeasible_play(tmp_path):
    """An infeasible play's task exits 1 (the runner fails the job) unless the template
    passes --allow-infeasible; its result is rendered either way."""
    diagram = fake_diagram(tmp_path / "plays", "hard", "infeasible")
    codes = {}
    for allow in (False, True):
        out = tmp_path / f"out-{allow}"
        template = tmp_path / f"batch-{allow}.yaml"
        code = main(["farm", "openjd-template", "--diagram", diagram, "--seeds", "1",
                     "--out", str(out), "--script", str(FAKE_SCRIPT), "--blender", PYTHON.exe,
                     "--template", str(template), *(["--allow-infeasible"] if allow else [])])
        assert code == 0
        ran = openjd("run", str(template), "-p", f"file://{tmp_path / f'batch-{allow}.params.json'}")
        codes[allow] = ran.returncode
        assert json.loads((out / "hard" / "seed-1" / "hard.plan.json").read_text())[
            "feasible"] is False
    assert codes[False] != 0 and codes[True] == 0, codes
