"""Parallel tempering (eq. 3.11): K chains at temperatures T_0 < T_1 < ..., each sampling
P^(1/T_n); after every round of outer iterations, neighbouring chains swap samples with
probability min(1, exp((1/T_n - 1/T_{n+1}) (E_n - E_{n+1}))).

Chains run in separate processes: the coldest in the calling process (which would otherwise
only wait), every hotter one in its own worker (``multiprocessing`` with ``fork``: the
compiled problem and the library arrays are inherited, only samples cross the pipes). Inside
Blender (``bpy`` loaded) or where ``fork`` is unavailable, the same schedule runs in-process. Rounds are fixed
numbers of iterations, so a seeded run gives the same samples on any machine speed; only the
time limit and cancellation cut it short (at round boundaries, every ~0.1 s).
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..progress import Progress, ProgressFn
from .mcmc import Chain

log = logging.getLogger(__name__)


def ladder(chains: int, t0: float = 0.4, ratio: float = 1.8) -> list[float]:
    """Geometric temperature ladder; the coldest chain is greedy-ish, the hottest explores."""
    return [t0 * ratio ** n for n in range(max(1, chains))]


@dataclass
class TemperingResult:
    best_players: list
    best_key: tuple[int, float]
    rounds: int
    iterations: int
    acceptance: list[dict]
    swaps_accepted: int
    swaps_proposed: int
    history: list[tuple[float, float, int]] = field(default_factory=list)  # (t, best E, viol)
    stopped_by: str = ""
    restarts: int = 0


def _worker(conn, ctx, grammar, factors, players, seed, index, temperature, inner) -> None:
    chain = Chain(ctx, grammar, factors, players, np.random.default_rng([seed, index]),
                  temperature=temperature, inner=inner)
    while True:
        msg = conn.recv()
        if msg[0] == "run":
            chain.run(msg[1])
            conn.send((chain.scene.energy, chain.scene.viol, chain.scene.players,
                       chain.best_key, chain.best_players, chain.stats))
        elif msg[0] == "set":
            chain.set_players(msg[1])
            conn.send(True)
        else:
            break
    conn.close()


class _LocalChain:
    def __init__(self, chain: Chain, should_stop=None) -> None:
        self.chain = chain
        self._out = None
        self.should_stop = should_stop

    def start_round(self, outer: int) -> None:
        c = self.chain
        c.run(outer, should_stop=self.should_stop)
        self._out = (c.scene.energy, c.scene.viol, c.scene.players, c.best_key,
                     c.best_players, c.stats)

    def poll(self, timeout: float) -> bool:
        return True

    def result(self):
        return self._out

    def set_players(self, players) -> None:
        self.chain.set_players(players)

    def close(self, now: bool = False) -> None:
        pass


class _ProcessChain:
    def __init__(self, ctxmp, args) -> None:
        self.conn, child = ctxmp.Pipe()
        self.proc = ctxmp.Process(target=_worker, args=(child,) + args, daemon=True)
        self.proc.start()
        child.close()

    def start_round(self, outer: int) -> None:
        self.conn.send(("run", outer))

    def poll(self, timeout: float) -> bool:
        return self.conn.poll(timeout)

    def result(self):
        return self.conn.recv()

    def set_players(self, players) -> None:
        self.conn.send(("set", players))
        self.conn.recv()

    def close(self, now: bool = False) -> None:
        if now:                       # cancelled: do not wait for the round in progress
            self.proc.terminate()
            self.proc.join(timeout=1.0)
            return
        try:
            self.conn.send(("stop",))
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=1.0)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=1.0)


def use_processes(chains: int) -> bool:
    if chains < 2 or "bpy" in sys.modules:
        return False
    return "fork" in mp.get_all_start_methods()


def round_progress(rounds: int, elapsed: float, time_limit: float, stats: list,
                   best_key: tuple, temperatures: list[float]) -> Progress:
    """One sampling round as the job's progress record: ``values`` (numbers only) has round,
    elapsed, iterations, best_neg_log_p, best_violations, chains, and per chain k
    ``acceptance_k``, ``structural_acceptance_k`` and ``temperature_k``; ``fraction`` is the
    share of the time limit used (sampling usually stops earlier, at the first polished
    feasible scene)."""
    values = {"round": rounds, "elapsed": round(elapsed, 3),
              "iterations": int(sum(s.qi_proposed for s in stats)),
              "best_neg_log_p": round(best_key[1], 3), "best_violations": best_key[0],
              "chains": len(stats)}
    for k, (s, temperature) in enumerate(zip(stats, temperatures)):
        values[f"acceptance_{k}"] = round(s.acceptance()["inner"], 3)
        values[f"structural_acceptance_{k}"] = round(s.acceptance()["structural"], 3)
        values[f"temperature_{k}"] = float(temperature)
    return Progress(f"round {rounds}: best -log P {best_key[1]:.1f}, {best_key[0]} "
                    f"violation(s)", min(1.0, elapsed / time_limit) if time_limit > 0 else None,
                    "sampling", values)


def run_tempering(ctx, grammar, factors, players, *, seed: int, chains: int,
                  time_limit: float, started: float, cancel=None,
                  progress: ProgressFn | None = None,
                  round_outer: int = 3, inner: int = 20, polish_rounds: int = 2,
                  first: Chain | None = None, processes: bool | None = None,
                  fresh=None, restart_after: int = 12,
                  max_rounds: int | None = None) -> TemperingResult:
    """Run the ladder until a feasible scene has been polished ``polish_rounds`` rounds, the
    time limit passes, ``max_rounds`` rounds have run (a budget that does not depend on the
    machine's load), or ``cancel`` fires. ``first`` is an already-running cold chain.

    ``fresh(rng) -> players`` makes a new bootstrapped start: when the best sample has not
    improved for ``restart_after`` rounds, the hottest chain restarts from one (a search
    restart; swaps then carry anything better down the ladder)."""
    # Over 80 lines on purpose: the parallel-tempering round loop (dispatch, collect, swap,
    # restart, stop) over shared chain handles; seeded plans must stay bit-identical.
    temps = ladder(chains)
    rng = np.random.default_rng([seed, 999])
    if processes is None:
        processes = use_processes(chains)
    handles = []
    hard_stop = False
    try:
        stop = (lambda: cancel is not None and cancel.cancelled)
        if processes:
            # the coldest chain keeps running here (in the master, which would otherwise
            # only wait); every hotter chain runs in its own process
            ctxmp = mp.get_context("fork")
            start_players = first.scene.players if first is not None else players
            for n, t in enumerate(temps):
                if n == 0:
                    handles.append(_LocalChain(first if first is not None else Chain(
                        ctx, grammar, factors, players, np.random.default_rng([seed, 0]),
                        temperature=t, inner=inner), stop))
                else:
                    handles.append(_ProcessChain(ctxmp, (ctx, grammar, factors, start_players,
                                                         seed, n, t, inner)))
        else:
            for n, t in enumerate(temps):
                if n == 0 and first is not None:
                    handles.append(_LocalChain(first, stop))
                else:
                    base = first.scene.players if first is not None else players
                    handles.append(_LocalChain(Chain(
                        ctx, grammar, factors, base, np.random.default_rng([seed, n]),
                        temperature=t, inner=inner), stop))
        best_key = first.best_key if first is not None else (10 ** 9, math.inf)
        best_players = first.best_players if first is not None else list(players)
        history: list[tuple[float, float, int]] = []
        rounds = 0
        feasible_rounds = 0
        swaps_p = swaps_a = 0
        stats = [None] * len(handles)
        stopped_by = "time limit"
        last_best, stale, restarts = best_key, 0, 0
        while True:
            for h in handles:                       # processes first, then the local chain
                if isinstance(h, _ProcessChain):
                    h.start_round(round_outer)
            for h in handles:
                if isinstance(h, _LocalChain):
                    h.start_round(round_outer)
            results = [None] * len(handles)
            pending = set(range(len(handles)))
            cancelled = False
            while pending:
                for n in sorted(pending):
                    if handles[n].poll(0.01):
                        results[n] = handles[n].result()
                        pending.discard(n)
                if cancel is not None and cancel.cancelled:
                    cancelled = True
                    if processes:
                        break
            if cancelled and pending:
                for out in results:                 # keep what the finished chains found
                    if out is not None and out[3] < best_key:
                        best_key, best_players = out[3], out[4]
                stopped_by = "cancelled"
                hard_stop = True
                break
            rounds += 1
            energies = []
            for n, (energy, viol, _pl, bkey, bpl, st) in enumerate(results):
                energies.append(energy)
                stats[n] = st
                if bkey < best_key:
                    best_key, best_players = bkey, bpl
            elapsed = time.perf_counter() - started
            history.append((elapsed, best_key[1], best_key[0]))
            # eq. 3.11 swaps between neighbours (even pairs, then odd pairs, alternating)
            for n in range(rounds % 2, len(handles) - 1, 2):
                swaps_p += 1
                d = (1.0 / temps[n] - 1.0 / temps[n + 1]) * (energies[n] - energies[n + 1])
                if d >= 0 or rng.random() < math.exp(d):
                    swaps_a += 1
                    pa, pb = results[n][2], results[n + 1][2]
                    handles[n].set_players(pb)
                    handles[n + 1].set_players(pa)
                    energies[n], energies[n + 1] = energies[n + 1], energies[n]
            if progress is not None:
                progress(round_progress(rounds, elapsed, time_limit, stats, best_key, temps))
            if best_key < last_best:
                last_best, stale = best_key, 0
            else:
                stale += 1
            if fresh is not None and len(handles) > 1 and stale >= restart_after \
                    and best_key[0] > 0:
                handles[-1].set_players(fresh(rng))
                restarts += 1
                stale = 0
            if best_key[0] == 0:
                feasible_rounds += 1
                if feasible_rounds > polish_rounds:
                    stopped_by = "feasible"
                    break
            if cancelled or (cancel is not None and cancel.cancelled):
                stopped_by = "cancelled"
                break
            if elapsed >= time_limit:
                break
            if max_rounds is not None and rounds >= max_rounds:
                stopped_by = "rounds"
                break
        return TemperingResult(
            best_players=best_players, best_key=best_key, rounds=rounds,
            iterations=int(sum(s.qi_proposed for s in stats if s is not None)),
            acceptance=[s.acceptance() for s in stats if s is not None], swaps_accepted=swaps_a,
            swaps_proposed=swaps_p, history=history, stopped_by=stopped_by,
            restarts=restarts)
    finally:
        for h in handles:
            h.close(now=hard_stop)
