"""``blender -b FILE.blend --python batch_render.py -- ...`` the way Blender runs it, emulated
with the bpy module (``fake_blender.py``: the .blend opened first with ``open_mainfile``,
``sys.argv`` set to Blender's whole command line, the script run as ``__main__`` like
``BPY_run_filepath``, its ``SystemExit`` ending the process with its code).

What it shows: the exit code of ``sys.exit(code)`` reaches the caller (1 when one diagram
failed); every job starts from the open file's scene and court, the first one from the file
as it is in memory (an edit made by ``--python-expr`` is there); the add-on preferences of
the enabled extension are batch_render's defaults; the Tactics sketch of the open file is
rendered when no ``--diagram`` is given. Tiny renders, short synthesis, under ``timeout``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"
FAKE_BLENDER = Path(__file__).resolve().parent / "fake_blender.py"
SAMPLE = REPO / "sample_blends" / "pass_and_shoot.blend"
PROBE = ("import bpy; "
         "bpy.context.scene.collection.objects.link(bpy.data.objects.new('MG probe', None))")


def _blender(own: list[str], blender_args: list[str], cwd: Path,
             timeout: float = 400) -> subprocess.CompletedProcess:
    return subprocess.run(["timeout", "-k", "10", str(int(timeout)), sys.executable,
                           str(FAKE_BLENDER), *own, "blender", *blender_args],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout + 30)


def _rows(stdout: str, names: set[str]) -> dict[str, str]:
    return {line.split()[0]: line.split()[1] for line in stdout.splitlines()
            if line.split()[:1] and line.split()[0] in names}


def _court_parts() -> list[str]:
    return sorted(o.name for o in bpy.data.objects if o.get("mg_court_part"))


@pytest.fixture
def court_blend(tmp_path) -> Path:
    blend = tmp_path / "court.blend"
    shutil.copy2(SAMPLE, blend)
    return blend


def test_blender_b_open_file_preferences_and_exit_code(court_blend, tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "motion-grammar/diagram@1", "players": [')
    out = tmp_path / "out"
    res = _blender(
        ["--extension", str(REPO), "--pref", "chains=1", "--pref", "time_limit=1.5",
         "--pref", "seed=5", "--pref", "batch_resolution=96,54"],
        ["-b", court_blend.name, "--python-expr", PROBE, "--python-exit-code", "1",
         "--python", str(REPO / "batch_render.py"), "--",
         "--diagram", str(PLAYS / "screen.json"), str(bad), str(PLAYS / "give_and_go.json"),
         "--out", str(out), "--frame-step", "40", "--no-video", "--frames"], cwd=tmp_path)
    log = res.stdout[-1500:] + res.stderr[-3000:]
    assert res.returncode == 1, log                    # sys.exit(1): one diagram failed
    rows = _rows(res.stdout, {"screen", "broken", "give_and_go"})
    # 1.5 s may leave a play infeasible (INFEAS: rendered all the same)
    assert {k: v.replace("INFEAS", "ok") for k, v in rows.items()} == \
        {"screen": "ok", "broken": "FAILED", "give_and_go": "ok"}, log
    assert "script failed" not in res.stderr           # an exit code, not an exception
    assert "chains 1 (preferences)" in res.stderr and "resolution 96x54 (preferences)" in res.stderr
    for name in ("screen", "give_and_go"):
        assert json.loads((out / f"{name}.plan.json").read_text())["seed"] == 5
        assert len(list((out / f"{name}_frames").glob("*.png"))) >= 2
    bpy.ops.wm.open_mainfile(filepath=str(court_blend))
    court = _court_parts()
    gp = sorted(o.name for o in bpy.data.objects if o.type in ('GREASEPENCIL', 'GPENCIL'))
    assert court and gp
    bpy.ops.wm.open_mainfile(filepath=str(out / "screen.blend"))
    scene = bpy.context.scene
    assert (scene.render.resolution_x, scene.render.resolution_y) == (96, 54)
    assert "MG probe" in bpy.data.objects              # job 1: the open file as it was in memory
    assert _court_parts() == court                     # on the file's own court, not a new one
    assert bpy.data.collections.get("Play: Screen") is not None
    bpy.ops.wm.open_mainfile(filepath=str(out / "give_and_go.blend"))
    assert "MG probe" not in bpy.data.objects          # later jobs: the file reopened from disk
    assert _court_parts() == court
    assert bpy.data.collections.get("Play: Screen") is None    # nothing of the previous job
    bpy.ops.wm.read_homefile(use_empty=True)


def test_blender_b_renders_the_sketch_of_the_open_file(court_blend, tmp_path):
    out = tmp_path / "out"
    res = _blender([], ["-b", str(court_blend), "--python", str(REPO / "batch_render.py"),
                        "--", "--out", str(out), "--time-limit", "1.5", "--chains", "1",
                        "--allow-infeasible",
                        "--resolution", "96x54", "--frame-step", "40", "--no-video",
                        "--frames"], cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-1500:] + res.stderr[-3000:]
    assert _rows(res.stdout, {"court"})["court"] in ("ok", "INFEAS")
    plan = json.loads((out / "court.plan.json").read_text())
    assert plan["diagram"]["name"] == "Pass and Shoot"
    assert len(plan["players"]) == 4                   # the sketch's players


def test_blender_b_bad_command_line_is_exit_2(tmp_path):
    res = _blender([], ["-b", "--python", str(REPO / "batch_render.py"), "--",
                        "--out", str(tmp_path), "--resolution", "big"], cwd=tmp_path,
                   timeout=120)
    assert res.returncode == 2, res.stderr[-2000:]
    assert "--resolution" in res.stderr
