"""``embed train|evaluate|discover``: the motion embedding from the command line."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def _sources(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--source", type=Path, action="extend", nargs="+", required=True,
                        metavar="DIR", help="capture folder(s); repeat or list several")


def _retarget(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--retarget", type=Path, action="extend", nargs="+", default=[],
                        metavar="DIR", help="folders of unlabelled BVH takes of other "
                        "skeletons (e.g. CMU), retargeted onto the sources' skeleton for the "
                        "autoencoder")


def register(sub: argparse._SubParsersAction) -> None:
    embed = sub.add_parser("embed", help="motion embedding: train, evaluate, discover clips")
    cmds = embed.add_subparsers(dest="embed_command", metavar="SUBCOMMAND")
    cmds.required = True

    train = cmds.add_parser("train", help="train autoencoder + temporal head (needs torch)")
    _sources(train)
    train.add_argument("--out", type=Path, required=True, metavar="MODEL")
    train.add_argument("--epochs", type=int, default=5, help="autoencoder epochs per stage")
    train.add_argument("--stride", type=int, default=2,
                       help="autoencoder trains on every n-th frame (default 2)")
    train.add_argument("--head-epochs", type=int, default=25,
                       help="temporal head epochs at most (early stopping)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--code-size", type=int, default=2)
    train.add_argument("--holdout", type=float, default=0.0,
                       help="fraction of labelled takes held out of training (default 0)")
    train.add_argument("--no-augment", action="store_true",
                       help="no mirrored or speed-changed copies of the labelled takes")
    train.add_argument("--grammar", default="basketball",
                       help="grammar whose transitions constrain decoding")
    train.add_argument("--threads", type=int, default=1)
    _retarget(train)
    train.set_defaults(handler=_train)

    evaluate = cmds.add_parser("evaluate", help="score a model on labelled takes it never saw")
    evaluate.add_argument("--model", type=Path, default=None)
    _sources(evaluate)
    evaluate.add_argument("--json", action="store_true")
    evaluate.set_defaults(handler=_evaluate)

    cv = cmds.add_parser("crossval", help="cross-validation over capture sessions with the "
                                          "baselines (needs torch)")
    _sources(cv)
    cv.add_argument("--folds", type=int, default=4)
    cv.add_argument("--epochs", type=int, default=5)
    cv.add_argument("--stride", type=int, default=2)
    cv.add_argument("--head-epochs", type=int, default=25)
    cv.add_argument("--seed", type=int, default=0)
    cv.add_argument("--methods", default="", help="comma-separated subset (default all)")
    _retarget(cv)
    cv.set_defaults(handler=_crossval)

    disc = cmds.add_parser("discover", help="propose labelled clips in a long take")
    disc.add_argument("take", type=Path, metavar="TAKE.bvh")
    disc.add_argument("--model", type=Path, default=None,
                      help="model file (default: the shipped SNU model)")
    disc.add_argument("--no-grammar", action="store_true",
                      help="decode without the grammar's transitions (minimum lengths only)")
    disc.add_argument("--json", action="store_true")
    disc.set_defaults(handler=_discover)


def _progress(report) -> None:
    if "epoch" in report.values or (report.fraction or 0) >= 1.0 or \
            report.stage == "cross-validation":
        print(f"[{(report.fraction or 0):5.1%}] {report.message}", file=sys.stderr)


def _check_positive(**values: int) -> int | None:
    for name, value in values.items():
        if value <= 0:
            print(f"error: --{name.replace('_', '-')} must be positive", file=sys.stderr)
            return 2
    return None


def _train(args: argparse.Namespace) -> int:
    from ..embedding.model import HeadConfig, TrainConfig
    from ..embedding.train import train_from_sources
    bad = _check_positive(epochs=args.epochs, code_size=args.code_size, stride=args.stride,
                          head_epochs=args.head_epochs)
    if bad:
        return bad
    cfg = TrainConfig(epochs=args.epochs, seed=args.seed, code_size=args.code_size,
                      threads=args.threads, frame_stride=args.stride, progress=_progress)
    head = HeadConfig(epochs=args.head_epochs, seed=args.seed, threads=args.threads)
    model, held = train_from_sources(args.source, cfg, holdout=args.holdout, head_cfg=head,
                                     augment=not args.no_augment, grammar=args.grammar,
                                     retargeted=args.retarget)
    model.save(args.out)
    print(json.dumps({"model": str(args.out), "frames": model.info["frames"],
                      "terminals": model.terminals, "seconds": model.info["seconds"],
                      "held_out": model.info["held_out"]}))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from ..embedding.bundle import load_model
    from ..embedding.corpus import load_corpus
    from ..embedding.evaluate import evaluate_model, reconstruction_table
    model = load_model(args.model)
    takes, _ = load_corpus(args.source, terminals=model.terminals)
    for take in takes[:1]:
        model.check_skeleton(take.motion.skeleton, where=take.name)
    seen = set(model.info.get("takes", []))
    held = [t for t in takes if t.name not in seen and (t.labels >= 0).any()]
    if not held:
        log.warning("the model was trained on every labelled take of these sources; scoring "
                    "on all of them (optimistic: use 'embed crossval' for held-out numbers)")
        held = [t for t in takes if (t.labels >= 0).any()]
    report = evaluate_model(model, held)
    train = [t for t in takes if t.name in seen] or takes
    report["reconstruction_mse"] = reconstruction_table(model, train, held)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, value in report["reconstruction_mse"].items():
            print(f"{name:<28} {value:.4f}")
        for key in ("grammar_viterbi", "viterbi_no_grammar", "frame_viterbi"):
            print(key, report[key])
    return 0


def _crossval(args: argparse.Namespace) -> int:
    from ..embedding.corpus import load_corpus, load_retargeted
    from ..embedding.crossval import ALL_METHODS, DEFAULT_METHODS, CVConfig, cross_validate
    from ..embedding.model import HeadConfig, TrainConfig
    bad = _check_positive(folds=args.folds, epochs=args.epochs, stride=args.stride,
                          head_epochs=args.head_epochs)
    if bad:
        return bad
    takes, terminals = load_corpus(args.source)
    methods = tuple(m for m in args.methods.split(",") if m) or DEFAULT_METHODS
    unknown = sorted(set(methods) - set(ALL_METHODS))
    if unknown:
        print(f"error: unknown --methods {unknown}; choose from {list(ALL_METHODS)}",
              file=sys.stderr)
        return 2
    cfg = CVConfig(folds=args.folds, ae=TrainConfig(epochs=args.epochs, seed=args.seed,
                                                     frame_stride=args.stride),
                   head=HeadConfig(epochs=args.head_epochs, seed=args.seed), methods=methods,
                   progress=_progress,
                   unlabelled=load_retargeted(args.retarget, takes[0].motion.skeleton)
                   if args.retarget else [])
    summary = cross_validate(takes, terminals, cfg)
    print(json.dumps(summary, indent=1))
    return 0


def _discover(args: argparse.Namespace) -> int:
    from ..embedding.discover import propose_clips
    clips = propose_clips(args.take, args.model, grammar=not args.no_grammar).clips
    if args.json:
        print(json.dumps([c.to_json() for c in clips]))
    else:
        for c in clips:
            print(f"{c.start:6d} {c.end:6d}  {c.terminal:<12} {c.confidence:.2f}  "
                  f"(then {c.second} {c.second_confidence:.2f})")
    return 0
