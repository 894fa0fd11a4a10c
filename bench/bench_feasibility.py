"""Feasibility at the defaults users get: every shipped play x seeds, feasible or not, seconds
to a scene without violations, rounds, final -log P (and the violations left when not).

The defaults are those of the Synthesis panel, the CLI and ``batch_render.py`` (10 s, 4
chains). Seconds depend on the machine and its load; rounds do not (a seeded run's rounds
are fixed iteration counts, only the time limit cuts them short), so they compare two
versions on a busy machine. ``--compare [LABEL=]DIR`` (repeatable) runs another copy of the
repository (e.g. a snapshot taken before a change) side by side: each (play, seed) runs in
every copy, one after the other, so machine load hits the columns alike. Each copy runs in
its own worker process, so the packages never share an interpreter.

    nice .venv/bin/python bench/bench_feasibility.py [--seeds 5] [--first-seed 0]
        [--time-limit 10] [--chains 4] [--plays double_team,screen] [--plays-dir DIR]
        [--compare [LABEL=]/path/to/before]... [--baseline-ref GIT_REF] [--json OUT]

``--baseline-ref`` extracts that commit of this repository (``git archive``) into a temporary
folder and runs it as the "baseline" copy. The closing table gives, per copy, the median and
worst seconds over the five-on-five plays and over the others (three on three and smaller),
and the ratio of each median to the baseline's; ``--plays-dir`` runs another folder of
diagrams (the blind coach sets); the violation kinds left are counted per copy.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"


def worker(root: str) -> None:
    """Run jobs read as JSON lines on stdin with the package under ``root``; one JSON line
    of results per job on stdout (logging stays on stderr)."""
    import logging
    sys.path.insert(0, root)
    logging.basicConfig(level=logging.ERROR)
    from motion_grammar_addon.grammar import load_grammar
    from motion_grammar_addon.library import default_library_path, load_library
    from motion_grammar_addon.synthesis import synthesize
    library = load_library(default_library_path())
    grammar = load_grammar("basketball")
    for line in sys.stdin:
        job = json.loads(line)
        extra = {k: job[k] for k in ("processes", "max_rounds") if k in job}
        cpu0 = _cpu()
        try:
            res = synthesize(job["play"], library, grammar, seed=job["seed"],
                             time_limit=job["time_limit"], chains=job["chains"], **extra)
        except Exception as exc:          # a diagram the tool refuses counts as a miss
            sys.stdout.write(json.dumps({"feasible": False, "seconds": math.inf,
                                         "neg_log_p": math.inf, "rounds": 0,
                                         "violations": [f"refused:{type(exc).__name__}"]})
                             + "\n")
            sys.stdout.flush()
            continue
        out = {"feasible": res.feasible,
               "seconds": res.stats["sampling_seconds"],
               "cpu": res.stats.get("sampling_cpu_seconds"),
               "total_cpu": _cpu() - cpu0,
               "iterations": res.stats.get("iterations"),
               "neg_log_p": res.neg_log_p,
               "rounds": res.stats.get("rounds"),
               "violations": [f"{v['rule']}:{v['player']}" for v in res.violations]}
        sys.stdout.write(json.dumps(out) + "\n")
        sys.stdout.flush()


def _cpu() -> float:
    """CPU seconds of this process and its joined children (the chain processes)."""
    import os
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class Worker:
    """A worker process for one repository copy."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker", str(root)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=str(root))

    def run(self, job: dict) -> dict:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker for {self.root} died")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _cell(r: dict) -> str:
    """feasible, seconds to feasible, rounds (load-independent), -log P [violations]."""
    head = f"{'yes' if r['feasible'] else 'NO '} {r['seconds']:5.1f} s r{r['rounds']:<3d} " \
           f"{r['neg_log_p']:6.1f}"
    return head if r["feasible"] else f"{head} {','.join(r['violations'])}"


def _summary(rows: list[dict]) -> str:
    """Feasible count; median and worst seconds and median rounds of the feasible runs."""
    ok = [r for r in rows if r["feasible"]]
    med = statistics.median(r["seconds"] for r in ok) if ok else math.inf
    worst = max((r["seconds"] for r in ok), default=math.inf)
    rounds = statistics.median(r["rounds"] for r in ok) if ok else math.inf
    return f"{len(ok)}/{len(rows)} feasible, median {med:.1f} s, worst {worst:.1f} s, r{rounds:g}"


