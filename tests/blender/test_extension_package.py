"""The packaged extension: Blender's own builder and validator, then install, enable, run an
operator, disable and uninstall in a fresh Blender process (the dev copy stays out of it)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import bpy
import pytest

REPO = Path(__file__).resolve().parents[2]


def _builder() -> Path:
    scripts = Path(bpy.utils.system_resource('SCRIPTS'))
    path = scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    assert path.is_file(), path
    return path


def _run(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300,
                          **kwargs)


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    done = _run([str(_builder()), "build", "--source-dir", str(REPO), "--output-dir", str(out)])
    assert done.returncode == 0, done.stdout + done.stderr
    zips = sorted(out.glob("motion_grammar-*.zip"))
    assert len(zips) == 1, done.stdout
    return zips[0]


def test_manifest_validates():
    done = _run([str(_builder()), "validate", str(REPO)])
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Success" in done.stdout


def test_package_leaves_dev_files_out(package):
    names = zipfile.ZipFile(package).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert any(n.startswith("motion_grammar_addon/") for n in names)
    assert any(n.startswith("operators/") for n in names)
    for banned in ("tests/", "bench/", ".venv", ".scratch", ".git", "requirements/", "Makefile",
                   "__pycache__", ".ci/", "docs/"):
        assert not any(n.startswith(banned) or f"/{banned}" in n for n in names), banned


_INSTALL_SCRIPT = textwrap.dedent("""
    import json, os, sys
    from pathlib import Path
    import bpy, addon_utils
    zip_path, bvh_dir, bvh_name = sys.argv[1:4]
    result = {}
    bpy.ops.wm.read_homefile(use_empty=True)
    repos = bpy.context.preferences.extensions.repos
    index = next(i for i, r in enumerate(repos) if r.module == "user_default")
    result["install"] = sorted(bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True))
    module = "bl_ext.user_default.motion_grammar"
    result["enabled"] = list(addon_utils.check(module))
    result["installed_dir"] = os.path.isdir(os.path.join(repos[index].directory, "motion_grammar"))
    result["operator"] = sorted(bpy.ops.motion_grammar.import_bvh(
        source="FILES", directory=bvh_dir, files=[{"name": bvh_name}], label="walk"))
    lib = bpy.context.scene.motion_grammar_library
    result["clips"] = [(c.name, c.terminal, c.length) for c in lib.clips]
    result["module_file"] = sys.modules[module].__file__
    prefs = bpy.context.preferences.addons[module].preferences
    prefs_class = type(prefs)
    result["prefs"] = [prefs_class.bl_idname, prefs.chains, prefs.time_limit, prefs.seed]
    names = ("MOTIONGRAMMAR_PT_library", "MOTION_GRAMMAR_OT_import_bvh")
    result["registered_before_disable"] = [hasattr(bpy.types, n) for n in names] + [
        prefs_class.is_registered]
    addon_utils.disable(module, default_set=True)
    result["registered_after_disable"] = [hasattr(bpy.types, n) for n in names] + [
        prefs_class.is_registered]
    result["uninstall"] = sorted(bpy.ops.extensions.package_uninstall(
        repo_index=index, pkg_id="motion_grammar"))
    result["installed_dir_after"] = os.path.isdir(
        os.path.join(repos[index].directory, "motion_grammar"))
    print("RESULT " + json.dumps(result))
""")


def test_install_enable_run_disable_uninstall(package, tmp_path, shared_mocap):
    script = tmp_path / "install_probe.py"
    script.write_text(_INSTALL_SCRIPT)
    home = tmp_path / "home"
    env = dict(os.environ, HOME=str(home), TMPDIR=str(tmp_path),
               XDG_CACHE_HOME=str(home / ".cache"),
               BLENDER_USER_RESOURCES=str(home / "blender_user"))
    home.mkdir()
    bvh = shared_mocap / "cmu16_30fps_cm" / "16_11_1.bvh"
    done = subprocess.run(["timeout", "-k", "10", "240", sys.executable, str(script),
                           str(package), str(bvh.parent), bvh.name],
                          capture_output=True, text=True, env=env, timeout=300)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-3000:] + done.stderr[-3000:]
    result = json.loads(lines[-1][len("RESULT "):])
    assert result["install"] == ["FINISHED"]
    assert result["enabled"] == [True, True]
    assert result["installed_dir"] is True
    assert str(home) in result["module_file"]          # the installed copy, not the repo
    assert result["operator"] == ["FINISHED"]
    assert result["clips"] == [["16_11_1:0-133:walk", "walk", 134]]
    assert result["prefs"] == ["bl_ext.user_default.motion_grammar", 4, 10.0, 0]
    assert result["registered_before_disable"] == [True, True, True]
    assert result["registered_after_disable"] == [False, False, False]
    assert result["uninstall"] == ["FINISHED"]
    assert result["installed_dir_after"] is False
