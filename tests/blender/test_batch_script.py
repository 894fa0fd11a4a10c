"""``batch_render.py --script``: a text script rendered headless through the same road as a
diagram (text -> plan@1 -> characters, NLA, ball -> video), beside a diagram job, on both
Blender versions (both venvs have spaCy and the word vectors; a missing text package is
tested in ``test_script_ops``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"
TINY = ["--resolution", "160x90", "--frame-step", "30", "--time-limit", "4", "--chains", "1",
        "--allow-infeasible"]


def _run(args: list[str], cwd: Path, timeout: float = 400) -> subprocess.CompletedProcess:
    return subprocess.run(["timeout", str(int(timeout)), sys.executable, *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout + 30)


def test_batch_render_script(tmp_path):
    script = tmp_path / "give_and_go.txt"
    script.write_text("A1 passes the ball to A2, who drives to the basket and lays it in.\n")
    out = tmp_path / "out"
    res = _run([str(REPO / "batch_render.py"), "--script", str(script),
                "--diagram", str(PLAYS / "pass_and_shoot.json"), "--out", str(out),
                "--no-video", "--frames", *TINY], cwd=tmp_path)
    assert (out / "pass_and_shoot.plan.json").is_file()           # the diagram job always runs
    rows = {line.split()[0]: line.split()[1] for line in res.stdout.splitlines()
            if line.split()[:1] in (["give_and_go"], ["pass_and_shoot"])}
    assert res.returncode == 0, res.stdout[-1500:] + res.stderr[-2500:]
    assert {k: v.replace("INFEAS", "ok") for k, v in rows.items()} == \
        {"give_and_go": "ok", "pass_and_shoot": "ok"}
    plan = json.loads((out / "give_and_go.plan.json").read_text())
    assert plan["format"] == "motion-grammar/plan@1"
    strings = {p["id"]: p["action_string"] for p in plan["players"]}
    assert "pass" in strings["A1"] and {"catch", "layup"} <= set(strings["A2"])
    # "drives" with the ball is a dribble (the lexicon, as a coach means it)
    assert [c["label"] for c in plan["text"]["choices"]] == ["pass", "dribble", "layup"]
    assert len(list((out / "give_and_go_frames").glob("*.png"))) >= 2
    assert (out / "give_and_go.blend").stat().st_size > 10000
