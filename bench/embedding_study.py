"""What limits the embedding's accuracy: features, window length, sessions (issue 16, part 2).

    .venv/bin/python bench/embedding_study.py [--ae-cache DIR] [--out bench/out]

One frame classifier (the thesis' classification head: a 128-unit tanh MLP on a window of
frames, no decoding) trained per cross-validation fold (whole sessions held out, the folds of
``embed crossval``) on different per-frame features, scored on the held-out labelled frames:
frame accuracy, accuracy over the terminals that have training frames, and accuracy with a
5-frame tolerance at clip boundaries. Features: raw pose (the 189 standardised rotation
values), raw pose with root motion and joint speeds, PCA of the pose (2, 6, 32 components),
the fold's autoencoder features (418) and its 2 codes, each with and without root motion;
windows of 1, 5, 15, 31 and 61 frames (5 frames sampled evenly across the window). A
within-session split (one take of every session held out, trained on the rest) gives the
same classifier's accuracy when the held-out capture shares sessions with training: the gap
to the session-held-out number is what crossing sessions costs. The fold autoencoders come
from ``--ae-cache`` (the cross-validation's cache; trained here when missing).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.embedding.bundle import load_model  # noqa: E402
from motion_grammar_addon.embedding.corpus import Take, load_corpus, session_of  # noqa: E402
from motion_grammar_addon.embedding.crossval import session_folds  # noqa: E402
from motion_grammar_addon.embedding.evaluate import tolerant_hits  # noqa: E402
from motion_grammar_addon.embedding.model import TrainConfig  # noqa: E402
from motion_grammar_addon.embedding.pca import PCA  # noqa: E402
from motion_grammar_addon.embedding.torch_support import import_torch  # noqa: E402
from motion_grammar_addon.embedding.train import (normalisation,  # noqa: E402
                                                  train_autoencoder_model, validation_groups)
from motion_grammar_addon.motion.fk import forward_kinematics  # noqa: E402

SHARED = REPO.parent / "shared" / "mocap"
SOURCES = [SHARED / "snu_basketball", SHARED / "snu_cmu69_retarget"]
log = logging.getLogger("study")


def sampled_window(x: np.ndarray, width: int, taps: int = 5) -> np.ndarray:
    """(F, taps * D): ``taps`` frames spread evenly over a ``width``-frame window."""
    if width <= 1:
        return x
    offsets = np.unique(np.rint(np.linspace(-(width // 2), width // 2, taps)).astype(int))
    idx = np.clip(np.arange(len(x))[:, None] + offsets[None], 0, len(x) - 1)
    return x[idx].reshape(len(x), -1)


def joint_speeds(take: Take) -> np.ndarray:
    """(F, J) speed of every joint relative to the root, leg lengths per second, and the
    root motion (forward/lateral/vertical speed, turn rate, height)."""
    world = forward_kinematics(take.motion)
    rel = world - world[:, :1]
    v = np.linalg.norm(np.diff(rel, axis=0, prepend=rel[:1]), axis=2) * take.motion.fps
    return (v / max(float(np.median(np.linalg.norm(rel, axis=2).max(axis=1))), 1e-6)
            ).astype(np.float32)


def fit_classifier(x: np.ndarray, y: np.ndarray, classes: int, seed: int = 0,
                   epochs: int = 12) -> callable:
    torch = import_torch(1)
    torch.manual_seed(seed)
    mu, sd = x.mean(0), x.std(0) + 1e-3
    xt = torch.from_numpy(((x - mu) / sd).astype(np.float32))
    yt = torch.from_numpy(y.astype(np.int64))
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 128), torch.nn.Tanh(),
                              torch.nn.Linear(128, classes))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for idx in torch.randperm(len(xt), generator=gen).split(256):
            opt.zero_grad()
            torch.nn.functional.cross_entropy(net(xt[idx]), yt[idx]).backward()
            opt.step()
    net.eval()

    def predict(z: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net(torch.from_numpy(((z - mu) / sd).astype(np.float32))).argmax(1).numpy()
    return predict


def score(train: list[Take], held: list[Take], feats: dict[str, np.ndarray], width: int,
          classes: int) -> dict[str, float]:
    x = np.concatenate([sampled_window(feats[t.name], width)[t.labels >= 0] for t in train])
    y = np.concatenate([t.labels[t.labels >= 0] for t in train])
    predict = fit_classifier(x, y, classes)
    seen = set(np.unique(y).tolist())
    right = seen_right = seen_n = tol = n = 0
    for t in held:
        pred = np.full(len(t.labels), -1)
        mask = t.labels >= 0
        pred[mask] = predict(sampled_window(feats[t.name], width)[mask])
        ok = pred[mask] == t.labels[mask]
        s = np.isin(t.labels[mask], list(seen))
        right += int(ok.sum())
        seen_right += int(ok[s].sum())
        seen_n += int(s.sum())
        tol += int(tolerant_hits(t.labels, pred).sum())
        n += int(mask.sum())
    return {"accuracy": right / max(n, 1), "accuracy_seen": seen_right / max(seen_n, 1),
            "accuracy_tolerant": tol / max(n, 1)}


def fold_autoencoder(takes: list[Take], terminals: list[str], held: list[str],
                     cache: Path | None, epochs: int, stride: int):
    if cache is not None:
        path = cache / f"ae_{'-'.join(held)}_e{epochs}_s{stride}_r0_c2.mgemb"
        if path.is_file():
            return load_model(path)
    train = [t for t in takes if session_of(t) not in held]
    return train_autoencoder_model(train, terminals, TrainConfig(epochs=epochs,
                                                                 frame_stride=stride))


def _fold_features(model, pca, labelled, speeds) -> dict[str, dict[str, np.ndarray]]:
    """Per feature set, per labelled take: the frames a fold's heads are scored on."""
    feats: dict[str, dict[str, np.ndarray]] = {}
    for t in labelled:
        z = model.standardise(t.features)
        ae = model.features(t.features)
        p = pca.transform(z).astype(np.float32)
        root = t.root
        feats.setdefault("raw pose", {})[t.name] = z
        feats.setdefault("raw pose + root", {})[t.name] = np.hstack([z, root])
        feats.setdefault("raw pose + root + joint speeds", {})[t.name] = np.hstack(
            [z, root, speeds[t.name]])
        for c in (2, 6, 32):
            feats.setdefault(f"PCA {c} + root", {})[t.name] = np.hstack([p[:, :c], root])
        feats.setdefault("AE features (418)", {})[t.name] = ae
        feats.setdefault("AE features + root", {})[t.name] = np.hstack([ae, root])
        feats.setdefault("AE 2 codes + root", {})[t.name] = np.hstack([ae[:, -2:], root])
    return feats


