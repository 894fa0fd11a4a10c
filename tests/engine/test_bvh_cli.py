"""``python -m motion_grammar_addon bvh info`` on real files and on a broken one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from motion_grammar_addon.cli import main

REPO = Path(__file__).resolve().parents[2]


def test_info_json_on_real_files(shared_mocap: Path, capsys) -> None:
    snu = shared_mocap / "snu_basketball/motion/s_003_1_1.bvh"
    cmu = shared_mocap / "cmu_mb2/06_01.bvh"
    assert main(["bvh", "info", "--json", str(snu), str(cmu)]) == 0
    infos = json.loads(capsys.readouterr().out)
    assert [i["file"] for i in infos] == [str(snu), str(cmu)]
    first, second = infos
    assert first["joints"] == 22 and first["channels"] == 69 and first["end_sites"] == 5
    assert first["frames"] == 797 and first["frame_time"] == 0.0333333
    assert first["root_channels"][:3] == ["Xposition", "Yposition", "Zposition"]
    assert second["joints"] == 31 and second["channels"] == 96
    assert second["frame_time"] == 0.0083333 and second["fps"] == 120.0
    assert second["converter_tpose_frame0"] is True and first["converter_tpose_frame0"] is False


def test_info_text(shared_mocap: Path, capsys) -> None:
    path = shared_mocap / "cmu16_30fps_cm/16_15_1.bvh"
    assert main(["bvh", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "31 joints" in out and "96 channels per frame" in out and "fps" in out


def test_info_exits_1_on_a_broken_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition "
                   "Zposition\n}\nMOTION\nFrames: 2\nFrame Time: 0.03\n1 2 3\n")
    result = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "bvh", "info",
                             str(bad)], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert f"{bad}:10" in result.stderr and "truncated" in result.stderr
    assert result.stdout == ""
