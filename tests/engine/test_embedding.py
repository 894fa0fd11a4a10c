"""Motion embedding on real capture: features, augmentation, training, the numpy model file,
grammar-constrained decoding, discovery, refusal.

Training here is small (a few SNU sessions, few epochs); the cross-validated numbers are
produced by ``bench/bench_embedding.py cv`` (docs/embedding.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from itertools import product
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.embedding import pose_features, stack_windows
from motion_grammar_addon.embedding.frames import ROOT_FEATURES, root_features
from motion_grammar_addon.embedding.augment import (change_speed, mirror_labels, mirror_map,
                                                    mirror_pose_features)
from motion_grammar_addon.embedding.bundle import default_model_path, load_model
from motion_grammar_addon.embedding.corpus import load_corpus, session_of, take_group
from motion_grammar_addon.embedding.crossval import session_folds
from motion_grammar_addon.embedding.decode import (allowed_transitions, grammar_label_spans,
                                                   sequence_allowed, viterbi_segments)
from motion_grammar_addon.embedding.discover import discover_take
from motion_grammar_addon.embedding.segments import boundary_spans, local_minima
from motion_grammar_addon.embedding.evaluate import boundary_f1, evaluate_model
from motion_grammar_addon.embedding.events import EventEstimator
from motion_grammar_addon.errors import LibraryError, MissingDependencyError
from motion_grammar_addon.library.labels import read_lab
from motion_grammar_addon.library.terminals import terminal_for
from motion_grammar_addon.motion import read_bvh

REPO = Path(__file__).resolve().parents[2]
SMALL_TRAIN = ("s_006", "s_009")     # sessions the small model learns from (broad labels)
SMALL_HELD = "s_004"                 # a session it never sees, whose terminals those cover


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motion_grammar_addon", "embed", *args],
                          capture_output=True, text=True, timeout=600, cwd=REPO)


@pytest.fixture(scope="module")
def snu_corpus(shared_mocap):
    return load_corpus([shared_mocap / "snu_basketball"])


@pytest.fixture(scope="module")
def small_model(snu_corpus):
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from motion_grammar_addon.embedding.model import HeadConfig, TrainConfig
    from motion_grammar_addon.embedding.train import train_model
    takes, terminals = snu_corpus
    train = [t for t in takes if session_of(t) in SMALL_TRAIN]
    return train_model(train, terminals, TrainConfig(epochs=2, seed=3, frame_stride=4),
                       HeadConfig(epochs=12, seed=3))


def test_pose_features_are_rotation_matrices_of_non_root_joints(shared_mocap):
    motion = read_bvh(shared_mocap / "snu_basketball/motion/s_003_1_1.bvh")
    feats = pose_features(motion)
    assert feats.shape == (motion.num_frames, 21 * 9)
    mats = feats.reshape(-1, 21, 3, 3)
    assert np.allclose(np.einsum("fjab,fjcb->fjac", mats, mats), np.eye(3), atol=1e-5)
    windows = stack_windows(feats)
    assert np.array_equal(windows[10, :189], feats[8])


def test_sessions_are_the_cross_validation_unit(snu_corpus):
    takes, _ = snu_corpus
    assert session_of("s_003_1_2") == "s_003" and session_of("69_01") == "69"
    assert take_group("s_003_1_2") == "s_003_1"
    folds = session_folds(takes, 3)
    held = [s for f in folds for s in f]
    assert sorted(held) == sorted({session_of(t) for t in takes if (t.labels >= 0).any()})
    assert len(held) == len(set(held))               # every session held out exactly once


def test_mirroring_swaps_left_and_right(shared_mocap, snu_corpus):
    motion = read_bvh(shared_mocap / "snu_basketball/motion/s_004_1_1.bvh")
    perm, axis = mirror_map(motion.skeleton)
    names = motion.skeleton.names
    assert names[perm[names.index("LeftHand")]] == "RightHand" and axis == 2
    feats = pose_features(motion)
    mirrored = mirror_pose_features(feats, perm, axis)
    assert np.array_equal(mirror_pose_features(mirrored, perm, axis), feats)
    mats = mirrored.reshape(len(feats), -1, 3, 3)
    assert np.allclose(np.linalg.det(mats), 1.0, atol=1e-5)
    _, terminals = snu_corpus
    labels = np.array([terminals.index("pivot_left"), terminals.index("dribble"), -1])
    swapped = mirror_labels(labels, terminals)
    assert [terminals[swapped[0]], terminals[swapped[1]], swapped[2]] == \
        ["pivot_right", "dribble", -1]


def test_hand_features_tell_dribbling_from_running_in_every_session(snu_corpus):
    """The hands' vertical-speed spread (root features 7-8) is higher while dribbling than
    while running in every session that labels both (s_003's dribbles are as fast as runs)."""
    takes, terminals = snu_corpus
    dribble, run = terminals.index("dribble"), terminals.index("run")
    pumping = {}
    for t in takes:
        for k in (dribble, run):
            if (t.labels == k).any():
                pumping.setdefault((session_of(t), k), []).append(t.root[t.labels == k, 7:9]
                                                                  .max(axis=1))
    both = {s for s, k in pumping if (s, dribble) in pumping and (s, run) in pumping}
    assert len(both) >= 2
    for session in both:
        assert np.median(np.concatenate(pumping[session, dribble])) > \
            1.2 * np.median(np.concatenate(pumping[session, run])), session


def test_root_features_of_the_retargeted_cmu_takes_move(shared_mocap):
    """The retargeted CMU skeleton's rest offsets are not mirror-symmetric; its hips are
    still found by name, so its walks have a forward speed (they were all zeros)."""
    motion = read_bvh(shared_mocap / "snu_cmu69_retarget/motion/69_01_1.bvh")
    root = root_features(motion)
    assert root.shape == (motion.num_frames, ROOT_FEATURES)
    assert np.median(root[:, 0]) > 0.5 and np.median(root[:, 4]) > 0.8


def test_speed_change_keeps_labels_with_their_frames():
    feats = np.arange(100, dtype=np.float32)[:, None]
    labels = np.repeat([0, 1], 50)
    fast, fast_labels, clips = change_speed(feats, labels, [(0, 49, "a"), (50, 99, "b")], 1.25)
    assert len(fast) == 80 and fast_labels[39] == 0 and fast_labels[41] == 1
    assert clips == [(0, 39, "a"), (40, 79, "b")]


def test_grammar_transitions_follow_the_productions(grammar):
    terms = list(grammar.terminals)
    allowed = allowed_transitions(grammar, terms)

    def ok(a, b):
        return bool(allowed[terms.index(a), terms.index(b)])
    assert ok("dribble", "dribble") and ok("dribble", "pass") and ok("catch", "layup")
    assert ok("fake_shot", "shoot") and ok("pass", "run") and ok("guard", "block")
    assert not ok("pass", "catch")          # after a pass comes a move (Moves is not empty)
    assert not ok("catch", "fake_shot")     # a fake shot follows a pivot, not a catch
    # every transition the grammar's own derivations produce is allowed
    from motion_grammar_addon.grammar.derive import derive

    class Rng:
        def __init__(self, seed):
            self.g = np.random.default_rng(seed)

        def random(self):
            return float(self.g.random())
    for seed, start in product(range(40), ("S_A", "S_D")):
        leaves = derive(grammar, start, Rng(seed))[0].leaves()
        assert sequence_allowed(leaves, allowed, terms), leaves


def test_constrained_decoding_never_outputs_a_forbidden_sequence(grammar):
    terms = list(grammar.terminals)
    allowed = allowed_transitions(grammar, terms)
    rng = np.random.default_rng(7)
    min_frames = rng.integers(3, 12, len(terms))
    for trial in range(25):
        f = int(rng.integers(40, 400))
        logits = rng.normal(size=(f, len(terms))) * rng.uniform(0.5, 4)
        probs = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
        boundary = rng.uniform(0, 1, f)
        segments = viterbi_segments(probs, boundary, min_frames, allowed)
        assert segments[0].start == 0 and segments[-1].end == f - 1
        assert all(a.end + 1 == b.start for a, b in zip(segments, segments[1:]))
        assert sequence_allowed([terms[s.terminal] for s in segments], allowed, terms)
        long_enough = [s.end - s.start + 1 >= min(min_frames[s.terminal], f)
                       for s in segments]
        assert all(long_enough)
    # where the frames say pass then catch, the decoder must put a move between them
    p = np.full((60, len(terms)), 1e-3)
    p[:30, terms.index("pass")] = 1
    p[30:, terms.index("catch")] = 1
    p[25:35, terms.index("run")] = 0.3
    segs = viterbi_segments(p / p.sum(1, keepdims=True), np.full(60, 0.1),
                            np.full(len(terms), 3), allowed)
    sequence = [terms[s.terminal] for s in segs]
    assert "run" in sequence and sequence_allowed(sequence, allowed, terms)
    unconstrained = viterbi_segments(p / p.sum(1, keepdims=True), np.full(60, 0.1),
                                     np.full(len(terms), 3), None)
    assert [terms[s.terminal] for s in unconstrained] == ["pass", "catch"]


def test_span_decoding_never_outputs_a_forbidden_sequence(grammar):
    """The shipped decoder: spans between boundary peaks, labelled by a Viterbi pass over the
    grammar's transitions (and the minimum lengths where that leaves a sequence)."""
    terms = list(grammar.terminals)
    allowed = allowed_transitions(grammar, terms)
    rng = np.random.default_rng(11)
    for trial in range(40):
        f = int(rng.integers(30, 600))
        logits = rng.normal(size=(f, len(terms))) * rng.uniform(0.5, 5)
        probs = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
        spans = boundary_spans(rng.uniform(0, 1, f), smooth=int(rng.integers(1, 8)))
        assert spans[0][0] == 0 and spans[-1][1] == f - 1
        assert all(a[1] + 1 == b[0] for a, b in zip(spans, spans[1:]))
        assert all(b - a + 1 >= 6 for a, b in spans) or len(spans) == 1
        segments = grammar_label_spans(spans, probs, allowed, rng.integers(3, 40, len(terms)))
        assert [(s.start, s.end) for s in segments] == spans
        assert sequence_allowed([terms[s.terminal] for s in segments], allowed, terms)
    # frames saying pass then catch: the spans get a sequence the grammar allows
    p = np.full((60, len(terms)), 1e-3)
    p[:30, terms.index("pass")] = 1
    p[30:, terms.index("catch")] = 1
    segs = grammar_label_spans([(0, 29), (30, 59)], p / p.sum(1, keepdims=True), allowed)
    labels = [terms[s.terminal] for s in segs]
    assert labels != ["pass", "catch"] and sequence_allowed(labels, allowed, terms)


def test_seeded_training_reaches_a_stated_accuracy_on_an_unseen_session(snu_corpus,
                                                                        small_model):
    takes, _ = snu_corpus
    held = [t for t in takes if session_of(t) == SMALL_HELD and (t.labels >= 0).any()]
    report = evaluate_model(small_model, held)
    print(report)
    # two sessions, 2 autoencoder epochs on every 4th frame, 12 head epochs (early stopping
    # on one take of each session, then the refit); measured with seed 3: frame accuracy
    # 0.523, boundary F1 0.689, clip recall 0.529 (before the issue-16 follow-up: 0.356,
    # 0.569, 0.343; a broken pipeline gives about 0.05)
    row = report["grammar_viterbi"]
    assert row["frame_accuracy"] >= 0.45 and row["boundary_f1"] >= 0.60
    assert row["clip_recall"] >= 0.42


def test_early_stopping_validates_on_every_session(snu_corpus):
    """One take of every session with two or more labelled takes is held back for early
    stopping (one whole drill session stopped the head after 1-2 epochs), and no terminal
    loses its last training frames to it."""
    from motion_grammar_addon.embedding.train import validation_groups
    takes, _ = snu_corpus
    labelled = [t for t in takes if (t.labels >= 0).any()]
    groups = validation_groups(labelled)
    sessions = {session_of(t) for t in labelled}
    many = {s for s in sessions if len({t.group for t in labelled if session_of(t) == s}) > 1}
    assert {session_of(g) for g in groups} == many and len(groups) == len(many)
    fit = [t for t in labelled if t.group not in groups]
    held = [t for t in labelled if t.group in groups]
    seen = {int(k) for t in fit for k in np.unique(t.labels[t.labels >= 0])}
    assert all(set(np.unique(t.labels[t.labels >= 0]).tolist()) <= seen for t in held)
    share = sum(int((t.labels >= 0).sum()) for t in held) / \
        sum(int((t.labels >= 0).sum()) for t in labelled)
    assert 0.05 <= share <= 0.3


def test_numpy_recurrent_head_matches_torch():
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from motion_grammar_addon.embedding import numpy_nets
    from motion_grammar_addon.embedding.model import (HeadConfig, build_temporal_head,
                                                      state_arrays)
    torch.manual_seed(0)
    cfg = HeadConfig(channels=16, recurrent=True)
    head = build_temporal_head(12, 5, cfg).eval()
    x = np.random.default_rng(0).normal(size=(200, 12)).astype(np.float32)
    arrays = state_arrays(head, "head")
    with torch.no_grad():
        expected = head(torch.from_numpy(x[None]))[0].numpy()
    assert np.abs(numpy_nets.temporal_head(arrays, x, list(cfg.dilations)) - expected).max() \
        <= 1e-5


def test_training_is_reproducible_with_a_seed(snu_corpus, small_model):
    pytest.importorskip("torch")
    from motion_grammar_addon.embedding.model import TrainConfig
    from motion_grammar_addon.embedding.train import train_autoencoder_model
    takes, terminals = snu_corpus
    train = [t for t in takes if session_of(t) in SMALL_TRAIN]
    again = train_autoencoder_model(train, terminals, TrainConfig(epochs=2, seed=3,
                                                                  frame_stride=4))
    frames = takes[0].features[:50]
    assert np.array_equal(small_model.encode(frames), again.encode(frames))


def test_numpy_inference_matches_torch_on_the_shipped_model(shared_mocap):
    torch = pytest.importorskip("torch")
    from motion_grammar_addon.embedding.corpus import prepare_motion
    from motion_grammar_addon.embedding.model import modules_from_arrays
    model = load_model(default_model_path())
    ae, head = modules_from_arrays(model.arrays, model.dilations, len(model.terminals))
    k = len(model.terminals)
    for name in ("s_003_1_1", "s_007_2_2", "s_009_1_3", "s_010_1_1"):
        motion = prepare_motion(read_bvh(shared_mocap / f"snu_basketball/motion/{name}.bvh"))
        boundary, probs = model.predict_motion(motion)
        assert model.root_inputs
        with torch.no_grad():
            x = torch.from_numpy(model.standardise(pose_features(motion)))
            root = torch.from_numpy(root_features(motion))
            logits = head(torch.cat([ae.features(x), root], dim=1)[None])[0]
            t_probs = torch.softmax(logits[:, :k], dim=1).numpy()
            t_boundary = torch.sigmoid(logits[:, k]).numpy()
        assert np.abs(probs - t_probs).max() <= 1e-5, name
        assert np.abs(boundary - t_boundary).max() <= 1e-5, name
        ours, theirs = model.decode(boundary, probs), model.decode(t_boundary, t_probs)
        assert [(c.start, c.end, c.terminal, c.second) for c in ours] == \
            [(c.start, c.end, c.terminal, c.second) for c in theirs], name     # same clips
        assert np.allclose([c.confidence for c in ours], [c.confidence for c in theirs],
                           atol=1e-5)


def test_discovery_runs_without_torch(shared_mocap):
    """The shipped model in a Python where importing torch fails."""
    code = ("import sys, json; sys.modules['torch'] = None\n"
            "from motion_grammar_addon.embedding.discover import propose_clips\n"
            f"p = propose_clips({str(shared_mocap / 'snu_basketball/motion/s_006_1_1.bvh')!r})\n"
            "print(json.dumps([c.to_json() for c in p.clips]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, timeout=300)
    assert res.returncode == 0, res.stderr
    assert len(json.loads(res.stdout)) >= 5


def test_save_load_round_trip_and_skeleton_refusal(small_model, tmp_path, shared_mocap):
    path = small_model.save(tmp_path / "model.mgemb")
    loaded = load_model(path)
    rng = np.random.default_rng(0)
    frames = rng.uniform(-1, 1, (40, 189)).astype(np.float32)
    root = rng.normal(size=(40, ROOT_FEATURES)).astype(np.float32)
    assert loaded.root_size == ROOT_FEATURES
    assert np.array_equal(loaded.predict(frames, root)[1], small_model.predict(frames, root)[1])
    with pytest.raises(ValueError, match="root"):
        loaded.predict(frames)
    assert loaded.terminals == small_model.terminals
    assert np.array_equal(loaded.transitions, small_model.transitions)
    cmu = read_bvh(shared_mocap / "cmu_mb2/06_01.bvh")
    with pytest.raises(LibraryError, match="another skeleton") as err:
        discover_take(loaded, cmu, where="06_01.bvh")
    assert "embed train" in err.value.hint


def test_load_refuses_a_file_that_is_not_a_model(tmp_path):
    bad = tmp_path / "x.mgemb"
    bad.write_text("not a model")
    with pytest.raises(LibraryError, match="not an embedding model"):
        load_model(bad)
    with pytest.raises(LibraryError, match="no embedding model"):
        load_model(tmp_path / "missing.mgemb")


def test_missing_torch_says_training_needs_it(monkeypatch):
    from motion_grammar_addon.embedding.torch_support import import_torch
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingDependencyError, match="training"):
        import_torch()


def test_local_minima_and_boundary_f1():
    t = np.arange(60)
    signal = np.abs(np.sin(np.pi * t / 20))
    assert list(local_minima(signal, smooth=1)) == [0, 20, 40, 59]
    assert boundary_f1([0, 20, 40], [1, 23, 50], tolerance=5) == (2, 3, 3)


def test_event_frames_estimated_from_the_hands_match_the_labels(shared_mocap):
    src = shared_mocap / "snu_basketball"
    errors: dict[str, list[int]] = {}
    for lab in ("s_004_1.lab", "s_006_2.lab", "s_008_1.lab", "s_009_1.lab"):
        segments, _ = read_lab(src / "annotation" / lab, src / "motion")
        cache: dict = {}
        for seg in segments:
            terminal = terminal_for(seg.label)
            if seg.event_frame is None or terminal not in ("pass", "shoot", "catch"):
                continue
            est = cache.setdefault(seg.file, EventEstimator(read_bvh(seg.file)))
            name, frame = est.event(terminal, seg.start, seg.end)
            assert seg.start <= frame <= seg.end
            errors.setdefault(terminal, []).append(abs(frame - seg.event_frame))
    assert errors
    for terminal, errs in errors.items():
        assert np.mean(np.array(errs) <= 5) >= 0.6, (terminal, errs)


def test_shipped_model_discovers_labelled_clips_from_the_command_line(shared_mocap):
    model = load_model(default_model_path())
    take = shared_mocap / "snu_basketball/motion/s_003_1_1.bvh"
    res = _cli("discover", str(take), "--json")
    assert res.returncode == 0, res.stderr
    clips = json.loads(res.stdout)
    frames = read_bvh(take).num_frames
    assert len(clips) >= 5
    assert clips[0]["start"] == 0 and clips[-1]["end"] == frames - 1
    for clip in clips:
        assert set(clip) == {"start", "end", "terminal", "confidence", "second",
                             "second_confidence"}
        assert 0 <= clip["start"] < clip["end"] < frames
        assert clip["terminal"] in model.terminals and clip["second"] in model.terminals
        assert 0 <= clip["second_confidence"] <= 1 and 0 <= clip["confidence"] <= 1
        assert clip["second"] != clip["terminal"]
    assert sequence_allowed([c["terminal"] for c in clips], model.transitions, model.terminals)
    assert sum(c["terminal"] == "dribble" for c in clips) >= 2   # the take is mostly dribbling


def test_discover_refuses_another_skeleton_with_exit_1(shared_mocap):
    res = _cli("discover", str(shared_mocap / "cmu_mb2/06_01.bvh"), "--json")
    assert res.returncode == 1 and "another skeleton" in res.stderr and res.stdout == ""


def test_training_without_any_labels_is_refused(shared_mocap, tmp_path):
    pytest.importorskip("torch")
    from motion_grammar_addon.embedding.model import TrainConfig
    from motion_grammar_addon.embedding.train import train_model
    for name in ("16_11_1.bvh", "16_12_1.bvh"):
        (tmp_path / name).write_bytes((shared_mocap / "cmu16_30fps_cm" / name).read_bytes())
    takes, terminals = load_corpus([tmp_path])
    assert terminals == [] and all((t.labels < 0).all() for t in takes)
    with pytest.raises(LibraryError, match="none of the takes"):
        train_model(takes, terminals, TrainConfig(epochs=1))


def test_corpus_reads_library_segments_directly(shared_mocap):
    from motion_grammar_addon.library.labels import Segment
    bvh = shared_mocap / "snu_basketball/motion/s_003_1_1.bvh"
    cmu = shared_mocap / "cmu16_30fps_cm/16_11_1.bvh"
    assert cmu.is_file()
    takes, terminals = load_corpus([], segments=[Segment(bvh, "dribble", 10, 40),
                                                 Segment(bvh, "shoot", 41, 80),
                                                 Segment(bvh, "dribble", 10, 40)])
    (take,) = takes
    assert terminals == ["dribble", "shoot"] and take.clips == [(10, 40, "dribble"),
                                                                 (41, 80, "shoot")]
    assert (take.labels[10:41] == 0).all() and (take.labels[41:81] == 1).all()


def test_clips_map_back_to_the_file_frames(shared_mocap):
    """A 120 fps CMU file with a converter T-pose: prepared frame f is file frame 1 + 4 f."""
    from motion_grammar_addon.embedding.corpus import prepare_motion
    from motion_grammar_addon.embedding.discover import to_source_frames
    from motion_grammar_addon.embedding.segments import ProposedClip
    raw = read_bvh(shared_mocap / "cmu_mb2/06_01.bvh")
    prepared = prepare_motion(raw)
    assert raw.fps == pytest.approx(120) and prepared.fps == pytest.approx(30)
    (clip,) = to_source_frames([ProposedClip(0, 10, "walk", 0.9, "run", 0.1)], raw, prepared)
    assert (clip.start, clip.end, clip.second) == (1, 41, "run")