def _summary(results: dict[str, dict]) -> dict[str, dict]:
    """Mean, standard deviation and per-fold values of every score of every row."""
    return {name: {m: {"mean": round(float(np.mean([f[m] for f in r["folds"]])), 4),
                       "std": round(float(np.std([f[m] for f in r["folds"]])), 4),
                       "folds": [round(f[m], 4) for f in r["folds"]]}
                   for m in r["folds"][0]}
            for name, r in results.items()}


def main() -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    ap = argparse.ArgumentParser()
    ap.add_argument("--ae-cache", type=Path, default=REPO / "bench" / "out" /
                    "fold_autoencoders")
    ap.add_argument("--ae-epochs", type=int, default=2)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    ap.add_argument("--widths", default="1,5,15,31,61")
    args = ap.parse_args()
    t0 = time.perf_counter()
    takes, terminals = load_corpus(SOURCES)
    k = len(terminals)
    labelled = [t for t in takes if (t.labels >= 0).any()]
    speeds = {t.name: joint_speeds(t) for t in labelled}
    folds = session_folds(takes, 4)
    widths = [int(w) for w in args.widths.split(",")]
    results: dict[str, dict] = {}

    def add(name: str, fold: int, width: int, row: dict) -> None:
        results.setdefault(f"{name} w{width}", {}).setdefault("folds", []).append(row)
        log.info("fold %d %-30s w%-3d %s", fold, name, width,
                 {a: round(b, 3) for a, b in row.items()})

    for i, held_sessions in enumerate(folds):
        train = [t for t in labelled if session_of(t) not in held_sessions]
        held = [t for t in labelled if session_of(t) in held_sessions]
        model = fold_autoencoder(takes, terminals, held_sessions, args.ae_cache,
                                 args.ae_epochs, args.stride)
        all_train = [t for t in takes if session_of(t) not in held_sessions]
        x_std = model.standardise(np.concatenate([t.features for t in all_train]))
        pca = PCA.fit(x_std, 32)
        feats = _fold_features(model, pca, labelled, speeds)
        for name, f in feats.items():
            for w in ([5] if name not in ("raw pose + root", "AE features + root")
                      else widths):
                add(name, i + 1, w, score(train, held, f, w, k))
    # within sessions: one take of every session held out (the validation split)
    groups = validation_groups(labelled)
    train = [t for t in labelled if t.group not in groups]
    held = [t for t in labelled if t.group in groups]
    model = fold_autoencoder(takes, terminals, folds[0], args.ae_cache, args.ae_epochs,
                             args.stride)
    for name, f in (("raw pose + root", {t.name: np.hstack([model.standardise(t.features),
                                                            t.root]) for t in labelled}),
                    ("AE features + root", {t.name: np.hstack([model.features(t.features),
                                                               t.root]) for t in labelled})):
        row = score(train, held, f, 5, k)
        results[f"within sessions: {name} w5"] = {"folds": [row]}
        log.info("within sessions %-30s %s", name, row)
    summary = _summary(results)
    print(f"{'features, window':<48} {'accuracy':>16} {'seen terminals':>16} "
          f"{'±5 frames':>16}")
    for name, row in summary.items():
        print(f"{name:<48} " + " ".join(f"{row[m]['mean']:7.3f} ± {row[m]['std']:.3f}"
                                        for m in ("accuracy", "accuracy_seen",
                                                  "accuracy_tolerant")))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "embedding_study.json").write_text(json.dumps(
        {"folds": folds, "rows": summary, "seconds": round(time.perf_counter() - t0, 1),
         "within_session_held_out_takes": sorted(groups)}, indent=1))
    print(f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
