"""Blender suite: real ``bpy`` (4.5 from .venv, 5.0 from .venv-blender5), never mocked.

Isolation happens here, BEFORE the first ``import bpy``: HOME, TMPDIR, XDG_CACHE_HOME and
BLENDER_USER_RESOURCES point into ``.scratch/`` (``make test`` sets them already; a bare
``pytest tests/blender`` gets its own folder per venv). The extension is loaded from the
source tree as a real extension (``bl_ext.mgdev.motion_grammar``) through a dev repository
whose directory holds a symlink ``motion_grammar -> <repo>``; it is disabled again in the
session teardown, because bpy 4.5 hangs at exit while an Operator/Panel is registered.
Each test starts from ``read_homefile(use_empty=True)``, which keeps the add-on enabled.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_VENV_TAG = Path(sys.prefix).name.lstrip(".") or "python"
SCRATCH = Path(os.environ.get("MG_BLENDER_SCRATCH", REPO / ".scratch" / f"pytest-{_VENV_TAG}"))
for _var, _sub in (("HOME", "home"), ("TMPDIR", "tmp"), ("XDG_CACHE_HOME", "home/.cache"),
                   ("BLENDER_USER_RESOURCES", "blender_user")):
    os.environ[_var] = str(SCRATCH / _sub)
    Path(os.environ[_var]).mkdir(parents=True, exist_ok=True)
tempfile.tempdir = None   # forget a cached /tmp: pytest's tmp_path then lands in .scratch too

import bpy  # noqa: E402  (after the isolation above, exactly once per process)
import addon_utils  # noqa: E402
import pytest  # noqa: E402

EXTENSION_ID = "motion_grammar"
DEV_REPO_MODULE = "mgdev"
ADDON_MODULE = f"bl_ext.{DEV_REPO_MODULE}.{EXTENSION_ID}"


def _dev_repo_dir() -> Path:
    """A folder holding ``motion_grammar`` -> the repository (Blender follows the link)."""
    folder = SCRATCH / "ext_repo"
    folder.mkdir(parents=True, exist_ok=True)
    link = folder / EXTENSION_ID
    if link.is_symlink() and Path(os.readlink(link)) != REPO:
        link.unlink()
    if not link.exists():
        link.symlink_to(REPO, target_is_directory=True)
    return folder


@pytest.fixture(scope="session")
def addon():
    """The enabled extension's root module (``bl_ext.mgdev.motion_grammar``)."""
    prefs = bpy.context.preferences
    repo = prefs.extensions.repos.new(name="MG Dev", module=DEV_REPO_MODULE,
                                      custom_directory=str(_dev_repo_dir()), source='USER')
    module = addon_utils.enable(ADDON_MODULE, default_set=True, handle_error=None)
    assert module is not None, f"could not enable {ADDON_MODULE}"
    try:
        yield module
    finally:
        addon_utils.disable(ADDON_MODULE, default_set=True)
        prefs.extensions.repos.remove(repo)


@pytest.fixture(scope="session")
def mg(addon):
    """Import a submodule of the extension: ``mg("blender_io.armature")``."""
    def load(name: str):
        return importlib.import_module(f"{ADDON_MODULE}.{name}")
    return load


@pytest.fixture(scope="session")
def engine(mg):
    """The engine package as loaded inside the extension (same classes as the add-on sees)."""
    return mg("motion_grammar_addon")


@pytest.fixture(scope="session")
def library(mg):
    """The shipped sample library, loaded through the add-on's package."""
    lib = mg("motion_grammar_addon.library")
    return lib.load_library(lib.default_library_path())


@pytest.fixture(autouse=True)
def empty_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


@pytest.fixture(scope="session")
def mocap_files(shared_mocap):
    """One real BVH per data set with its unit: SNU (cm), CMU mb2 (CMU units), cmu16 (cm)."""
    return {
        "snu": (shared_mocap / "snu_basketball" / "motion" / "s_003_1_1.bvh", "cm"),
        "cmu_mb2": (sorted((shared_mocap / "cmu_mb2").glob("*.bvh"))[0], "cmu"),
        "cmu16": (shared_mocap / "cmu16_30fps_cm" / "16_11_1.bvh", "cm"),
    }


def pytest_sessionfinish(session, exitstatus):
    session.config._mg_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """bpy 4.5 deadlocks at exit if any test left an Operator/Panel registered; the session
    is over and reported here, so leave without running Blender's exit handlers."""
    if bpy.app.version < (5, 0, 0) and hasattr(config, "_mg_exitstatus"):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config._mg_exitstatus)
