"""Train an embedding model from folders of capture (``embed train``)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..errors import LibraryError

from .bundle import EmbeddingModel
from .corpus import Take, load_corpus, split_takes
from .frames import WINDOW, skeleton_signature
from .model import Cancelled, TrainConfig, head_config, train_autoencoder, train_heads

log = logging.getLogger(__name__)
STD_FLOOR = 1e-3


def normalisation(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = frames.mean(axis=0).astype(np.float32)
    std = np.maximum(frames.std(axis=0), STD_FLOOR).astype(np.float32)
    return mean, std


def _window_data(model: EmbeddingModel, takes: list[Take]) -> tuple[np.ndarray, ...]:
    feats = [model.window_features(t.features) for t in takes]
    return (np.concatenate(feats), np.concatenate([t.labels for t in takes]),
            np.concatenate([t.phase for t in takes]))


def train_model(takes: list[Take], terminals: list[str], cfg: TrainConfig,
                head_takes: list[Take] | None = None) -> EmbeddingModel:
    """Autoencoder on every frame of ``takes`` (unlabelled use), heads on the labelled
    frames of ``head_takes`` (default: the same takes)."""
    started = time.perf_counter()
    labelled = [t for t in (head_takes or takes) if (t.labels >= 0).any()]
    if not labelled or not terminals:
        raise LibraryError(
            "none of the takes has labelled frames: the segmentation and classification "
            "heads learn from labelled clips", where=", ".join(t.name for t in takes[:3]),
            hint="add the SNU .lab annotations (annotation/ beside motion/) or give a source "
                 "with labels together with the unlabelled ones (same skeleton)")
    frames = np.concatenate([t.features for t in takes])
    mean, std = normalisation(frames)
    progress = cfg.progress

    def stage(share: tuple[float, float]):
        if progress is None:
            return None
        return lambda msg, f: progress(msg, share[0] + share[1] * f)

    cfg_ae = TrainConfig(**{**cfg.__dict__, "progress": stage((0.0, 0.8))})
    ae = train_autoencoder((frames - mean) / std, cfg_ae)
    skeleton = takes[0].motion.skeleton
    model = EmbeddingModel(skeleton_signature(skeleton), list(skeleton.names), list(terminals),
                           mean, std, ae, None, None)
    x, labels, phase = _window_data(model, head_takes or takes)
    cfg_heads = head_config(cfg, stage((0.8, 0.2)))
    model.segmenter, model.classifier = train_heads(x, labels, phase, len(terminals), cfg_heads)
    model.info = {"frames": int(len(frames)), "labelled_frames": int((labels >= 0).sum()),
                  "epochs": cfg.epochs, "seed": cfg.seed, "window": WINDOW,
                  "seconds": round(time.perf_counter() - started, 1),
                  "takes": sorted(t.name for t in takes)}
    return model


def train_from_sources(sources: list[Path], cfg: TrainConfig, holdout: float = 0.0,
                       ) -> tuple[EmbeddingModel, list[Take]]:
    """Read the sources, hold out ``holdout`` of the labelled takes (whole takes), train."""
    def reading(message: str, fraction: float) -> None:
        if cfg.cancelled():                    # reading the SNU set takes seconds
            raise Cancelled("reading takes")
        if cfg.progress:
            cfg.progress(message, 0.0)

    takes, terminals = load_corpus(sources, progress=reading)
    train, held = split_takes(takes, holdout, cfg.seed) if holdout > 0 else (takes, [])
    model = train_model(train, terminals, cfg)
    model.info["held_out"] = sorted({t.group for t in held})
    return model, held
