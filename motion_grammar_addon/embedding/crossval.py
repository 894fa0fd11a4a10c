"""Cross-validation over capture sessions, with the baselines in the same run.

Every labelled capture session is held out once (folds of whole sessions, all takes and
players of a session together, balanced by labelled frames). Per fold, on the training
sessions only: the stacked autoencoder (every frame, labels unused), the thesis heads
(5-frame window MLPs) on its features, the same heads on PCA features of the same size, the
velocity-minimum segmenter, and the temporal head with grammar-constrained decoding plus its
ablations. The held-out sessions are never seen by any of them, the autoencoder included.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..motion.fk import forward_kinematics
from ..progress import Progress, ProgressFn
from .bundle import EmbeddingModel
from .corpus import Take, session_of
from .segments import velocity_boundaries
from .evaluate import (SCORES, HeadScores, choose_boundary_smooth, decoded_proposal,
                       reconstruction_table, score_heads, score_proposals)
from .frames import WINDOW, stack_windows
from .model import (HeadConfig, Sequence, TrainConfig, head_config, train_heads,
                    train_temporal_head)
from .pca import PCA
from .torch_support import import_torch
from .train import (fit_head, with_head, min_clip_frames, train_autoencoder_model,
                    validation_groups)

log = logging.getLogger(__name__)
METRICS = SCORES
ALL_METHODS = ("thesis_ae", "thesis_pca", "velocity", "temporal_grammar", "temporal_no_grammar",
               "temporal_frame_viterbi", "temporal_gru", "temporal_no_root", "temporal_no_augment",
               "temporal_no_balance", "temporal_pca", "tcn_plain", "tcn_mirror",
               "tcn_mirror_speed", "temporal_self_training", "temporal_labelled_25",
               "temporal_labelled_50")
DEFAULT_METHODS = ("thesis_ae", "thesis_pca", "velocity", "temporal_grammar",
                   "temporal_no_grammar", "temporal_frame_viterbi", "temporal_gru",
                   "temporal_no_root", "temporal_no_augment", "temporal_pca")


def session_folds(takes: list[Take], k: int) -> list[list[str]]:
    """Labelled sessions in ``k`` folds of about equal labelled frames (largest first)."""
    counts: dict[str, int] = {}
    for t in takes:
        n = int((t.labels >= 0).sum())
        if n:
            counts[session_of(t)] = counts.get(session_of(t), 0) + n
    k = max(1, min(k, len(counts)))
    folds: list[list[str]] = [[] for _ in range(k)]
    load = [0] * k
    for name in sorted(counts, key=lambda s: (-counts[s], s)):
        i = int(np.argmin(load))
        folds[i].append(name)
        load[i] += counts[name]
    return [sorted(f) for f in folds]


@dataclass
class CVConfig:
    folds: int = 4
    ae: TrainConfig = field(default_factory=TrainConfig)
    head: HeadConfig = field(default_factory=HeadConfig)
    methods: tuple[str, ...] = DEFAULT_METHODS
    grammar: str = "basketball"
    progress: ProgressFn | None = None
    cache: Path | None = None       # fold autoencoders saved here, reused by identical runs
    # unlabelled takes of other sources (the CMU takes retargeted onto the corpus skeleton,
    # ``corpus.load_retargeted``) added to every fold's autoencoder training, labels unused
    unlabelled: list[Take] = field(default_factory=list)
    unlabelled_tag: str = ""        # names them in the cache file names


def _thesis_heads(x_train: list[np.ndarray], train: list[Take], classes: int,
                  cfg: TrainConfig):
    seg, cls = train_heads(np.concatenate(x_train), np.concatenate([t.labels for t in train]),
                           np.concatenate([t.phase for t in train]), classes, head_config(cfg))
    torch = import_torch(cfg.threads)

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with torch.no_grad():
            t = torch.from_numpy(x)
            return torch.sigmoid(seg(t))[:, 0].numpy(), torch.softmax(cls(t), 1).numpy()
    return predict


def label_coverage(train: list[Take], held: list[Take]) -> float:
    """Share of the held-out labelled frames whose terminal has training frames: no method
    can label the rest (some terminals were captured in one session only)."""
    seen = {int(k) for t in train for k in np.unique(t.labels[t.labels >= 0])}
    held_labels = np.concatenate([t.labels[t.labels >= 0] for t in held])
    return float(np.isin(held_labels, list(seen)).mean()) if len(held_labels) else 1.0


def _fold_autoencoder(train: list[Take], terminals: list[str], held: list[str],
                      cfg: CVConfig) -> EmbeddingModel:
    """The fold's autoencoder, from ``cfg.cache`` when an identical run saved it."""
    from .bundle import load_model
    path = None
    if cfg.cache is not None:
        a = cfg.ae
        extra = f"_u{cfg.unlabelled_tag}" if cfg.unlabelled else ""
        path = Path(cfg.cache) / (f"ae_{'-'.join(held)}_e{a.epochs}_s{a.frame_stride}_"
                                  f"r{a.seed}_c{a.code_size}{extra}.mgemb")
        if path.is_file():
            return load_model(path)
    base = train_autoencoder_model(list(train) + list(cfg.unlabelled), terminals, cfg.ae,
                                   cfg.grammar)
    if path is not None:
        base.save(path)
    return base


