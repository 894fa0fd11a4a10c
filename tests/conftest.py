"""Shared fixtures: where the real motion capture lives.

``../shared/mocap`` sits beside the clone on developer machines and in CI. A test that needs
it skips on a machine without it, except in CI (``CI=true``), where its absence is an error.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_MOCAP = Path(os.environ.get("MG_SHARED_MOCAP", REPO.parent / "shared" / "mocap"))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def shared_mocap() -> Path:
    if not SHARED_MOCAP.is_dir():
        if os.environ.get("CI") == "true":
            raise RuntimeError(f"CI needs the shared motion capture at {SHARED_MOCAP}")
        pytest.skip(f"no shared motion capture at {SHARED_MOCAP}")
    return SHARED_MOCAP


@pytest.fixture()
def tiny_snu(tmp_path, shared_mocap) -> Path:
    """Two SNU players of one take with their .lab, copied in the SNU layout (training
    tests in the engine and in Blender)."""
    snu = shared_mocap / "snu_basketball"
    root = tmp_path / "tiny_snu"
    (root / "motion").mkdir(parents=True)
    (root / "annotation").mkdir()
    for bvh in sorted((snu / "motion").glob("s_004_1_*.bvh")):
        (root / "motion" / bvh.name).write_bytes(bvh.read_bytes())
    (root / "annotation" / "s_004_1.lab").write_bytes((snu / "annotation" / "s_004_1.lab")
                                                      .read_bytes())
    return root