def _players(path: Path) -> int:
    return len(json.loads(path.read_text()).get("players", []))


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.inf


def _groups(rows: dict[str, dict[str, list[dict]]], sizes: dict[str, int],
            base: str | None) -> None:
    """Per copy and group (five on five / the others): feasible count, median and worst
    seconds to a violation-free scene over all play-seeds (an infeasible run counts as
    infinitely slow), and the median's ratio to the baseline copy's."""
    groups = {"5v5": [n for n, k in sizes.items() if k >= 10],
              "3v3 and smaller": [n for n, k in sizes.items() if k < 10]}
    print()
    for group, names in groups.items():
        if not names:
            continue
        medians = {}
        for label, per in rows.items():
            runs = [r for n in names for r in per.get(n, [])]
            secs = [r["seconds"] if r["feasible"] else math.inf for r in runs]
            medians[label] = _median(secs)
            ok = sum(r["feasible"] for r in runs)
            ratio = (f", {medians[label] / medians[base]:.2f}x baseline" if base and
                     label != base and math.isfinite(medians.get(base, math.inf)) else "")
            print(f"{group:16s} {label:10s} {ok}/{len(runs)} feasible, median "
                  f"{medians[label]:.1f} s, worst {max(secs, default=math.inf):.1f} s"
                  f"{ratio}   per seed: " + " ".join(
                      f"{r['play'][:10]}:{r['seed']}={r['seconds']:.1f}"
                      + ("" if r["feasible"] else "!") for r in runs))
    for label, per in rows.items():
        kinds = Counter(v.split(":")[0] for runs in per.values() for r in runs
                        for v in r["violations"])
        print(f"violations left ({label}): "
              + (", ".join(f"{k} {c}" for k, c in kinds.most_common()) or "none"))


def _baseline_copy(ref: str) -> Path:
    """A temporary folder holding commit ``ref`` of this repository."""
    out = Path(tempfile.mkdtemp(prefix="bench-baseline-"))
    archive = subprocess.run(["git", "-C", str(REPO), "archive", ref], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive, check=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--plays", default="")
    ap.add_argument("--compare", action="append", default=[], metavar="[LABEL=]DIR",
                    help="another repository copy to run side by side (repeatable; label "
                         "'before' when not given)")
    ap.add_argument("--baseline-ref", default=None,
                    help="a commit of this repository to run as the 'baseline' copy")
    ap.add_argument("--plays-dir", type=Path, default=PLAYS,
                    help="folder of diagram@1 files (default: the shipped plays)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="write all rows here")
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return 0
    plays = args.plays_dir.resolve()
    names = [n for n in args.plays.split(",") if n] or sorted(p.stem for p in plays.glob("*.json"))
    sizes = {n: _players(plays / f"{n}.json") for n in names}
    roots = []
    if args.baseline_ref:
        roots.append(("baseline", _baseline_copy(args.baseline_ref)))
    for spec in args.compare:
        label, _, path = spec.rpartition("=")
        roots.append((label or "before", Path(path).resolve()))
    roots.append(("now", REPO))
    workers = {label: Worker(root) for label, root in roots}
    rows: dict[str, dict[str, list[dict]]] = {label: {} for label, _ in roots}
    header = f"{'play':16s} seed  " + "  ".join(f"{label:38s}" for label, _ in roots)
    print(header)
    print("-" * len(header))
    try:
        for name in names:
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                job = {"play": str(plays / f"{name}.json"), "seed": seed,
                       "time_limit": args.time_limit, "chains": args.chains}
                cells = []
                for label, _ in roots:
                    r = workers[label].run(job)
                    r.update(play=name, seed=seed, label=label)
                    rows[label].setdefault(name, []).append(r)
                    cells.append(f"{_cell(r):38s}")
                print(f"{name:16s} {seed:4d}  " + "  ".join(cells), flush=True)
    finally:
        for w in workers.values():
            w.close()
    print()
    print(f"{'play':16s}  " + "  ".join(f"{label:50s}" for label, _ in roots))
    for name in names:
        print(f"{name:16s}  " + "  ".join(f"{_summary(rows[label][name]):50s}"
                                         for label, _ in roots))
    for label, _ in roots:
        every = [r for per in rows[label].values() for r in per]
        print(f"{label}: {_summary(every)}")
    _groups(rows, sizes, "baseline" if args.baseline_ref else
            (roots[0][0] if len(roots) > 1 else None))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
