"""Motion embedding: cross-validation over capture sessions, the shipped model, speed ratios.

    .venv/bin/python bench/bench_embedding.py cv [--folds 4] [--ae-epochs 5] [--stride 2]
    .venv/bin/python bench/bench_embedding.py ship [--save PATH]
    .venv/bin/python bench/bench_embedding.py speed [--model PATH]
    .venv/bin/python bench/bench_embedding.py timing       # both speed goals in one run

``cv`` holds out every labelled capture session once (whole sessions; autoencoder and heads
trained without them) and prints mean and spread over folds of frame accuracy, boundary F1
(5 frames), clip precision and recall for the thesis heads on autoencoder features, the same
heads on PCA features, the velocity-minimum segmenter, the temporal head with grammar
decoding and its ablations; it saves per-terminal recall, confusion matrices
(``bench/out/embedding_confusion.png``) and the JSON report. ``ship`` trains the shipped
model on every session and writes it. ``speed`` times discovery on a 3,000-frame take
against reading that take (a ratio in one process: the machine is shared).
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

from motion_grammar_addon.embedding.corpus import load_corpus  # noqa: E402
from motion_grammar_addon.embedding.crossval import (  # noqa: E402
    DEFAULT_METHODS, METRICS, CVConfig, cross_validate)
from motion_grammar_addon.embedding.model import HeadConfig, TrainConfig  # noqa: E402
from motion_grammar_addon.progress import Progress  # noqa: E402

SHARED = REPO.parent / "shared" / "mocap"
SOURCES = [SHARED / "snu_basketball", SHARED / "snu_cmu69_retarget"]
# unlabelled takes of the 31-joint CMU skeleton, retargeted onto the SNU skeleton for the
# autoencoder (``--unlabelled cmu``)
CMU_SOURCES = [SHARED / "cmu_mb2", SHARED / "cmu16_30fps_cm"]


def unlabelled_takes(name: str, skeleton) -> list:
    """The extra unlabelled takes ``--unlabelled`` names ("" none, "cmu")."""
    if not name:
        return []
    if name != "cmu":
        raise SystemExit(f"unknown --unlabelled {name!r}; use cmu")
    from motion_grammar_addon.embedding.corpus import load_retargeted
    t0 = time.perf_counter()
    takes = load_retargeted(CMU_SOURCES, skeleton)
    logging.getLogger("bench").info("retargeted %d CMU takes (%d frames) onto the SNU "
                                    "skeleton in %.1f s", len(takes),
                                    sum(len(t.labels) for t in takes),
                                    time.perf_counter() - t0)
    return takes
LABELS = {"thesis_ae": "thesis heads, AE features", "thesis_pca": "thesis heads, PCA features",
          "velocity": "velocity-minimum segmenter", "temporal_grammar":
          "temporal head + grammar decoding (shipped)", "temporal_no_grammar":
          "TCN + mirroring + speed + balancing, no grammar", "temporal_frame_viterbi": "  frame-level grammar Viterbi",
          "temporal_ensemble": "  averaged with the thesis classifier",
          "temporal_transitions_only": "  grammar transitions, no minimum lengths",
          "temporal_gru": "  temporal head + bidirectional GRU",
          "temporal_no_root": "  - root motion input", "temporal_no_augment":
          "  - mirroring and speed changes", "temporal_no_balance": "  - class balancing",
          "temporal_pca": "  temporal head on PCA features",
          "tcn_plain": "dilated TCN alone (no augmentation, balancing, grammar)",
          "tcn_mirror": "TCN + mirroring", "tcn_mirror_speed": "TCN + mirroring + speed changes",
          "temporal_self_training": "  temporal head + grammar + self-training",
          "temporal_labelled_25": "  temporal head + grammar, 25 % of the labelled takes",
          "temporal_labelled_50": "  temporal head + grammar, 50 % of the labelled takes"}


SHIPPED_HEAD = ""          # the head settings of the shipped model (docs/embedding.md)
SHIPPED_UNLABELLED = ""    # extra unlabelled takes of the shipped model's autoencoder


def _print(report: Progress) -> None:
    logging.getLogger("bench").info("%s", report.message)


def confusion_figure(summary: dict, names: list[str], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    terminals = summary["terminals"]
    fig, axes = plt.subplots(1, len(names), figsize=(7 * len(names), 6.5))
    for ax, name in zip(np.atleast_1d(axes), names):
        c = np.array(summary["methods"][name]["confusion"], dtype=float)
        rows = np.maximum(c.sum(axis=1, keepdims=True), 1)
        ax.imshow(c / rows, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(len(terminals)), terminals, rotation=70, fontsize=8)
        ax.set_yticks(range(len(terminals)), terminals, fontsize=8)
        for i in range(len(terminals)):
            for j in range(len(terminals)):
                if c[i, j] > 0 and c[i, j] / rows[i, 0] >= 0.05:
                    ax.text(j, i, f"{c[i, j] / rows[i, 0]:.2f}", ha="center", va="center",
                            fontsize=6, color="white" if c[i, j] / rows[i, 0] > 0.5 else "k")
        ax.set_xlabel("predicted")
        ax.set_ylabel("labelled")
        acc = summary["methods"][name]["frame_accuracy"]["mean"]
        ax.set_title(f"{LABELS.get(name, name).strip(' -')}\n(held-out sessions, frame "
                     f"accuracy {acc:.3f})", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def table(summary: dict) -> str:
    lines = [f"{'method':<42} " + "  ".join(f"{m:>17}" for m in METRICS)]
    for name, row in summary["methods"].items():
        cells = "  ".join(f"{row[m]['mean']:8.3f} ± {row[m]['std']:.3f}  " for m in METRICS)
        lines.append(f"{LABELS.get(name, name):<42} {cells}")
    return "\n".join(lines)


def head_options(text: str, **base) -> HeadConfig:
    """``HeadConfig`` from ``key=value,...`` (e.g. ``label_smoothing=0.1,self_training=1``)."""
    import dataclasses
    fields = {f.name: f for f in dataclasses.fields(HeadConfig)}
    for item in filter(None, text.split(",")):
        key, _, value = item.partition("=")
        if key not in fields:
            raise SystemExit(f"unknown head option {key!r}; choose from {sorted(fields)}")
        default = getattr(HeadConfig(), key)
        base[key] = (tuple(int(v) for v in value.split("/")) if isinstance(default, tuple)
                     else value.lower() in ("1", "true", "yes") if isinstance(default, bool)
                     else type(default)(value))
    return HeadConfig(**base)


def run_cv(args) -> int:
    takes, terminals = load_corpus(SOURCES)
    cfg = CVConfig(folds=args.folds,
                   ae=TrainConfig(epochs=args.ae_epochs, frame_stride=args.stride,
                                  seed=args.seed),
                   head=head_options(args.head, epochs=args.head_epochs, seed=args.seed),
                   methods=tuple(args.methods.split(",")) if args.methods else DEFAULT_METHODS,
                   progress=_print, cache=args.out / "fold_autoencoders",
                   unlabelled=unlabelled_takes(args.unlabelled, takes[0].motion.skeleton),
                   unlabelled_tag=args.unlabelled)
    t0 = time.perf_counter()
    summary = cross_validate(takes, terminals, cfg)
    summary["seconds"] = round(time.perf_counter() - t0, 1)
    summary["config"] = {"folds": args.folds, "ae_epochs": args.ae_epochs,
                         "stride": args.stride, "head_epochs": args.head_epochs,
                         "seed": args.seed, "head": args.head, "load": os.getloadavg(),
                         "unlabelled": args.unlabelled,
                         "unlabelled_frames": sum(len(t.labels) for t in cfg.unlabelled)}
    print(f"folds (held-out sessions): {summary['folds']}")
    print(table(summary))
    print("\nreconstruction MSE on held-out sessions (mean ± spread over folds)")
    for key, v in summary["reconstruction_mse"].items():
        print(f"  {key:<24} {v['mean']:.4f} ± {v['std']:.4f}")
    best = summary["methods"].get("temporal_grammar", {}).get("per_terminal_recall", {})
    print("\nper-terminal frame recall (temporal head + grammar):", best)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "embedding_cv.json").write_text(json.dumps(summary, indent=1))
    shown = [m for m in ("thesis_ae", "thesis_pca", "temporal_grammar")
             if m in summary["methods"]]
    if shown:
        confusion_figure(summary, shown, args.out / "embedding_confusion.png")
    print(f"\n{summary['seconds']} s; report {args.out / 'embedding_cv.json'}")
    return 0


def report_rows(paths: list[Path], methods: str) -> list[tuple[str, dict]]:
    """(label, row) of the methods of ``cv`` reports; ``methods`` lists ``name`` or
    ``report/name`` (report: the report's folder name), in the order wanted."""
    found = {}
    for path in paths:
        for name, row in json.loads(Path(path).read_text())["methods"].items():
            found.setdefault(name, (path, row))
            found[f"{Path(path).parent.name}/{name}"] = (path, row)
    keys = methods.split(",") if methods else list(found)
    out = []
    for key in keys:
        if key not in found:
            raise SystemExit(f"no method {key!r} in {[str(p) for p in paths]}")
        path, row = found[key]
        name = key.rpartition("/")[2]
        label = LABELS.get(name, name).strip(" -+")
        if "/" in key:
            label += f" [{key.partition('/')[0]}]"
        out.append((label, row))
    return out


def run_table(args) -> int:
    """The methods of one or more ``cv`` reports (``embedding_cv.json``) as one markdown
    table: mean ± spread over folds, frame accuracy per fold in brackets."""
    rows = report_rows(args.reports, args.methods)
    print("| method | frame accuracy [per fold] | boundary F1 | clip precision | "
          "clip recall | accuracy, seen terminals |")
    print("|---|---|---|---|---|---|")
    for label, row in rows:
        folds = " ".join(f"{v:.3f}" for v in row["frame_accuracy"]["folds"])
        cells = [f"{row[m]['mean']:.3f} ± {row[m]['std']:.3f}" for m in METRICS[:5]]
        print(f"| {label} | {cells[0]} [{folds}] | {' | '.join(cells[1:])} |")
    if args.plot:
        ablation_figure(rows, args.plot)
    return 0


GOALS = {"frame_accuracy": 0.85, "clip_precision": 0.70}     # issue 16 (dashed lines)


def ablation_figure(rows: list[tuple[str, dict]], path: Path) -> None:
    """Frame accuracy and clip precision per fold (dots) and their mean (bar) per method."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 0.45 * len(rows) + 1.6), sharey=True)
    y = np.arange(len(rows))[::-1]
    for ax, metric, title in zip(axes, ("frame_accuracy", "clip_precision"),
                                 ("frame accuracy", "clip precision")):
        ax.barh(y, [r[metric]["mean"] for _, r in rows], color="#9ecae1",
                xerr=[r[metric]["std"] for _, r in rows])
        for yy, (_, r) in zip(y, rows):
            for k, v in enumerate(r[metric]["folds"]):
                ax.plot(v, yy, "o", color=f"C{k}", ms=5,
                        label=f"fold {k + 1}" if yy == y[0] else None)
        ax.axvline(GOALS[metric], color="k", ls="--", lw=1)
        ax.set_xlim(0, 1)
        ax.set_title(f"{title} on held-out sessions (bar: mean ± spread; dots: folds; "
                     f"dashed: goal)", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [label for label, _ in rows], fontsize=8)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def run_recon(args) -> int:
    """Reconstruction of held-out sessions (table 4.1's measure, standardised MSE) by
    autoencoders trained with different settings against PCA fitted on the same frames;
    ``--variants`` is ``key=value,...;key=value,...`` of ``TrainConfig`` fields."""
    import dataclasses
    from motion_grammar_addon.embedding.corpus import session_of
    from motion_grammar_addon.embedding.evaluate import reconstruction_table
    from motion_grammar_addon.embedding.train import train_autoencoder_model
    takes, terminals = load_corpus(SOURCES)
    extra = unlabelled_takes(args.unlabelled, takes[0].motion.skeleton)
    rows = []
    for held_text in args.held.split(";"):
        held = set(held_text.split(","))
        train = [t for t in takes if session_of(t) not in held] + extra
        test = [t for t in takes if session_of(t) in held]
        for variant in args.variants.split(";"):
            settings = {k: (float(v) if "." in v or "e-" in v else int(v)) for k, _, v in
                        (item.partition("=") for item in filter(None, variant.split(",")))}
            cfg = dataclasses.replace(TrainConfig(seed=args.seed), **settings)
            t0 = time.process_time()
            model = train_autoencoder_model(train, terminals, cfg)
            cpu = time.process_time() - t0
            table = reconstruction_table(model, train, test)
            fit = reconstruction_table(model, train, train[::7])
            ae = next(k for k in table if k.startswith("autoencoder"))
            rows.append({"held_out": sorted(held), "settings": settings, "cpu_seconds":
                         round(cpu, 1), "held_out_mse": table, "training_mse": fit})
            print(f"held out {','.join(sorted(held))} {variant or 'defaults'}: autoencoder "
                  f"{table[ae]:.4f} (training {fit[ae]:.4f}); PCA-2 "
                  f"{table['PCA (2 components)']:.4f} PCA-6 {table['PCA (6 components)']:.4f} "
                  f"(training {fit['PCA (6 components)']:.4f}) PCA-7 "
                  f"{table['PCA (7 components)']:.4f}; {cpu:.0f} s CPU", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "embedding_reconstruction.json").write_text(json.dumps(rows, indent=1))
    return 0


def run_ship(args) -> int:
    """Train the shipped model on every labelled session but ``--hold-out`` (kept out so that
    ``embed evaluate`` and the reconstruction audit measure it on capture it never saw)."""
    from motion_grammar_addon.embedding.corpus import session_of
    from motion_grammar_addon.embedding.train import train_model
    takes, terminals = load_corpus(SOURCES)
    held = set(args.hold_out.split(",")) if args.hold_out else set()
    train = [t for t in takes if session_of(t) not in held]
    train += unlabelled_takes(args.unlabelled, takes[0].motion.skeleton)
    cfg = TrainConfig(epochs=args.ae_epochs, frame_stride=args.stride, seed=args.seed,
                      progress=_print)
    t0, c0 = time.perf_counter(), time.process_time()
    from motion_grammar_addon.embedding.bundle import load_model
    reuse = load_model(args.reuse_ae) if args.reuse_ae else None
    model = train_model(train, terminals, cfg, head_options(args.head, epochs=args.head_epochs,
                                                            seed=args.seed,
                                                            balance=not args.no_balance),
                        root_inputs=not args.no_root, autoencoder=reuse)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    model.info["cpu_seconds"] = round(cpu, 1)
    model.info["held_out"] = sorted(held)
    model.info["training_load"] = [round(x, 2) for x in os.getloadavg()]
    model.save(args.save)
    print(f"trained in {seconds:.0f} s wall, {cpu:.0f} s CPU on {model.info['frames']} frames "
          f"(load {os.getloadavg()[0]:.1f}); head {model.info['head']}; saved {args.save}")
    return 0


def run_timing(args) -> int:
    """Both speed goals in one run: training the shipped model (``ship``'s settings, written
    to a scratch file) against the 10-minute goal, then discovering clips with it in a
    3,000-frame take against the 2-second goal."""
    args.save = args.out / "timing_model.mgemb"
    args.reuse_ae = None
    t0 = time.perf_counter()
    run_ship(args)
    train_s = time.perf_counter() - t0
    args.model = args.save
    discovery_s = run_speed(args, report=False)
    print(f"TRAINING the shipped model: {train_s:.0f} s wall (goal 600 s); DISCOVERY in a "
          f"3,000-frame take: {discovery_s:.2f} s (goal 2 s); load {os.getloadavg()[0]:.1f}")
    return 0


def run_speed(args, report: bool = True):
    """Discovering clips in a 3,000-frame take against reading it (same process)."""
    from motion_grammar_addon.embedding.bundle import load_model
    from motion_grammar_addon.embedding.discover import discover_take
    from motion_grammar_addon.motion import read_bvh
    from motion_grammar_addon.motion.bvh import write_bvh
    model = load_model(args.model)
    src = read_bvh(SHARED / "snu_basketball" / "motion" / "s_007_1_1.bvh")
    reps = int(np.ceil(3000 / src.num_frames))
    import dataclasses
    take = dataclasses.replace(src, rotations=np.concatenate([src.rotations] * reps)[:3000],
                               root_positions=np.concatenate([src.root_positions] * reps)[:3000])
    path = args.out / "speed_take_3000.bvh"
    args.out.mkdir(parents=True, exist_ok=True)
    write_bvh(take, path)
    times, read_times = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        raw = read_bvh(path)
        t1 = time.perf_counter()
        clips, _ = discover_take(model, raw)
        t2 = time.perf_counter()
        read_times.append(t1 - t0)
        times.append(t2 - t1)
    best, read = min(times), min(read_times)
    print(f"3,000-frame take: discovery {best:.3f} s (numpy, best of 3; goal 2 s), reading the "
          f"BVH {read:.3f} s, ratio discovery/read {best / read:.2f}; {len(clips)} clips; "
          f"load {os.getloadavg()[0]:.1f}")
    return 0 if report else best


def _ship_settings(parser: argparse.ArgumentParser) -> None:
    """The shipped model's training settings (``ship`` and ``timing``)."""
    parser.add_argument("--hold-out", default="s_003")
    parser.add_argument("--ae-epochs", type=int, default=8)
    parser.add_argument("--stride", type=int, default=2)
    parser.add_argument("--head-epochs", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-root", action="store_true")
    parser.add_argument("--head", default=SHIPPED_HEAD,
                        help="temporal head settings, as for cv")
    parser.add_argument("--no-balance", action="store_true")
    parser.add_argument("--unlabelled", default=SHIPPED_UNLABELLED,
                        help="cmu: the CMU takes retargeted onto the SNU skeleton join the "
                        "autoencoder's frames; '' none")


def main() -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    cv = sub.add_parser("cv")
    cv.add_argument("--folds", type=int, default=4)
    cv.add_argument("--ae-epochs", type=int, default=8)
    cv.add_argument("--stride", type=int, default=2)
    cv.add_argument("--head-epochs", type=int, default=25)
    cv.add_argument("--seed", type=int, default=0)
    cv.add_argument("--methods", default="")
    cv.add_argument("--head", default="", help="temporal head settings key=value,... "
                    "(HeadConfig fields; tuples with /, e.g. dilations=1/2/4/8)")
    cv.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    cv.add_argument("--unlabelled", default="", help="cmu: add the CMU takes, retargeted "
                    "onto the SNU skeleton, to every fold's autoencoder")
    cv.set_defaults(run=run_cv)
    tab = sub.add_parser("table", help="cv reports as one markdown table")
    tab.add_argument("reports", nargs="+", type=Path)
    tab.add_argument("--methods", default="")
    tab.add_argument("--plot", type=Path, help="also draw the methods' frame accuracy and "
                     "clip precision per fold to this PNG")
    tab.set_defaults(run=run_table)
    recon = sub.add_parser("recon", help="reconstruction by autoencoder settings vs PCA")
    recon.add_argument("--held", default="s_009;s_003", help="held-out sessions: "
                       "a,b;c (one study per group)")
    recon.add_argument("--variants", default="epochs=2,frame_stride=4;epochs=8,frame_stride=2")
    recon.add_argument("--seed", type=int, default=0)
    recon.add_argument("--unlabelled", default="")
    recon.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    recon.set_defaults(run=run_recon)
    ship = sub.add_parser("ship")
    ship.add_argument("--save", type=Path, default=REPO / "motion_grammar_addon" / "data" /
                      "embedding" / "snu_basketball.mgemb")
    ship.add_argument("--reuse-ae", type=Path, help="take the autoencoder of this model "
                      "(trained by an earlier ship run on the same takes)")
    _ship_settings(ship)
    ship.set_defaults(run=run_ship)
    speed = sub.add_parser("speed")
    speed.add_argument("--model", type=Path, default=None)
    speed.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    speed.set_defaults(run=run_speed)
    timing = sub.add_parser("timing", help="train the shipped model and time discovery with it")
    _ship_settings(timing)
    timing.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    timing.set_defaults(run=run_timing)
    args = ap.parse_args()
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
