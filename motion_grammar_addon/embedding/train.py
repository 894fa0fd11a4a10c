"""Train an embedding model from folders of capture (``embed train``)."""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import LibraryError
from ..progress import sub_progress
from .augment import change_speed, mirror_clips, mirror_labels, mirror_map, mirror_pose_features
from .bundle import EmbeddingModel
from .corpus import Take, load_corpus, load_retargeted, session_of, split_takes
from .decode import allowed_transitions
from .evaluate import choose_boundary_smooth
from .frames import ROOT_MIRRORED, ROOT_SWAPPED, ROOT_VELOCITIES, skeleton_signature
from .model import (HeadConfig, Sequence, TrainConfig, state_arrays,
                    train_autoencoder, train_temporal_head)

log = logging.getLogger(__name__)
STD_FLOOR = 1e-3
SPEEDS = (0.8, 1.25)


def normalisation(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = frames.mean(axis=0).astype(np.float32)
    std = np.maximum(frames.std(axis=0), STD_FLOOR).astype(np.float32)
    return mean, std


def take_sequences(model: EmbeddingModel, take: Take, terminals: list[str],
                   augment: bool = True, speeds: tuple[float, ...] = SPEEDS,
                   mirror: bool = True) -> list[Sequence]:
    """The take as head input, original first, then its mirrored copy (``mirror``) and
    the speed-changed copies of both (``speeds``; none with ``augment`` False)."""
    feats = model.head_input(take.features, take.root)
    out = [Sequence(feats, take.labels, take.clips)]
    if not augment:
        return out
    twins = mirror_map(take.motion.skeleton) if mirror else None
    bases = [(feats, take.labels, take.clips)]
    if twins is not None:
        root = None
        if take.root is not None:
            root = take.root.copy()
            root[:, list(ROOT_MIRRORED)] *= -1
            for a, b in ROOT_SWAPPED:
                root[:, [a, b]] = root[:, [b, a]]
        mf = model.head_input(mirror_pose_features(take.features, *twins), root)
        bases.append((mf, mirror_labels(take.labels, terminals), mirror_clips(take.clips)))
        out.append(Sequence(*bases[-1]))
    width = model.root_size
    velocity = [feats.shape[1] - width + c for c in ROOT_VELOCITIES if c < width]
    for f, lab, clips in bases:
        for speed in speeds:
            sped, sped_labels, sped_clips = change_speed(f, lab, clips, speed)
            sped[:, velocity] *= speed
            out.append(Sequence(sped, sped_labels, sped_clips))
    return out


MIN_LENGTH_SHARE = 0.5


def min_clip_frames(takes: list[Take], terminals: list[str], floor: int = 4,
                    share: float = MIN_LENGTH_SHARE) -> np.ndarray:
    """The decoder's minimum clip length per terminal: ``share`` of the shortest labelled
    clip of that terminal (frames), at least ``floor``; ``floor`` for terminals without
    clips. Not the shortest itself: with few clips per terminal it is far too long for
    other captures (shoot learnt from s_009 alone: 51 frames), and the strict minimum cut
    the held-out frame accuracy of s_006 + s_007 from 0.53 to 0.41 (docs/embedding.md)."""
    out = np.full(len(terminals), floor, dtype=np.int64)
    for k, name in enumerate(terminals):
        lengths = [b - a + 1 for t in takes for a, b, c in t.clips if c == name]
        if lengths:
            out[k] = max(floor, int(share * min(lengths)))
    return out


VALIDATION_SHARE = 1 / 6
MAX_SESSION_SHARE = 0.4


def validation_groups(takes: list[Take], share: float = VALIDATION_SHARE,
                      seed: int = 0) -> set[str]:
    """The heads' early-stopping takes: one whole take (all players together) of every
    capture session that has two or more labelled takes, the one whose labelled frames are
    closest to ``share`` of the session's (and at most ``MAX_SESSION_SHARE`` of them), so
    the validation accuracy follows every session the head learns from (one held-back
    session stopped training after 1-2 epochs when it was a drill session).
    A take is kept in training when it holds the last training frames of one of its
    terminals."""
    rng = np.random.default_rng(seed)
    frames: dict[str, int] = {}
    terms: dict[str, set[int]] = {}
    sessions: dict[str, list[str]] = {}
    for t in takes:
        n = int((t.labels >= 0).sum())
        if not n:
            continue
        frames[t.group] = frames.get(t.group, 0) + n
        terms.setdefault(t.group, set()).update(np.unique(t.labels[t.labels >= 0]).tolist())
        if t.group not in sessions.setdefault(session_of(t), []):
            sessions[session_of(t)].append(t.group)
    kept = set(frames)                  # take groups still in training
    chosen: set[str] = set()

    def last_examples(group: str) -> bool:
        others = set().union(*(terms[g] for g in kept if g != group))
        return not terms[group] <= others
    for name in sorted(sessions):
        groups = sorted(sessions[name])
        total = sum(frames[g] for g in groups)
        fits = [g for g in groups if frames[g] <= MAX_SESSION_SHARE * total
                and not last_examples(g)]
        if len(groups) < 2 or not fits:
            continue
        rng.shuffle(fits)
        pick = min(fits, key=lambda g: abs(frames[g] - share * total))
        chosen.add(pick)
        kept.discard(pick)
    return chosen


def train_model(takes: list[Take], terminals: list[str], cfg: TrainConfig,
                head_cfg: HeadConfig | None = None, grammar: str = "basketball",
                augment: bool = True, root_inputs: bool = True,
                autoencoder: EmbeddingModel | None = None) -> EmbeddingModel:
    """Autoencoder on every frame of ``takes`` (labels unused; or ``autoencoder``'s, trained
    before on the same takes), then the temporal head on the labelled takes (``fit_head``:
    early-stopped on one take of every session, then refitted on all)."""
    started = time.perf_counter()
    head_cfg = head_cfg or HeadConfig(seed=cfg.seed, threads=cfg.threads, cancel=cfg.cancel)
    labelled = [t for t in takes if (t.labels >= 0).any()]
    if not labelled or not terminals:
        raise LibraryError(
            "none of the takes has labelled frames: the segmentation and classification "
            "heads learn from labelled clips", where=", ".join(t.name for t in takes[:3]),
            hint="add the SNU .lab annotations (annotation/ beside motion/) or give a source "
                 "with labels together with the unlabelled ones (same skeleton)")
    if autoencoder is not None:
        model = replace(autoencoder, arrays={k: v for k, v in autoencoder.arrays.items()
                                             if k.startswith("ae.")},
                        root_inputs=root_inputs, info=dict(autoencoder.info))
    else:
        model = train_autoencoder_model(takes, terminals, cfg, grammar, root_inputs)
    val_groups = validation_groups(labelled, seed=cfg.seed)
    fit = [t for t in labelled if t.group not in val_groups]
    val = [t for t in labelled if t.group in val_groups]
    head_cfg.progress = sub_progress(cfg.progress, 0.7, 0.3)
    model, head_info = fit_head(model, fit, val, terminals, head_cfg, augment,
                                unlabelled=takes if head_cfg.self_training else ())
    model.info.update({"labelled_frames": int(sum((t.labels >= 0).sum() for t in labelled)),
                       "validation_takes": sorted(val_groups), "head": head_info,
                       "boundary_smooth": model.boundary_smooth,
                       "augment": augment, "balance": head_cfg.balance,
                       "head_config": head_settings(head_cfg),
                       "seconds": round(time.perf_counter() - started, 1)})
    return model


def head_settings(cfg: HeadConfig) -> dict:
    """The head's training settings as plain values (recorded in the model's info)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.__dict__.items()
            if isinstance(v, (int, float, bool, str, tuple))}


def fit_head(model: EmbeddingModel, fit: list[Take], val: list[Take], terminals: list[str],
             cfg: HeadConfig, augment: bool = True, unlabelled: list[Take] | tuple = (),
             ) -> tuple[EmbeddingModel, dict]:
    """``model`` (its autoencoder) with a temporal head trained on the labelled takes ``fit``
    (with their mirrored and speed-changed copies), early-stopped on ``val`` and refitted
    on both for the best epoch count; its decoding settings (minimum clip lengths, boundary
    smoothing) from the same takes. With ``cfg.self_training`` rounds, the head then labels
    the unlabelled frames of ``unlabelled`` (grammar decoding; clips of confidence at least
    ``cfg.pseudo_confidence``) and a fresh head is trained with those pseudo-labels beside
    the real ones (``cfg.pseudo_share`` of the crops)."""
    speeds = SPEEDS if cfg.speed_changes else ()
    versions = [take_sequences(model, t, terminals, augment, speeds, cfg.mirror) for t in fit]
    val_seqs = [take_sequences(model, t, terminals, False)[0] for t in val]
    refit = [take_sequences(model, t, terminals, augment, speeds, cfg.mirror) for t in val]
    head, info = train_temporal_head(versions, val_seqs, len(terminals), cfg, refit=refit)
    model = with_head(model, head, cfg.dilations)
    model.min_frames = min_clip_frames(fit + val, terminals)
    rounds = []
    for _ in range(cfg.self_training if unlabelled else 0):
        pseudo = pseudo_labelled(model, unlabelled, cfg.pseudo_confidence, cfg.pseudo_share,
                                 sum(int((s.labels >= 0).sum()) for v in versions + refit
                                     for s in v))
        if not pseudo:
            break
        head, info_round = train_temporal_head(versions + pseudo, val_seqs, len(terminals),
                                               cfg, refit=refit)
        info_round["pseudo_frames"] = int(sum((s.labels >= 0).sum() for v in pseudo
                                              for s in v))
        rounds.append(info_round)
        model = with_head(model, head, cfg.dilations)
    if rounds:
        info["self_training"] = rounds
    model.boundary_smooth = choose_boundary_smooth(model, val)
    info["boundary_smooth"] = model.boundary_smooth
    return model, info


def with_head(model: EmbeddingModel, head, dilations) -> EmbeddingModel:
    """A copy of ``model`` holding its autoencoder and ``head``'s weights."""
    arrays = {k: v for k, v in model.arrays.items() if k.startswith("ae.")}
    arrays.update(state_arrays(head, "head"))
    return replace(model, arrays=arrays, dilations=list(dilations))


def pseudo_labelled(model: EmbeddingModel, takes: list[Take], confidence: float, share: float,
                    real_frames: int, trim: int = 3) -> list[list[Sequence]]:
    """The unlabelled frames of ``takes`` labelled by ``model`` (grammar decoding): clips of
    at least ``confidence``, less ``trim`` frames at each end, lying wholly in unlabelled
    frames; one sequence per take whose crop weight makes all of them together ``share`` of
    the crops beside ``real_frames`` real labelled frames."""
    out: list[Sequence] = []
    index = {t: k for k, t in enumerate(model.terminals)}
    for t in takes:
        feats = model.head_input(t.features, t.root)
        boundary, probs = model.predict_features(feats)
        labels = np.full(len(t.labels), -1, dtype=np.int64)
        clips = []
        for c in model.decode(boundary, probs):
            a, b = c.start + trim, c.end - trim
            if c.confidence < confidence or b - a + 1 < 4 or (t.labels[a:b + 1] >= 0).any():
                continue
            labels[a:b + 1] = index[c.terminal]
            clips.append((a, b, c.terminal))
        if clips:
            out.append(Sequence(feats, labels, clips))
    total = sum(int((s.labels >= 0).sum()) for s in out)
    if not total:
        return []
    weight = share * real_frames / max((1 - share) * total, 1e-9)
    return [[replace(s, weight=weight)] for s in out]


def train_autoencoder_model(takes: list[Take], terminals: list[str], cfg: TrainConfig,
                            grammar: str = "basketball", root_inputs: bool = True,
                            ) -> EmbeddingModel:
    """A model with the autoencoder trained on every frame of ``takes`` and no head yet."""
    frames = np.concatenate([t.features for t in takes])
    mean, std = normalisation(frames)
    cfg_ae = replace(cfg, progress=sub_progress(cfg.progress, 0.0, 0.7))
    ae = train_autoencoder((frames - mean) / std, cfg_ae)
    skeleton = takes[0].motion.skeleton
    arrays = state_arrays(ae, "ae")
    k = len(terminals)
    return EmbeddingModel(skeleton_signature(skeleton), list(skeleton.names), list(terminals),
                          mean, std, arrays, [], transitions_for(grammar, terminals),
                          np.full(k, 4, dtype=np.int64),
                          {"frames": int(len(frames)), "epochs": cfg.epochs, "seed": cfg.seed,
                           "frame_stride": cfg.frame_stride, "grammar": grammar,
                           "takes": sorted(t.name for t in takes)},
                          root_inputs=root_inputs)


def transitions_for(grammar: str, terminals: list[str]) -> np.ndarray:
    from ..grammar import load_grammar
    return allowed_transitions(load_grammar(grammar), terminals)


def train_from_sources(sources: list[Path], cfg: TrainConfig, holdout: float = 0.0,
                       head_cfg: HeadConfig | None = None, augment: bool = True,
                       grammar: str = "basketball", retargeted: list[Path] | tuple = (),
                       ) -> tuple[EmbeddingModel, list[Take]]:
    """Read the sources, hold out ``holdout`` of the labelled takes (whole takes), train;
    the BVH files of the ``retargeted`` folders (other skeletons, e.g. CMU) are carried onto
    the sources' skeleton and join the autoencoder's unlabelled frames."""
    takes, terminals = load_corpus(sources, progress=sub_progress(cfg.progress, 0.0, 0.0),
                                   cancel=cfg.cancel)
    train, held = split_takes(takes, holdout, cfg.seed) if holdout > 0 else (takes, [])
    if retargeted:
        train = train + load_retargeted(list(retargeted), takes[0].motion.skeleton,
                                        cancel=cfg.cancel)
    model = train_model(train, terminals, cfg, head_cfg, grammar, augment)
    model.info["held_out"] = sorted({t.group for t in held})
    return model, held
