"""Grammar engine speed: Earley parse of 100-symbol strings (goal < 20 ms), suggestion,
derivation, regrow and bootstrap; with NLTK's EarleyChartParser on the same strings as the
baseline in the same run.

    nice .venv/bin/python bench/bench_grammar.py
"""

from __future__ import annotations

import random
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motion_grammar_addon.grammar import (bootstrap, derivation_model, load_grammar,  # noqa: E402
                                          node_errors, select_node)


def strings_of_length(grammar, start, length, count, seed):
    rnd = random.Random(seed)
    model = derivation_model(grammar, start, float(length))
    out = []
    while len(out) < count:
        tokens = model.derive(rnd)[0].leaves()
        if len(tokens) == length:
            out.append(tokens)
    return out


def timed(fn, repeat, clock=time.perf_counter):
    times = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return statistics.median(times), max(times)


def main() -> None:
    g = load_grammar("basketball")
    strings = strings_of_length(g, "S_A", 100, 10, seed=1)
    ours = [timed(lambda s=s: g.parse(s, "S_A"), 5) for s in strings]
    ours_med = statistics.median(m for m, _ in ours)
    ours_max = max(x for _, x in ours)
    ours_cpu = statistics.median(
        timed(lambda s=s: g.parse(s, "S_A"), 5, time.process_time)[0] for s in strings)
    print(f"own Earley parse+tree, 100 symbols: median {ours_med * 1e3:.2f} ms wall "
          f"({ours_cpu * 1e3:.2f} ms CPU), worst {ours_max * 1e3:.2f} ms wall (goal < 20 ms; "
          f"wall times include waiting for a shared core)")
    lists = {"98 x run + catch shoot": ["run"] * 98 + ["catch", "shoot"],
             "catch + 98 x dribble + shoot": ["catch"] + ["dribble"] * 98 + ["shoot"]}
    for what, tokens in lists.items():
        med, worst = timed(lambda t=tokens: g.parse(t, "S_A"), 5)
        cpu, _ = timed(lambda t=tokens: g.parse(t, "S_A"), 5, time.process_time)
        print(f"own Earley parse+tree, {what} (long right recursion: Leo's "
              f"optimisation keeps it linear): median {med * 1e3:.2f} ms wall, {cpu * 1e3:.2f} ms CPU, "
              f"worst {worst * 1e3:.2f} ms wall")
    long = ["run"] * 1000 + ["catch"] + ["dribble"] * 1000 + ["shoot"]
    cpu, _ = timed(lambda: g.parse(long, "S_A"), 3, time.process_time)
    print(f"own Earley parse+tree, 2002 symbols: {cpu * 1e3:.1f} ms CPU")
    rec = statistics.median(timed(lambda s=s: g.recognises(s, "S_A"), 5)[0] for s in strings)
    print(f"own Earley recognise, 100 symbols: median {rec * 1e3:.2f} ms")
    try:
        import nltk
        from nltk.grammar import CFG, Nonterminal, Production
        prods = [Production(Nonterminal(p.lhs),
                            [s if g.is_terminal(s) else Nonterminal(s) for s in p.rhs])
                 for p in g.productions]
        parser = nltk.parse.EarleyChartParser(CFG(Nonterminal("S_A"), prods))
        theirs = statistics.median(
            timed(lambda s=s: next(iter(parser.parse(s))), 3)[0] for s in strings)
        theirs_cpu = statistics.median(
            timed(lambda s=s: next(iter(parser.parse(s))), 3, time.process_time)[0]
            for s in strings)
        print(f"nltk EarleyChartParser, 100 symbols: median {theirs * 1e3:.2f} ms wall "
              f"({theirs_cpu * 1e3:.2f} ms CPU); ratio nltk/own = {theirs / ours_med:.1f}x wall, "
              f"{theirs_cpu / ours_cpu:.1f}x CPU")
    except ImportError:
        print("nltk not installed: no baseline")
    sug = statistics.median(timed(lambda s=s: g.suggest(s[:60], "S_A"), 5)[0] for s in strings)
    print(f"suggest after 60 symbols: median {sug * 1e3:.2f} ms")

    rnd = random.Random(0)
    model = derivation_model(g, "S_A", 12.0)
    t0 = time.perf_counter()
    trees = [model.derive(rnd)[0] for _ in range(2000)]
    dt = time.perf_counter() - t0
    print(f"derive (expected length 12): {dt / 2000 * 1e6:.0f} us per tree")
    t0 = time.perf_counter()
    n = 0
    for tree in trees[:1000]:
        errs = node_errors(tree, [1.0 + rnd.random() for _ in tree.leaves()])
        path, _ = select_node(tree, errs, rnd)
        model.regrow(tree, path, rnd)
        n += 1
    dt = time.perf_counter() - t0
    print(f"node_errors + select_node + regrow: {dt / n * 1e6:.0f} us per move")
    patterns = ["(walk|run)* catch dribble* shoot", "walk catch pass run catch pivot_left layup",
                "screen walk catch dribble dribble pass", "feint run catch fake_shot dribble shoot"]
    for pat in patterns:
        fresh = load_grammar("basketball")  # no cached tables: the cold cost
        t0 = time.perf_counter()
        bootstrap(fresh, "offense", pat, rnd)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        bootstrap(fresh, "offense", pat, rnd)
        warm = time.perf_counter() - t0
        print(f"bootstrap '{pat}': cold {cold * 1e3:.2f} ms, warm {warm * 1e3:.2f} ms "
              f"(goal < 50 ms)")


if __name__ == "__main__":
    main()
