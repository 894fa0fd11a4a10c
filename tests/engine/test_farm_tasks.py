"""The farm's one task builder: diagrams x seeds (x engine, resolution, samples) -> one
Blender invocation per task, with a unique output folder."""

from __future__ import annotations

import pytest

from motion_grammar_addon.cli import main
from motion_grammar_addon.errors import FarmError
from motion_grammar_addon.farm import BatchSpec, Launcher, build_tasks, format_seeds, parse_seeds

from farm_support import FAKE_SCRIPT, fake_diagram


def spec(tmp_path, **fields):
    base = dict(diagrams=(fake_diagram(tmp_path, "screen"), fake_diagram(tmp_path, "weave")),
                seeds=(0, 1, 2), out=str(tmp_path / "out"), library="/lib/snu.mglib",
                script="/ext/batch_render.py")
    return BatchSpec(**{**base, **fields}).resolved()


def test_diagrams_times_seeds_each_one_blender_invocation(tmp_path):
    tasks = build_tasks(spec(tmp_path, time_limit=2.5, chains=1))
    assert [(t.play, t.seed) for t in tasks] == [(p, s) for p in ("screen", "weave")
                                                 for s in (0, 1, 2)]
    assert len({t.name for t in tasks}) == len({t.out for t in tasks}) == 6
    first = tasks[0]
    assert first.out == f"{tmp_path}/out/screen/seed-0"
    assert first.argv(Launcher("/opt/blender/blender", "blender")) == [
        "/opt/blender/blender", "-b", "--python-exit-code", "1", "--python",
        "/ext/batch_render.py", "--", "--diagram", f"{tmp_path}/screen.json",
        "--library", "/lib/snu.mglib", "--out", f"{tmp_path}/out/screen/seed-0",
        "--seed", "0", "--time-limit", "2.5", "--chains", "1", "--still"]
    # A Python with bpy runs the same script with the same arguments.
    assert first.argv(Launcher("/venv/bin/python", "python")) == [
        "/venv/bin/python", "/ext/batch_render.py", "--", *first.script_args]


def test_a_start_blend_goes_where_each_launcher_expects_it(tmp_path):
    task = build_tasks(spec(tmp_path, blend="/scenes/court.blend", seeds=(4,)))[0]
    blender = task.argv(Launcher("blender", "blender"))
    assert blender[:3] == ["blender", "-b", "/scenes/court.blend"]
    assert blender[3:5] == ["--python-exit-code", "1"]
    python = task.argv(Launcher("python3.11", "python"))
    assert python[:5] == ["python3.11", "/ext/batch_render.py", "--", "--blend",
                          "/scenes/court.blend"]


def test_variant_axes_multiply_and_name_their_folders(tmp_path):
    tasks = build_tasks(spec(tmp_path, seeds=(7,), engines=("workbench", "cycles"),
                             resolutions=("640x360", "1280X720"), samples=(16,)))
    assert len(tasks) == 2 * 2 * 2
    outs = [t.out.rsplit("/", 2)[-2:] for t in tasks[:4]]
    assert outs == [["screen", "seed-7-workbench-640x360"], ["screen", "seed-7-workbench-1280x720"],
                    ["screen", "seed-7-cycles-640x360"], ["screen", "seed-7-cycles-1280x720"]]
    assert tasks[3].variant == "cycles 1280x720"
    args = tasks[3].script_args
    assert args[args.index("--engine") + 1] == "cycles"
    assert args[args.index("--resolution") + 1] == "1280x720"
    assert args[args.index("--samples") + 1] == "16"       # one value: a flag, not a variant
    assert len({t.out for t in tasks}) == len(tasks)


@pytest.mark.parametrize("text, seeds", [("0-7", tuple(range(8))), ("1,3,5-9", (1, 3, 5, 6, 7, 8, 9)),
                                         ("2..4", (2, 3, 4)), (" 5 ", (5,)), ("3,1-3", (1, 2, 3))])
def test_seeds_in_flamenco_frame_range_notation(text, seeds):
    assert parse_seeds(text) == seeds
    assert parse_seeds(format_seeds(seeds)) == seeds


@pytest.mark.parametrize("text", ["", "1-", "a", "5-2", "1,,2", "-3", "1-2-3"])
def test_bad_seeds_name_the_part(text):
    with pytest.raises(FarmError) as err:
        parse_seeds(text)
    assert "seeds" in str(err.value)


