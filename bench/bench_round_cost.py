"""CPU cost of synthesis, now against a baseline commit: per play and seed the sampling CPU
seconds to a scene without violations, the CPU per Q_I iteration, and the CPU of the whole
``synthesize`` call (sampling plus the finished plan's evaluation), with the ratios of the
medians. CPU time, not wall time: on a shared machine the load slows the wall clock of both
copies, not the work they do (issue 13: the three-on-three plays stay at their speed).

    nice .venv/bin/python bench/bench_round_cost.py --baseline-ref f8c754a [--seeds 3]
        [--plays weave_pass,screen] [--chains 4] [--time-limit 60] [--json OUT]

Each copy runs in its own worker process (``bench_feasibility``'s), one (play, seed) after
the other in both copies. The default plays are the shipped ones with fewer than ten players.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_feasibility import PLAYS, REPO, Worker, _baseline_copy, _players  # noqa: E402


def _ratio(now: float, base: float) -> str:
    return f"{now / base:.2f}x" if base > 0 else "-"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline-ref", required=True)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--plays", default="")
    ap.add_argument("--plays-dir", type=Path, default=PLAYS)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    plays = args.plays_dir.resolve()
    names = [n for n in args.plays.split(",") if n] or sorted(
        p.stem for p in plays.glob("*.json") if _players(p) < 10)
    roots = [("baseline", _baseline_copy(args.baseline_ref)), ("now", REPO)]
    workers = {label: Worker(root) for label, root in roots}
    rows: dict[str, list[dict]] = {label: [] for label, _ in roots}
    print(f"{'play':16s} seed  " + "  ".join(
        f"{label + ': feasible rounds iters cpu cpu/iter total':52s}" for label, _ in roots))
    try:
        for name in names:
            for seed in range(args.seeds):
                job = {"play": str(plays / f"{name}.json"), "seed": seed,
                       "time_limit": args.time_limit, "chains": args.chains}
                cells = []
                for label, _ in roots:
                    r = workers[label].run(job)
                    r.update(play=name, seed=seed)
                    rows[label].append(r)
                    per = r["cpu"] / max(r["iterations"] or 1, 1) * 1000
                    cells.append(f"{'yes' if r['feasible'] else 'NO ':3s} r{r['rounds']:<3d} "
                                 f"{r['iterations']:5d} {r['cpu']:6.2f} s {per:5.2f} ms "
                                 f"{r['total_cpu']:6.2f} s{'':12s}")
                print(f"{name:16s} {seed:4d}  " + "  ".join(cells), flush=True)
    finally:
        for w in workers.values():
            w.close()
    print()
    med = {label: {"sampling CPU to feasible": statistics.median(r["cpu"] for r in rs),
                   "CPU per Q_I iteration (ms)": statistics.median(
                       1000 * r["cpu"] / max(r["iterations"] or 1, 1) for r in rs),
                   "whole synthesize CPU": statistics.median(r["total_cpu"] for r in rs),
                   "rounds": statistics.median(r["rounds"] for r in rs),
                   "feasible": sum(r["feasible"] for r in rs)}
           for label, rs in rows.items()}
    for key in med["now"]:
        b, n = med["baseline"][key], med["now"][key]
        print(f"{key:28s} baseline {b:8.3f}   now {n:8.3f}   now/baseline {_ratio(n, b)}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
