"""How synthesis cost grows with the number of players and of diagram elements (issue 13).

Two sweeps of generated half-court sets (offense around the arc, each defender 1 m inside
its man; elements: a receiver cuts, the ball is passed to it, ..., the last holder shoots):
players 2, 4, 6, 8, 10 at 4 elements, and elements 3..12 at 6 players. For each set one
in-process cold chain runs a fixed number of rounds (seeded, no time limit, so the work is
the same on any machine) and every part of an iteration is timed: each factor class
(collision, defender, segment, pass, order, cover, ...), instantiation, the guided clip
distribution (Q_I's proposals), grammar parsing (Q_S and list jumps), the rest, in CPU
time of this process (``time.process_time``: a busy machine stretches wall time, not the
CPU an iteration needs). Per row:
ms per Q_I iteration, total and per part; then the growth exponent of each part (slope of
log ms against log players, and against log elements) and which part grows fastest. Times
are CPU seconds, so other jobs on the machine matter little; the exponents (ratios inside
one run) are what to read. The table goes to stdout, the plot to ``bench/synthesis_scaling.png``.

    nice .venv/bin/python bench/bench_scaling.py [--rounds 4] [--seed 0] [--feasible]

Each row also times a whole-scene evaluation (all factors: what a tempering swap or a
restart pays) and a full ``synthesize`` (defaults: 10 s, 4 chains) to a violation-free
scene: wall seconds and tempering rounds (rounds do not depend on the machine's load;
``--no-feasible`` skips it).
"""

from __future__ import annotations

import argparse
import collections
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motion_grammar_addon.grammar import load_grammar  # noqa: E402
from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.synthesis import mcmc, plausibility, proposals, run, state  # noqa: E402
from motion_grammar_addon.synthesis import synthesize  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT_PNG = REPO / "bench" / "synthesis_scaling.png"
PLAYER_COUNTS = (2, 4, 6, 8, 10)
ELEMENT_COUNTS = tuple(range(3, 13))