def test_two_diagrams_with_one_name_are_refused(tmp_path):
    a = fake_diagram(tmp_path / "a", "screen")
    b = fake_diagram(tmp_path / "b", "screen")
    with pytest.raises(FarmError, match="both named 'screen'"):
        build_tasks(spec(tmp_path, diagrams=(a, b)))


def test_unknown_engine_and_bad_resolution(tmp_path):
    with pytest.raises(FarmError, match="unknown engine"):
        build_tasks(spec(tmp_path, engines=("povray",)))
    with pytest.raises(FarmError, match="640x360"):
        build_tasks(spec(tmp_path, resolutions=("big",)))


@pytest.mark.parametrize("exe, kind", [("/usr/bin/blender", "blender"),
                                       ("/opt/blender-4.5/blender.exe", "blender"),
                                       (".venv/bin/python", "python"),
                                       ("/usr/bin/python3.11", "python"),
                                       ("C:/Py/python.exe", "python")])
def test_launcher_kind_from_the_name(exe, kind):
    assert Launcher.detect(exe).kind == kind


def test_cli_reports_bad_seeds_as_input_error(tmp_path, capsys):
    d = fake_diagram(tmp_path, "screen")
    code = main(["farm", "run", "--diagram", d, "--seeds", "3-1", "--out", str(tmp_path / "o"),
                 "--backend", "local", "--script", str(FAKE_SCRIPT)])
    assert code == 1
    assert "runs backwards" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_cli_names_a_missing_diagram_before_running_anything(tmp_path, capsys):
    d = fake_diagram(tmp_path, "screen")
    code = main(["farm", "run", "--diagram", d, str(tmp_path / "typo.json"), "--out",
                 str(tmp_path / "o"), "--backend", "local", "--script", str(FAKE_SCRIPT)])
    assert code == 1
    err = capsys.readouterr().err
    assert f"--diagram {tmp_path / 'typo.json'}: no such file" in err
    assert not (tmp_path / "o").exists()


def test_characters_and_exports_pass_through_to_every_task(tmp_path):
    """--rig (each, file made absolute), --rig-map, --export (each) and --keep-nla reach
    every task's batch_render.py arguments, after the batch's own flags."""
    import os
    cwd = os.getcwd()
    tasks = build_tasks(BatchSpec(
        diagrams=(fake_diagram(tmp_path, "screen"),), seeds=(0, 1), out=str(tmp_path / "out"),
        rigs=("hero.blend:HeroRig", "defense=/chars/ue.fbx", "A2=mixamo.glb"),
        rig_map="map.json", exports=("glb", "fbx"), keep_nla=True).resolved())
    assert len(tasks) == 2
    for t in tasks:
        args = list(t.script_args)
        tail = args[args.index("--seed") + 2:]
        assert tail == ["--still", "--rig", f"{cwd}/hero.blend:HeroRig",
                        "--rig", "defense=/chars/ue.fbx", "--rig", f"A2={cwd}/mixamo.glb",
                        "--rig-map", f"{cwd}/map.json", "--export", "glb", "--export", "fbx",
                        "--keep-nla"]


@pytest.mark.parametrize("fields, words", [
    ({"exports": ("obj",)}, ["unknown export format 'obj'", "glb, fbx"]),
    ({"rigs": ("HeroRig",)}, ["--rig HeroRig", "character file"]),
])
def test_bad_character_options_are_refused(tmp_path, fields, words):
    with pytest.raises(FarmError) as info:
        build_tasks(spec(tmp_path, **fields))
    text = str(info.value) + " " + (info.value.hint or "")
    assert all(w in text for w in words), text


def test_cli_passes_rig_options_to_the_tasks(tmp_path, capsys):
    import json
    from farm_support import PYTHON
    good = fake_diagram(tmp_path, "good")
    rig = tmp_path / "hero.glb"
    rig.write_bytes(b"glTF")
    code = main(["farm", "run", "--diagram", good, "--seeds", "1", "--backend", "local",
                 "--blender", PYTHON.exe, "--script", str(FAKE_SCRIPT), "--out",
                 str(tmp_path / "out"), "--rig", f"offense={rig}", "--rig", f"{rig}",
                 "--rig-map", str(tmp_path / "m.json"), "--export", "fbx", "--export", "fbx",
                 "--keep-nla", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0, report
    argv = json.loads((tmp_path / "out" / "good" / "seed-1" / "argv.json").read_text())
    tail = argv[argv.index("--still") + 1:]
    assert tail == ["--rig", f"offense={rig}", "--rig", str(rig), "--rig-map",
                    str(tmp_path / "m.json"), "--export", "fbx", "--keep-nla"]