class _Fold:
    """One fold's data and trained autoencoder, shared by every method scored on it."""

    def __init__(self, takes: list[Take], terminals: list[str], held_sessions: list[str],
                 cfg: CVConfig) -> None:
        self.terminals, self.cfg, self.sessions = terminals, cfg, held_sessions
        self.held = [t for t in takes if session_of(t) in held_sessions
                     and (t.labels >= 0).any()]
        self.train = [t for t in takes if session_of(t) not in held_sessions]
        self.labelled = [t for t in self.train if (t.labels >= 0).any()]
        self.seen = {int(k) for t in self.labelled for k in np.unique(t.labels[t.labels >= 0])}
        self.timings: dict[str, float] = {}
        t0 = time.perf_counter()
        self.base = _fold_autoencoder(self.train, terminals, held_sessions, cfg)
        self.timings["autoencoder"] = time.perf_counter() - t0
        log.info("fold %s: autoencoder trained in %.0f s", held_sessions,
                 self.timings["autoencoder"])
        self.base.min_frames = min_clip_frames(self.labelled, terminals)
        self.feats = {t.name: self.base.features(t.features) for t in self.train + self.held}
        x_std = self.base.standardise(np.concatenate([t.features for t in self.train]))
        self.pca = PCA.fit(x_std, min(next(iter(self.feats.values())).shape[1],
                                      x_std.shape[1]))
        val_groups = validation_groups(self.labelled, seed=cfg.ae.seed)
        self.fit = [t for t in self.labelled if t.group not in val_groups]
        self.val = [t for t in self.labelled if t.group in val_groups]

    def pca_feats(self, t: Take) -> np.ndarray:
        return self.pca.transform(self.base.standardise(t.features)).astype(np.float32)

    def thesis_rows(self, methods: set[str]) -> dict[str, HeadScores]:
        """The thesis heads on autoencoder and PCA features, the velocity segmenter."""
        k, rows = len(self.terminals), {}
        if methods & {"thesis_ae", "velocity"}:
            t0 = time.perf_counter()
            predict = _thesis_heads([stack_windows(self.feats[t.name], WINDOW)
                                     for t in self.labelled], self.labelled, k, self.cfg.ae)
            self.timings["thesis_heads"] = time.perf_counter() - t0
            log.info("fold %s: thesis heads trained in %.0f s", self.sessions,
                     self.timings["thesis_heads"])

            def ae_heads(t: Take):
                return predict(stack_windows(self.feats[t.name], WINDOW))
            self.thesis_predict = ae_heads
            rows["thesis_ae"] = score_heads(self.held, ae_heads, self.terminals, seen=self.seen)
            if "velocity" in methods:
                def velocity(t: Take, _seg):
                    return velocity_boundaries(forward_kinematics(t.motion))
                rows["velocity"] = score_heads(self.held, ae_heads, self.terminals,
                                               boundaries_of=velocity, seen=self.seen)
        if "thesis_pca" in methods:
            predict_pca = _thesis_heads([stack_windows(self.pca_feats(t), WINDOW)
                                         for t in self.labelled], self.labelled, k,
                                        self.cfg.ae)
            rows["thesis_pca"] = score_heads(
                self.held, lambda t: predict_pca(stack_windows(self.pca_feats(t), WINDOW)),
                self.terminals, seen=self.seen)
        return rows

    def labelled_share(self, share: float) -> tuple[list[Take], list[Take]]:
        """Whole takes (all players) of the fit and validation takes holding about ``share``
        of their labelled frames, drawn at random (the learning curve)."""
        rng = np.random.default_rng(self.cfg.ae.seed)
        out = []
        for takes in (self.fit, self.val):
            groups = sorted({t.group for t in takes})
            rng.shuffle(groups)
            frames = {g: sum(int((t.labels >= 0).sum()) for t in takes if t.group == g)
                      for g in groups}
            total, chosen, have = sum(frames.values()), set(), 0
            for g in groups:
                if have >= share * total:
                    break
                chosen.add(g)
                have += frames[g]
            out.append([t for t in takes if t.group in chosen])
        return out[0], out[1]

    def temporal(self, name: str, augment: bool = True, balance: bool = True,
                 pca_input: bool = False, root: bool = True, share: float = 1.0, **head):
        """A temporal head trained on this fold: (model, its input per take, info);
        ``head``: ``HeadConfig`` settings that differ from the run's; ``share``: of the
        labelled takes (whole takes at random; the learning curve)."""
        hcfg = replace(self.cfg.head, balance=balance, progress=None, **head)
        model = replace(self.base, root_inputs=root)
        fit, val = self.labelled_share(share) if share < 1 else (self.fit, self.val)
        t0 = time.perf_counter()
        if pca_input:
            def feat_of(t: Take) -> np.ndarray:
                return np.concatenate([self.pca_feats(t), t.root], axis=1)
            versions = [[Sequence(feat_of(t), t.labels, t.clips)] for t in self.fit]
            refit = [[Sequence(feat_of(t), t.labels, t.clips)] for t in self.val]
            val_seqs = [Sequence(feat_of(t), t.labels, t.clips) for t in self.val]
            head, info = train_temporal_head(versions, val_seqs, len(self.terminals), hcfg,
                                             refit=refit)
            trained = with_head(model, head, hcfg.dilations)
        else:
            def feat_of(t: Take) -> np.ndarray:
                return model.head_input(t.features, t.root)
            trained, info = fit_head(model, fit, val, self.terminals, hcfg, augment,
                                     unlabelled=self.train if hcfg.self_training else ())
            info["labelled_frames"] = int(sum((t.labels >= 0).sum() for t in fit + val))
        self.timings[name] = time.perf_counter() - t0
        log.info("fold %s: %s trained in %.0f s (%s)", self.sessions, name,
                 self.timings[name], info)
        return trained, feat_of, info

    def score(self, model: EmbeddingModel, feat_of, grammar: bool = True,
              frames: bool = False, ensemble: bool = False,
              min_frames: np.ndarray | None = None) -> HeadScores:
        """``ensemble``: the temporal head's terminal probabilities averaged with the thesis
        classification head's (boundaries from the temporal head)."""
        def propose(t: Take):
            boundary, probs = model.predict_features(feat_of(t))
            if ensemble:
                probs = 0.5 * (probs + self.thesis_predict(t)[1])
            clips = model.decode(boundary, probs, grammar=grammar, frames=frames,
                                 min_frames=min_frames)
            return decoded_proposal(clips, len(t.labels), self.terminals)
        return score_proposals(self.held, propose, self.terminals, seen=self.seen)


