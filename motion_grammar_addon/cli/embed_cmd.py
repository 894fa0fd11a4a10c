"""``embed train|evaluate|discover``: the motion embedding from the command line."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    embed = sub.add_parser("embed", help="motion embedding: train, evaluate, discover clips")
    cmds = embed.add_subparsers(dest="embed_command", metavar="SUBCOMMAND")
    cmds.required = True

    train = cmds.add_parser("train", help="train autoencoder + heads on capture folders")
    train.add_argument("--source", type=Path, action="extend", nargs="+", required=True,
                       metavar="DIR", help="capture folder(s); repeat or list several")
    train.add_argument("--out", type=Path, required=True, metavar="MODEL")
    train.add_argument("--epochs", type=int, default=12)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--code-size", type=int, default=2)
    train.add_argument("--holdout", type=float, default=0.0,
                       help="fraction of labelled takes held out of training (default 0)")
    train.add_argument("--threads", type=int, default=1)
    train.set_defaults(handler=_train)

    evaluate = cmds.add_parser("evaluate", help="tables of thesis 4.5 on held-out takes")
    evaluate.add_argument("--model", type=Path, default=None)
    evaluate.add_argument("--source", type=Path, action="extend", nargs="+", required=True,
                          metavar="DIR", help="capture folder(s); repeat or list several")
    evaluate.add_argument("--json", action="store_true")
    evaluate.add_argument("--no-baselines", action="store_true")
    evaluate.set_defaults(handler=_evaluate)

    disc = cmds.add_parser("discover", help="propose labelled clips in a long take")
    disc.add_argument("take", type=Path, metavar="TAKE.bvh")
    disc.add_argument("--model", type=Path, default=None,
                      help="model file (default: the shipped SNU model)")
    disc.add_argument("--min-length", type=int, default=6)
    disc.add_argument("--json", action="store_true")
    disc.set_defaults(handler=_discover)


def _progress(message: str, fraction: float) -> None:
    if "epoch" in message or fraction >= 1.0:
        print(f"[{fraction:5.1%}] {message}", file=sys.stderr)


def _check_positive(value: int, name: str) -> int | None:
    if value <= 0:
        print(f"error: {name} must be positive", file=sys.stderr)
        return 2
    return None


def _train(args: argparse.Namespace) -> int:
    from ..embedding.model import TrainConfig
    from ..embedding.train import train_from_sources
    bad = _check_positive(args.epochs, "--epochs") or _check_positive(args.code_size,
                                                                        "--code-size")
    if bad:
        return bad
    cfg = TrainConfig(epochs=args.epochs, seed=args.seed, code_size=args.code_size,
                      threads=args.threads, progress=_progress)
    model, held = train_from_sources(args.source, cfg, holdout=args.holdout)
    model.save(args.out)
    print(json.dumps({"model": str(args.out), "frames": model.info["frames"],
                      "terminals": model.terminals, "seconds": model.info["seconds"],
                      "held_out": model.info["held_out"]}))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from ..embedding.bundle import load_model
    from ..embedding.corpus import load_corpus
    from ..embedding.evaluate import evaluate_model
    model = load_model(args.model)
    takes, _ = load_corpus(args.source, terminals=model.terminals)
    for take in takes[:1]:
        model.check_skeleton(take.motion.skeleton, where=take.name)
    held_names = set(model.info.get("held_out", []))
    held = [t for t in takes if t.group in held_names]
    train = [t for t in takes if t.group not in held_names]
    if not held:
        log.warning("the model records no held-out takes among these sources; scoring on all "
                    "labelled takes (optimistic: the model has seen them)")
        held = [t for t in takes if (t.labels >= 0).any()]
    report = evaluate_model(model, train, held, baselines=not args.no_baselines)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, value in report["reconstruction_mse"].items():
            print(f"{name:<28} {value:.4f}")
        for key in ("autoencoder_heads", "pca_heads", "velocity_segmenter"):
            if key in report:
                print(key, report[key])
    return 0


def _discover(args: argparse.Namespace) -> int:
    from ..embedding.bundle import load_model
    from ..embedding.corpus import prepare_motion
    from ..embedding.discover import discover, to_source_frames
    from ..motion import read_bvh
    model = load_model(args.model)
    raw = read_bvh(args.take)
    motion = prepare_motion(raw)
    seg, probs = model.predict_motion(motion, where=str(args.take))
    clips = to_source_frames(discover(seg, probs, model.terminals, min_length=args.min_length),
                             raw, motion)
    if args.json:
        print(json.dumps([c.to_json() for c in clips]))
    else:
        for c in clips:
            print(f"{c.start:6d} {c.end:6d}  {c.terminal:<12} {c.confidence:.2f}")
    return 0
