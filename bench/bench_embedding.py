"""Motion embedding evaluation (issue: thesis table 4.1, held-out heads, figure 4.5).

Holds out ~15% of the labelled SNU takes (whole takes, all players), trains the stacked
autoencoder and heads on the rest, prints the reconstruction table (autoencoder with 2 codes
against PCA 2/6/7/10) and the head scores against the two baselines, saves the figure 4.5
scatter, and with --save writes the model (the shipped one is made this way).

    .venv/bin/python bench/bench_embedding.py [--epochs 10] [--save PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.embedding.corpus import load_corpus, split_takes  # noqa: E402
from motion_grammar_addon.embedding.evaluate import evaluate_model  # noqa: E402
from motion_grammar_addon.embedding.model import TrainConfig  # noqa: E402
from motion_grammar_addon.embedding.pca import PCA  # noqa: E402
from motion_grammar_addon.embedding.train import train_model  # noqa: E402

SHARED = REPO.parent / "shared" / "mocap"


def figure_4_5(model, train, held, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    frames = np.concatenate([t.features for t in train + held])
    labels = np.concatenate([t.labels for t in train + held])
    x = model.standardise(frames)
    pca = PCA.fit(model.standardise(np.concatenate([t.features for t in train])), 2)
    codes = {"PCA (2 components)": pca.transform(x), "stacked autoencoder (2 codes)":
             model.encode(frames)}
    fig, axes = plt.subplots(2, 1, figsize=(6, 9))
    style = {"catch": ("g", "x"), "shoot": ("r", "+"), "pass": ("b", "o")}
    for ax, (title, z) in zip(axes, codes.items()):
        for name, (colour, marker) in style.items():
            if name in model.terminals:
                sel = labels == model.terminals.index(name)
                if marker == "o":
                    ax.scatter(z[sel, 0], z[sel, 1], s=10, marker=marker, label=name,
                               facecolors="none", edgecolors=colour)
                else:
                    ax.scatter(z[sel, 0], z[sel, 1], s=10, c=colour, marker=marker, label=name)
        ax.set_title(title)
        ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", type=Path)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    args = ap.parse_args()
    sources = [SHARED / "snu_basketball", SHARED / "snu_cmu69_retarget"]
    t0 = time.perf_counter()
    takes, terminals = load_corpus(sources)
    train, held = split_takes(takes, 0.15, args.seed)
    t1 = time.perf_counter()
    cfg = TrainConfig(epochs=args.epochs, seed=args.seed)
    model = train_model(train, terminals, cfg)
    model.info["held_out"] = sorted({t.group for t in held})
    t2 = time.perf_counter()
    report = evaluate_model(model, train, held, cfg)
    t3 = time.perf_counter()
    frames = sum(len(t.features) for t in train)
    print(f"corpus: {len(takes)} takes, {frames} training frames, held out "
          f"{len(report['held_out_takes'])} takes ({sum(len(t.features) for t in held)} frames)")
    print(f"read {t1 - t0:.1f} s, train {t2 - t1:.1f} s ({args.epochs} epochs per stage, "
          f"1 thread), evaluate {t3 - t2:.1f} s")
    print("\nreconstruction MSE on held-out frames (standardised, per value)")
    for name, value in report["reconstruction_mse"].items():
        print(f"  {name:<28} {value:.4f}")
    print("\nheld-out heads        frame acc  boundary F1  clip P   clip R")
    for key in ("autoencoder_heads", "pca_heads", "velocity_segmenter"):
        r = report[key]
        print(f"  {key:<20} {r['frame_accuracy']:9.3f} {r['boundary_f1']:12.3f} "
              f"{r['clip_precision']:7.3f} {r['clip_recall']:7.3f}")
    figure_4_5(model, train, held, args.out / "embedding_codes.png")
    (args.out / "embedding_report.json").write_text(json.dumps(report, indent=2))
    if args.save:
        model.save(args.save)
        print(f"saved {args.save}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