def make_diagram(players: int, elements: int) -> dict:
    """A generated set: ``players // 2`` attackers on the arc (6.3 m out), a defender 1 m
    inside each; elements alternate a cut by the next receiver and the pass to it, and the
    last holder shoots (one attacker: it dribbles along cuts and shoots)."""
    n_off = max(1, players // 2)
    angles = np.radians(np.linspace(20, 160, n_off)) if n_off > 1 else np.radians([90.0])
    spots = [np.array([6.3 * math.cos(a), 6.3 * math.sin(a)]) for a in angles]
    out_players, els = [], []
    for i, p in enumerate(spots):
        out_players.append({"id": f"A{i + 1}", "team": "offense", "at": [round(v, 2) for v in p]})
    for i, p in enumerate(spots[:players - n_off]):
        inside = p * (1 - 1.0 / np.linalg.norm(p))
        out_players.append({"id": f"D{i + 1}", "team": "defense",
                            "at": [round(v, 2) for v in inside], "marks": f"A{i + 1}"})
    where = {f"A{i + 1}": p.copy() for i, p in enumerate(spots)}
    holder, nxt = 0, 1
    for k in range(elements - 1):
        cut = k % 2 == 0 or n_off == 1
        if cut:
            who = f"A{(nxt if n_off > 1 else holder) % n_off + 1}"
            start = where[who]
            # toward the rim and a little sideways, then out again on alternate cuts
            target = start * (0.72 if np.linalg.norm(start) > 4.5 else 1.35)
            target = target + np.array([0.6, 0.0]) * (1 if k % 4 == 0 else -1)
            els.append({"type": "move", "player": who,
                        "path": [[round(v, 2) for v in start], [round(v, 2) for v in target]]})
            where[who] = target
        else:
            frm, to = f"A{holder % n_off + 1}", f"A{nxt % n_off + 1}"
            els.append({"type": "pass", "from": frm, "to": to})
            holder, nxt = nxt, nxt + 1
    els.append({"type": "shoot", "player": f"A{holder % n_off + 1}"})
    return {"format": "motion-grammar/diagram@1", "name": f"scaling {players}p {elements}e",
            "court": "fiba-half", "players": out_players, "elements": els}


class Timers:
    """Wall time per part, by wrapping the functions and factor classes an iteration calls."""

    def __init__(self) -> None:
        self.ms = collections.Counter()
        self._undo = []

    def wrap(self, owner, name: str, part: str) -> None:
        original = getattr(owner, name)
        timers = self

        def timed(*args, **kwargs):
            t = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                timers.ms[part] += 1000 * (time.process_time() - t)
        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def restore(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


FACTOR_PARTS = {
    "CollisionFactor": "collision", "DefenderFactor": "defender", "SegmentFactor": "segment",
    "PassFactor": "pass", "ShotFactor": "shot", "ScreenFactor": "screen",
    "OrderFactor": "order", "CoverFactor": "cover", "SmoothFactor": "smooth+effort",
    "EffortFactor": "smooth+effort", "StructureFactor": "structure"}


def time_chain(diagram: dict, library, grammar, rounds: int, seed: int) -> dict:
    """ms per Q_I iteration of one cold chain, per part (see the module docstring)."""
    from motion_grammar_addon.tactics import analyse, load_diagram
    from motion_grammar_addon.synthesis.problem import compile_problem
    from motion_grammar_addon.synthesis.timing import locomotion_pace
    from motion_grammar_addon.synthesis.violations import Tolerances
    from motion_grammar_addon.synthesis.weights import Weights
    d = load_diagram(diagram)
    feats = run.library_features(library)
    problem = compile_problem(d, analyse(d, grammar), grammar)
    problem.fps, problem.pace = feats.fps, locomotion_pace(feats)
    ctx = plausibility.Context(problem=problem, features=feats, weights=Weights(),
                               tol=Tolerances())
    factors = plausibility.build_factors(problem, ctx.tol)
    rng = np.random.default_rng([seed, 12345])
    players, _ = run.initial_players(ctx, grammar, rng, None,
                                     rep=mcmc.list_terminals(grammar, feats))
    timers = Timers()
    for cls, part in FACTOR_PARTS.items():
        timers.wrap(getattr(plausibility, cls), "evaluate", part)
    timers.wrap(state, "instantiate", "instantiate")
    timers.wrap(proposals, "guided_costs", "proposal")
    timers.wrap(type(grammar), "parse", "grammar")
    timers.wrap(type(grammar), "recognises", "grammar")
    try:
        chain = mcmc.Chain(ctx, grammar, factors, players, np.random.default_rng([seed, 0]),
                           temperature=0.5, inner=20)
        t = time.process_time()
        chain.run(3 * rounds)
        total = 1000 * (time.process_time() - t)
    finally:
        timers.restore()
    iters = max(1, chain.stats.qi_proposed)
    # a whole-scene evaluation (every factor): what a tempering swap or restart pays
    t = time.process_time()
    for _ in range(3):
        mcmc.SceneEval(ctx, factors, chain.scene.players)
    full = 1000 * (time.process_time() - t) / 3
    parts = {k: v / iters for k, v in timers.ms.items()}
    parts["other"] = max(0.0, total / iters - sum(parts.values()))
    clips = sum(st.n for st in chain.scene.players)
    return {"ms_per_iter": total / iters, "parts": parts, "clips": clips, "full_eval": full,
            "frames": max(st.inst.num_frames for st in chain.scene.players),
            "factors": len(factors), "iterations": iters}


def slope(xs, ys) -> float:
    """log-log slope over the rows where the part exists (nan with fewer than 3)."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    keep = ys > 1e-4
    if keep.sum() < 3:
        return float("nan")
    return float(np.polyfit(np.log(xs[keep]), np.log(ys[keep]), 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-feasible", dest="feasible", action="store_false",
                    help="skip the full synthesize runs (seconds to a violation-free scene)")
    ap.add_argument("--out", default=str(OUT_PNG))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    sweeps = {"players": [(p, 4) for p in PLAYER_COUNTS],
              "elements": [(6, e) for e in ELEMENT_COUNTS]}
    results = run_sweeps(sweeps, args)
    names, growth = print_growth(sweeps, results, args.feasible)
    plot(sweeps, results, names, growth, args.out)
    return 0


def run_sweeps(sweeps: dict, args) -> dict:
    """Per (sweep, players, elements): one timed cold chain (and, with --feasible, the seconds
    a whole synthesize takes to a violation-free scene), printed as a row each."""
    library = load_library(default_library_path())
    grammar = load_grammar("basketball")
    results = {}
    for sweep, configs in sweeps.items():
        print(f"\n== sweep over {sweep}")
        header = None
        for players, elements in configs:
            diagram = make_diagram(players, elements)
            r = time_chain(diagram, library, grammar, args.rounds, args.seed)
            if args.feasible:
                res = synthesize(diagram, library, grammar, seed=args.seed)
                r["to_feasible"] = res.stats["sampling_seconds"] if res.feasible else math.inf
                r["cpu"] = res.stats.get("sampling_cpu_seconds", math.nan)
                r["rounds"] = res.stats.get("rounds", 0) if res.feasible else math.inf
            results[(sweep, players, elements)] = r
            parts = sorted(r["parts"])
            if header is None:
                header = parts
                print(f"{'players':>7} {'elems':>5} {'factors':>7} {'clips':>5} "
                      f"{'full ms':>8} {'ms/iter':>8} " + " ".join(f"{p[:10]:>10}" for p in header)
                      + ("  to-feasible s (rounds)" if args.feasible else ""))
            print(f"{players:>7} {elements:>5} {r['factors']:>7} {r['clips']:>5} "
                  f"{r['full_eval']:>8.1f} {r['ms_per_iter']:>8.2f} "
                  + " ".join(f"{r['parts'].get(p, 0.0):>10.3f}" for p in header)
                  + (f"  {r['to_feasible']:.2f} ({r['rounds']})" if args.feasible else ""),
                  flush=True)
    return results


def print_growth(sweeps: dict, results: dict, feasible: bool) -> tuple[list[str], dict]:
    """The log-log growth exponent of every part per sweep, and the fastest-growing part that
    matters; returns (part names, growth per sweep)."""
    print("\n== growth: exponent of ms per iteration (log-log slope)")
    names = sorted({p for r in results.values() for p in r["parts"]})
    growth = {}
    for sweep, configs in sweeps.items():
        xs = [c[0] if sweep == "players" else c[1] for c in configs]
        rows = [results[(sweep, *c)] for c in configs]
        growth[sweep] = {p: slope(xs, [r["parts"].get(p, 0.0) for r in rows]) for p in names}
        growth[sweep]["total"] = slope(xs, [r["ms_per_iter"] for r in rows])
        full = slope(xs, [r["full_eval"] for r in rows])
        feas = (slope(xs, [r["to_feasible"] for r in rows if math.isfinite(r["to_feasible"])])
                if feasible and all(math.isfinite(r["to_feasible"]) for r in rows)
                else float("nan"))
        big = {p: rows[-1]["parts"].get(p, 0.0) for p in names}
        # the fastest-growing part that matters (at least 5 % of the largest set's iteration)
        relevant = [p for p in names if big[p] >= 0.05 * rows[-1]["ms_per_iter"]
                    and math.isfinite(growth[sweep][p])]
        fastest = max(relevant, key=lambda p: growth[sweep][p])
        print(f"{sweep:>8}: whole-scene evaluation x^{full:.2f}; seconds to feasible "
              f"x^{feas:.2f}; per iteration total x^{growth[sweep]['total']:.2f}; "
              + ", ".join(f"{p} x^{growth[sweep][p]:.2f}" for p in names))
        print(f"{'':>8}  fastest-growing part: {fastest} (x^{growth[sweep][fastest]:.2f}, "
              f"{big[fastest]:.2f} of {rows[-1]['ms_per_iter']:.2f} ms per iteration at the "
              f"largest set)")
    return names, growth


def plot(sweeps: dict, results: dict, names: list[str], growth: dict, out: str) -> None:
    """Cost per iteration by part against the sweep's size, log scale (PNG at ``out``)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no plot")
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (sweep, configs) in zip(axes, sweeps.items()):
        xs = [c[0] if sweep == "players" else c[1] for c in configs]
        rows = [results[(sweep, *c)] for c in configs]
        ax.plot(xs, [r["ms_per_iter"] for r in rows], "k-o", lw=2, label="total per iteration")
        ax.plot(xs, [r["full_eval"] for r in rows], "k--s", lw=1.5, label="whole-scene eval")
        for p in names:
            ax.plot(xs, [r["parts"].get(p, 0.0) for r in rows], "-", marker=".",
                    label=f"{p} (x^{growth[sweep][p]:.1f})")
        ax.set_xlabel(f"{sweep} ({'4 elements' if sweep == 'players' else '6 players'})")
        ax.set_ylabel("ms")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle("Synthesis cost per iteration by part (one cold chain, in-process)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"plot: {out}")


if __name__ == "__main__":
    sys.exit(main())