# (method, the head's training settings that differ from the run's, decoding settings);
# tcn_plain -> tcn_mirror -> tcn_mirror_speed -> temporal_no_grammar -> temporal_grammar is
# the ablation ladder of docs/embedding.md (each adds one part to the one before)
TEMPORAL_ABLATIONS = (("temporal_gru", {"recurrent": True}, {}),
                      ("temporal_no_root", {"root": False}, {}),
                      ("temporal_no_augment", {"augment": False}, {}),
                      ("temporal_no_balance", {"balance": False}, {}),
                      ("temporal_pca", {"pca_input": True}, {}),
                      ("temporal_self_training", {"self_training": 1}, {}),
                      ("tcn_plain", {"augment": False, "balance": False}, {"grammar": False}),
                      ("tcn_mirror", {"balance": False, "speed_changes": False},
                       {"grammar": False}),
                      ("tcn_mirror_speed", {"balance": False}, {"grammar": False}),
                      ("temporal_labelled_25", {"share": 0.25}, {}),
                      ("temporal_labelled_50", {"share": 0.5}, {}))


def run_fold(takes: list[Take], terminals: list[str], held_sessions: list[str],
             cfg: CVConfig) -> dict:
    """Every method of ``cfg.methods`` trained without ``held_sessions``, scored on them."""
    fold = _Fold(takes, terminals, held_sessions, cfg)
    out: dict = {"held_out_sessions": held_sessions, "timings": fold.timings,
                 "coverage": label_coverage(fold.labelled, fold.held),
                 "reconstruction_mse": reconstruction_table(
                     fold.base, fold.train + list(cfg.unlabelled), fold.held)}
    methods = set(cfg.methods)
    scores = fold.thesis_rows(methods)
    if methods & {"temporal_grammar", "temporal_no_grammar", "temporal_frame_viterbi"}:
        model, feat_of, out["temporal_head"] = fold.temporal("temporal")
        scores["temporal_grammar"] = fold.score(model, feat_of)
        scores["temporal_no_grammar"] = fold.score(model, feat_of, grammar=False)
        scores["temporal_frame_viterbi"] = fold.score(model, feat_of, frames=True)
        scores["temporal_transitions_only"] = fold.score(
            model, feat_of, min_frames=np.ones(len(terminals), dtype=np.int64))
        if cfg.cache is not None:
            model.save(Path(cfg.cache).parent / f"temporal_{'-'.join(held_sessions)}.mgemb")
        if "thesis_ae" in methods:
            scores["temporal_ensemble"] = fold.score(model, feat_of, ensemble=True)
    for name, kwargs, decoding in TEMPORAL_ABLATIONS:
        if name in methods:
            model, feat_of, out[name] = fold.temporal(name, **kwargs)
            scores[name] = fold.score(model, feat_of, **decoding)
            if cfg.cache is not None:
                model.save(Path(cfg.cache).parent /
                           f"{name}_{'-'.join(held_sessions)}.mgemb")
    out["scores"] = scores
    return out


