"""Synthesis speed and quality on the seven shipped plays (thesis table 3.2 / figure 3.6).

Per play, median over seeds: seconds to a scene without violations (sampling only; its CPU
seconds over this process and the chain processes, which tells what the wall time would be
on an otherwise idle machine; and total with the plan and ball path), final -log P, Q_I
iterations per second, acceptance rates (coldest, hottest chain), with a single in-process chain run in the same process as the baseline (ratio
single / tempered). Then the thesis figure 3.6: the best -log P over wall time of one chain
against two tempered chains (separate processes) at equal wall time, averaged over seeds,
saved as a PNG.

    nice .venv/bin/python bench/bench_synthesis.py [--seeds 5] [--time-limit 15]
        [--plays give_and_go,screen] [--curve-play weave_pass] [--curve-seconds 10]
"""

from __future__ import annotations

import argparse
import logging
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motion_grammar_addon.grammar import load_grammar  # noqa: E402
from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.synthesis import synthesize  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"


def run_play(path, library, grammar, seeds, time_limit, chains, processes=None):
    rows = []
    for seed in seeds:
        res = synthesize(path, library, grammar, seed=seed, time_limit=time_limit,
                         chains=chains, processes=processes)
        sampling = res.stats["sampling_seconds"]
        rows.append({
            "feasible": res.feasible,
            "to_feasible": sampling if res.feasible else math.inf,
            "total": res.seconds if res.feasible else math.inf,
            "neg_log_p": res.neg_log_p,
            "it_per_s": res.stats["iterations"] / max(sampling, 1e-9),
            "cpu": res.stats.get("sampling_cpu_seconds", math.nan) if res.feasible else math.inf,
            "acceptance": [a["inner"] for a in res.stats["acceptance"]],
            "structural": [a["structural"] for a in res.stats["acceptance"]],
            "violations": len(res.violations)})
    return rows


def median(rows, key):
    return statistics.median(r[key] for r in rows)


def curve(path, library, grammar, seeds, seconds, chains):
    """Best -log P(Y) on a common time grid, averaged over seeds (no early stop)."""
    grid = np.linspace(0.0, seconds, 60)
    curves = []
    for seed in seeds:
        res = synthesize(path, library, grammar, seed=seed, time_limit=seconds, chains=chains,
                         until_feasible=False)
        hist = res.stats["history"]
        t = np.array([h[0] for h in hist])
        e = np.array([h[1] for h in hist])
        vals = np.full(grid.shape, np.nan)
        for k, g in enumerate(grid):
            seen = e[t <= g]
            if seen.size:
                vals[k] = seen.min()
        curves.append(vals)
    stack = np.array(curves)
    counts = np.sum(np.isfinite(stack), axis=0)
    mean = np.where(counts > 0, np.nansum(stack, axis=0) / np.maximum(counts, 1), np.nan)
    return grid, mean


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=15.0)
    ap.add_argument("--chains", type=int, default=2)
    ap.add_argument("--plays", default="")
    ap.add_argument("--curve-play", default="weave_pass")
    ap.add_argument("--curve-seconds", type=float, default=10.0)
    ap.add_argument("--curve-seeds", type=int, default=3)
    ap.add_argument("--no-baseline", action="store_true", help="skip the single-chain runs")
    ap.add_argument("--png", default=str(REPO / "bench" / "synthesis_tempering.png"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    library = load_library(default_library_path())
    grammar = load_grammar("basketball")
    names = args.plays.split(",") if args.plays else sorted(p.stem for p in PLAYS.glob("*.json"))
    seeds = list(range(args.seeds))
    print(f"{'play':16s} {'feasible':>8s} {'to feas. s':>10s} {'cpu s':>6s} {'total s':>8s} "
          f"{'-logP':>7s} {'it/s':>6s} {'accept':>13s} {'single s':>9s} {'ratio':>6s}")
    for name in names:
        path = PLAYS / f"{name}.json"
        rows = run_play(path, library, grammar, seeds, args.time_limit, args.chains)
        ok = sum(r["feasible"] for r in rows)
        # acceptance of the coldest chain and of the hottest (when the run got that far)
        acc = [float(np.mean([r["acceptance"][0] for r in rows])),
               float(np.mean([r["acceptance"][-1] for r in rows]))]
        line = (f"{name:16s} {ok:>4d}/{len(rows):<3d} {median(rows, 'to_feasible'):10.2f} "
                f"{median(rows, 'cpu'):6.2f} "
                f"{median(rows, 'total'):8.2f} {median(rows, 'neg_log_p'):7.2f} "
                f"{median(rows, 'it_per_s'):6.0f} {str(np.round(acc, 2).tolist()):>13s}")
        if not args.no_baseline:
            base = run_play(path, library, grammar, seeds, args.time_limit, 1, processes=False)
            b = median(base, "to_feasible")
            t = median(rows, "to_feasible")
            ratio = b / t if math.isfinite(b) and math.isfinite(t) and t > 0 else float("nan")
            line += f" {b:9.2f} {ratio:6.2f}"
        print(line, flush=True)
    # figure 3.6: one chain vs two tempered chains at equal wall time
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = PLAYS / f"{args.curve_play}.json"
    cseeds = list(range(100, 100 + args.curve_seeds))
    g1, c1 = curve(path, library, grammar, cseeds, args.curve_seconds, 1)
    g2, c2 = curve(path, library, grammar, cseeds, args.curve_seconds, 2)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(g1, c1, label="single chain")
    ax.plot(g2, c2, label="2 tempered chains (2 processes)")
    ax.set_xlabel("computation time (s)")
    ax.set_ylabel("error  -log P (best so far)")
    ax.set_title(f"{args.curve_play}: mean of {len(cseeds)} runs")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    print(f"figure 3.6 curves written to {args.png}; final -log P single "
          f"{np.nanmin(c1):.2f}, tempered {np.nanmin(c2):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
