"""More unlabelled data for the embedding: CMU takes carried onto the SNU skeleton by the
engine's retargeting (``retarget.onto_skeleton``), read by ``corpus.load_retargeted``; and
the augmentation parts the ablation table switches one at a time."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.embedding.corpus import load_retargeted, prepare_motion
from motion_grammar_addon.embedding.frames import root_features, skeleton_signature
from motion_grammar_addon.motion import read_bvh
from motion_grammar_addon.motion.fk import forward_kinematics
from motion_grammar_addon.motion.units import court_positions, guess_unit
from motion_grammar_addon.retarget import RetargetOptions, map_bones
from motion_grammar_addon.retarget.onto_skeleton import retarget_motion

LIMBS = [(a + s, b + s) for s in (".L", ".R") for a, b in
         (("upper_arm", "lower_arm"), ("lower_arm", "hand"), ("thigh", "shin"),
          ("shin", "foot"))] + [("hips", "head")]


@pytest.fixture(scope="module")
def snu(shared_mocap):
    return prepare_motion(read_bvh(shared_mocap / "snu_basketball/motion/s_004_1_1.bvh"))


def _court_joints(motion):
    pos = forward_kinematics(motion)
    return court_positions(pos.reshape(-1, 3), guess_unit(motion.skeleton)).reshape(pos.shape)


def _directions(motion, roles):
    sk = motion.skeleton
    mapped = map_bones("m", list(sk.names), list(sk.parents)).mapped
    pos = _court_joints(motion)
    out = []
    for a, b in roles:
        d = pos[:, sk.names.index(mapped[b])] - pos[:, sk.names.index(mapped[a])]
        out.append(d / np.linalg.norm(d, axis=-1, keepdims=True))
    return np.stack(out, axis=1)


def _leg_speed(motion) -> float:
    """Median floor speed of the hips in leg lengths per second."""
    sk = motion.skeleton
    mapped = map_bones("m", list(sk.names), list(sk.parents)).mapped
    pos = _court_joints(motion)
    j = [sk.names.index(mapped[r]) for r in ("thigh.L", "shin.L", "foot.L")]
    leg = np.linalg.norm(pos[0, j[1]] - pos[0, j[0]]) + np.linalg.norm(pos[0, j[2]] -
                                                                        pos[0, j[1]])
    step = np.linalg.norm(np.diff(pos[:, 0, :2], axis=0), axis=1) * motion.fps
    return float(np.median(step) / leg)


def test_onto_its_own_skeleton_nothing_moves(snu):
    back = retarget_motion(snu, snu.skeleton, options=RetargetOptions(foot_lock=False))
    assert back.skeleton.names == snu.skeleton.names
    assert np.abs(forward_kinematics(back) - forward_kinematics(snu)).max() < 1e-6


@pytest.mark.parametrize("take", ["cmu_mb2/06_05.bvh", "cmu16_30fps_cm/16_35_1.bvh"])
def test_cmu_take_on_the_snu_skeleton_keeps_every_limb_direction(shared_mocap, snu, take):
    """A CMU dribble / run (31 joints, other units, rest and bone axes) carried onto the SNU
    skeleton: the result is SNU-skeleton motion (same signature, so one model reads both)
    whose arms, legs and trunk point where the CMU subject's do, moving at the same speed
    in leg lengths per second."""
    cmu = prepare_motion(read_bvh(shared_mocap / take))
    out = retarget_motion(cmu, snu.skeleton, options=RetargetOptions(root_motion="scale",
                                                                     foot_lock=False))
    assert skeleton_signature(out.skeleton) == skeleton_signature(snu.skeleton)
    assert out.num_frames == cmu.num_frames and out.fps == cmu.fps
    err = np.degrees(np.arccos(np.clip(np.sum(_directions(cmu, LIMBS) *
                                              _directions(out, LIMBS), axis=-1), -1, 1)))
    assert np.median(err) < 2.0 and np.percentile(err, 95) < 6.0, np.percentile(err, [50, 95])
    speed_src, speed_out = _leg_speed(cmu), _leg_speed(out)
    assert speed_src > 0.3                      # these takes move
    assert abs(speed_out - speed_src) < 0.05 * speed_src, (speed_src, speed_out)
    assert np.median(root_features(out)[:, 0]) > 0.3     # the head's root input sees it


def test_load_retargeted_gives_unlabelled_snu_takes(shared_mocap, snu, tmp_path):
    for name in ("06_05.bvh", "06_07.bvh"):
        (tmp_path / name).write_bytes((shared_mocap / "cmu_mb2" / name).read_bytes())
    takes = load_retargeted([tmp_path], snu.skeleton)
    assert [t.name for t in takes] == ["06_05", "06_07"]
    for t in takes:
        assert skeleton_signature(t.motion.skeleton) == skeleton_signature(snu.skeleton)
        assert t.features.shape == (t.motion.num_frames, 189)
        assert (t.labels == -1).all() and not t.clips
        assert np.abs(t.features).max() <= 1.0 + 1e-6      # rotation matrices


def test_mirroring_and_speed_changes_switch_separately(shared_mocap):
    from motion_grammar_addon.embedding.bundle import default_model_path, load_model
    from motion_grammar_addon.embedding.corpus import load_corpus
    from motion_grammar_addon.embedding.train import SPEEDS, take_sequences
    model = load_model(default_model_path())
    takes, terminals = load_corpus([shared_mocap / "snu_basketball"], terminals=model.terminals)
    take = next(t for t in takes if (t.labels >= 0).any())
    n = len(take.labels)
    assert len(take_sequences(model, take, terminals)) == 2 + 2 * len(SPEEDS)
    mirrored = take_sequences(model, take, terminals, speeds=())
    assert len(mirrored) == 2 and len(mirrored[1].labels) == n
    sped = take_sequences(model, take, terminals, mirror=False)
    assert [len(s.labels) for s in sped] == [n] + [len(np.arange(0, n - 1 + 1e-9, s))
                                                   for s in SPEEDS]
    assert len(take_sequences(model, take, terminals, augment=False)) == 1


def test_embed_train_takes_cmu_folders_as_retargeted_unlabelled_frames(shared_mocap, tmp_path,
                                                                      tiny_snu):
    """``embed train --retarget DIR``: the CMU takes (another skeleton, refused as a
    source) join the autoencoder's frames on the SNU skeleton; the model still serves the
    SNU skeleton only."""
    pytest.importorskip("torch")
    import json
    import subprocess
    import sys
    from pathlib import Path
    from motion_grammar_addon.embedding.bundle import load_model
    root = tiny_snu
    cmu = tmp_path / "cmu"
    cmu.mkdir()
    (cmu / "06_05.bvh").write_bytes((shared_mocap / "cmu_mb2" / "06_05.bvh").read_bytes())
    out = tmp_path / "m.mgemb"
    repo = Path(__file__).resolve().parents[2]
    run = subprocess.run([sys.executable, "-m", "motion_grammar_addon", "embed", "train",
                          "--source", str(root), "--retarget", str(cmu), "--out", str(out),
                          "--epochs", "1", "--stride", "8", "--head-epochs", "2"],
                         capture_output=True, text=True, timeout=600, cwd=repo)
    assert run.returncode == 0, run.stderr[-2000:]
    model = load_model(out)
    snu_frames = sum(read_bvh(p).num_frames for p in (root / "motion").glob("*.bvh"))
    assert json.loads(run.stdout.strip().splitlines()[-1])["frames"] == model.info["frames"]
    assert model.info["frames"] == snu_frames + prepare_motion(read_bvh(cmu / "06_05.bvh")
                                                               ).num_frames
    assert "06_05" in model.info["takes"]
    model.check_skeleton(read_bvh(next((root / "motion").glob("*.bvh"))).skeleton)