def cross_validate(takes: list[Take], terminals: list[str], cfg: CVConfig) -> dict:
    """All folds; per method the mean and spread (standard deviation) of each metric over
    folds, per-terminal recall and the confusion matrix summed over folds."""
    folds = session_folds(takes, cfg.folds)
    results = []
    for i, held in enumerate(folds):
        if cfg.progress:
            cfg.progress(Progress(f"fold {i + 1}/{len(folds)}: holding out {', '.join(held)}",
                                  i / len(folds), "cross-validation"))
        results.append(run_fold(takes, terminals, held, cfg))
        for name, score in results[-1]["scores"].items():
            log.info("fold %d %-22s %s", i + 1, name, score.row())
    summary: dict = {"folds": folds, "methods": {}, "reconstruction_mse": {}}
    for name in results[0]["scores"]:
        per = [r["scores"][name] for r in results]
        row = {}
        for m in METRICS:
            values = [getattr(s, m) for s in per]
            row[m] = {"mean": round(float(np.mean(values)), 4),
                      "std": round(float(np.std(values)), 4),
                      "folds": [round(v, 4) for v in values]}
        confusion = sum(s.confusion for s in per)
        rows = confusion.sum(axis=1)
        row["per_terminal_recall"] = {terminals[i]: round(float(confusion[i, i] / rows[i]), 4)
                                      for i in range(len(terminals)) if rows[i] > 0}
        row["confusion"] = confusion.tolist()
        row["per_fold_recall"] = [s.per_terminal_recall for s in per]
        summary["methods"][name] = row
    for key in results[0]["reconstruction_mse"]:
        values = [r["reconstruction_mse"][key] for r in results]
        summary["reconstruction_mse"][key] = {"mean": round(float(np.mean(values)), 4),
                                              "std": round(float(np.std(values)), 4)}
    summary["coverage"] = [round(r["coverage"], 4) for r in results]
    summary["timings"] = [{k: round(v, 1) for k, v in r["timings"].items()} for r in results]
    summary["temporal_head"] = [r.get("temporal_head") for r in results]
    summary["temporal_gru_head"] = [r.get("temporal_gru") for r in results]
    summary["heads"] = {name: [r.get(name) for r in results] for name, _, _ in
                        TEMPORAL_ABLATIONS if name in cfg.methods}
    summary["terminals"] = terminals
    return summary
