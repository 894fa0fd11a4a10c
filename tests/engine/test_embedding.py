"""Motion embedding on real capture: features, training, save/load, discovery, refusal.

Training here is deliberately small (a few SNU takes, two epochs); the full-data numbers are
produced by bench/bench_embedding.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from motion_grammar_addon.embedding import pose_features, stack_windows
from motion_grammar_addon.embedding.bundle import default_model_path, load_model
from motion_grammar_addon.embedding.corpus import load_corpus, split_takes, take_group
from motion_grammar_addon.embedding.discover import local_minima
from motion_grammar_addon.embedding.evaluate import boundary_f1, reconstruction_table
from motion_grammar_addon.embedding.model import TrainConfig
from motion_grammar_addon.embedding.torch_support import import_torch
from motion_grammar_addon.embedding.train import train_model
from motion_grammar_addon.errors import LibraryError, MissingDependencyError
from motion_grammar_addon.motion import read_bvh

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def small_corpus(shared_mocap, tmp_path_factory):
    """Three SNU takes (all players) copied with their labels into a small source folder."""
    src = shared_mocap / "snu_basketball"
    root = tmp_path_factory.mktemp("snu_small")
    (root / "motion").mkdir()
    (root / "annotation").mkdir()
    for take in ("s_003_1", "s_004_2", "s_006_1"):
        (root / "annotation" / f"{take}.lab").write_bytes(
            (src / "annotation" / f"{take}.lab").read_bytes())
        for bvh in (src / "motion").glob(f"{take}_*.bvh"):
            (root / "motion" / bvh.name).write_bytes(bvh.read_bytes())
    return load_corpus([root])


@pytest.fixture(scope="module")
def small_model(small_corpus):
    takes, terminals = small_corpus
    return train_model(takes, terminals, TrainConfig(epochs=2, seed=3))


def test_pose_features_are_rotation_matrices_of_non_root_joints(shared_mocap):
    motion = read_bvh(shared_mocap / "snu_basketball/motion/s_003_1_1.bvh")
    feats = pose_features(motion)
    assert feats.shape == (motion.num_frames, 21 * 9)
    assert np.abs(feats).max() <= 1.0 + 1e-6
    mats = feats.reshape(-1, 21, 3, 3)
    eye = np.einsum("fjab,fjcb->fjac", mats, mats)
    assert np.allclose(eye, np.eye(3), atol=1e-5)
    windows = stack_windows(feats)
    assert windows.shape == (motion.num_frames, 5 * 189)
    assert np.array_equal(windows[10, 2 * 189:3 * 189], feats[10])
    assert np.array_equal(windows[10, :189], feats[8])


def test_corpus_labels_and_phase_follow_the_lab_files(small_corpus):
    takes, terminals = small_corpus
    assert {"dribble", "pass", "catch"} <= set(terminals)
    take = next(t for t in takes if t.name == "s_003_1_1")
    start, end, terminal = take.clips[0]
    assert terminals[take.labels[start]] == terminal
    assert take.phase[start] == pytest.approx(0.0, abs=1e-6)
    assert take.phase[end] == pytest.approx(0.0, abs=1e-6)
    assert take.phase[(start + end) // 2] > 0.9
    assert take_group("s_003_1_2") == "s_003_1"


def test_holdout_keeps_whole_takes_together(small_corpus):
    takes, _ = small_corpus
    train, held = split_takes(takes, 0.34, seed=1)
    held_groups = {t.group for t in held}
    assert held_groups and not held_groups & {t.group for t in train}
    assert all(sum(t.group == g for t in held) >= 2 for g in held_groups)


def test_training_is_reproducible_with_a_seed(small_corpus, small_model):
    takes, terminals = small_corpus
    again = train_model(takes, terminals, TrainConfig(epochs=2, seed=3))
    frames = takes[0].features[:50]
    assert np.array_equal(small_model.encode(frames), again.encode(frames))
    seg_a, probs_a = small_model.predict(frames)
    seg_b, probs_b = again.predict(frames)
    assert np.array_equal(seg_a, seg_b) and np.array_equal(probs_a, probs_b)


def test_two_codes_beat_two_principal_components(small_corpus, small_model):
    takes, _ = small_corpus
    train, held = split_takes(takes, 0.34, seed=1)
    table = reconstruction_table(small_model, train, held)
    print(table)
    assert table["autoencoder (2 codes)"] < table["PCA (2 components)"]


def test_save_load_round_trip_and_skeleton_refusal(small_model, tmp_path, shared_mocap):
    path = small_model.save(tmp_path / "model.mgemb")
    loaded = load_model(path)
    frames = np.random.default_rng(0).uniform(-1, 1, (20, 189)).astype(np.float32)
    assert np.allclose(loaded.predict(frames)[1], small_model.predict(frames)[1], atol=1e-6)
    assert loaded.terminals == small_model.terminals
    cmu = read_bvh(shared_mocap / "cmu_mb2/06_01.bvh")
    with pytest.raises(LibraryError, match="another skeleton"):
        loaded.predict_motion(cmu, where="06_01.bvh")


def test_load_refuses_a_file_that_is_not_a_model(tmp_path):
    bad = tmp_path / "x.mgemb"
    bad.write_text("not a model")
    with pytest.raises(LibraryError, match="not an embedding model"):
        load_model(bad)
    with pytest.raises(LibraryError, match="no embedding model"):
        load_model(tmp_path / "missing.mgemb")


def test_missing_torch_gives_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingDependencyError, match="torch"):
        import_torch()


def test_local_minima_and_boundary_f1():
    t = np.arange(60)
    signal = np.abs(np.sin(np.pi * t / 20))
    assert list(local_minima(signal, smooth=1)) == [0, 20, 40, 59]
    assert boundary_f1([0, 20, 40], [1, 23, 50], tolerance=5) == (2, 3, 3)


def test_shipped_model_discovers_labelled_clips_in_a_real_take(shared_mocap):
    model = load_model(default_model_path())
    take = shared_mocap / "snu_basketball/motion/s_003_1_1.bvh"
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "embed", "discover",
                          str(take), "--json"], capture_output=True, text=True, timeout=300,
                         cwd=REPO)
    assert res.returncode == 0, res.stderr
    clips = json.loads(res.stdout)
    assert len(clips) >= 10
    frames = read_bvh(take).num_frames
    for clip in clips:
        assert set(clip) == {"start", "end", "terminal", "confidence"}
        assert 0 <= clip["start"] < clip["end"] < frames
        assert clip["terminal"] in model.terminals and 0 < clip["confidence"] <= 1
    assert sum(c["terminal"] == "dribble" for c in clips) >= 3   # the take is mostly dribbling


def test_discover_refuses_another_skeleton_with_exit_1(shared_mocap):
    res = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "embed", "discover",
                          str(shared_mocap / "cmu_mb2/06_01.bvh"), "--json"],
                         capture_output=True, text=True, timeout=300, cwd=REPO)
    assert res.returncode == 1 and "another skeleton" in res.stderr and res.stdout == ""


def test_training_without_any_labels_is_refused(shared_mocap, tmp_path):
    for name in ("16_11_1.bvh", "16_12_1.bvh"):
        (tmp_path / name).write_bytes((shared_mocap / "cmu16_30fps_cm" / name).read_bytes())
    takes, terminals = load_corpus([tmp_path])
    assert terminals == [] and all((t.labels < 0).all() for t in takes)
    with pytest.raises(LibraryError, match="no labelled frames|none of the takes"):
        train_model(takes, terminals, TrainConfig(epochs=1))
