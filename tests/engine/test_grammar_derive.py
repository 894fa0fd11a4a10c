"""Derivation, Q_S regrowth, node errors (eq. 3.10), g_user (eq. 3.8) and bootstrapping."""

from __future__ import annotations

import itertools
import math
import random
from collections import Counter

import pytest

from motion_grammar_addon.errors import GrammarError
from motion_grammar_addon.grammar import (ParseNode, RolePattern, bootstrap, derivation_model,
                                          derive, feasible, g_user, load_grammar, node_errors,
                                          regrow, select_node, selection_log_prob)

from grammar_oracle import ORACLE, check_tree, encode, oracle_valid


@pytest.fixture(scope="module")
def bball():
    return load_grammar("basketball_appendix")


@pytest.mark.parametrize("start, target", [("offense", 5.0), ("offense", 12.0), ("offense", 30.0),
                                           ("defense", 4.0), ("defense", 15.0)])
def test_expected_length_is_controlled(bball, start, target):
    rnd = random.Random(7)
    model = derivation_model(bball, start, target)
    lengths = []
    for _ in range(3000):
        tree, log_p = model.derive(rnd)
        lengths.append(len(tree.leaves()))
    mean = sum(lengths) / len(lengths)
    assert abs(mean - target) < 0.12 * target, (mean, target)
    assert model.expected_lengths(model.theta)[bball.start_symbol(start)] == \
        pytest.approx(target, rel=1e-3)


def test_derived_strings_are_valid_and_log_prob_is_exact(bball):
    rnd = random.Random(1)
    model = derivation_model(bball, "S_A", 8.0)
    for _ in range(300):
        tree, log_p = model.derive(rnd)
        check_tree(bball, tree, "S_A", tree.leaves())
        assert oracle_valid(tree.leaves(), "S_A")
        assert model.log_prob(tree) == pytest.approx(log_p)
    # module-level wrapper uses the same cached model
    tree, log_p = derive(bball, "S_A", random.Random(3), 8.0)
    assert derivation_model(bball, "S_A", 8.0).log_prob(tree) == pytest.approx(log_p)


def test_proposal_probabilities_match_frequencies():
    carry = load_grammar("carry")
    model = derivation_model(carry, "S", 4.0)
    rnd = random.Random(11)
    counts: Counter = Counter()
    logp: dict = {}
    n = 20000
    for _ in range(n):
        tree, lp = model.derive(rnd)
        key = str(tree)
        counts[key] += 1
        logp[key] = lp
    for key, c in counts.most_common(5):
        expected = math.exp(logp[key]) * n
        assert abs(c - expected) < 5 * math.sqrt(expected) + 5, (key, c, expected)


def test_depth_cap_stops_runaway_recursion(bball):
    model = derivation_model(bball, "S_A", 400.0, max_depth=12)
    rnd = random.Random(2)
    for _ in range(200):
        tree, lp = model.derive(rnd)
        assert oracle_valid(tree.leaves(), "S_A")
        assert tree.depth() <= 12 + max(bball.min_size.values())
        assert model.log_prob(tree) == pytest.approx(lp)


def test_regrow_is_a_consistent_structural_jump(bball):
    rnd = random.Random(4)
    model = derivation_model(bball, "S_A", 10.0)
    for _ in range(300):
        tree, lp_tree = model.derive(rnd)
        paths = [p for p, n in tree.walk() if n.production is not None]
        path = rnd.choice(paths)
        new, lq_f, lq_r = model.regrow(tree, path, rnd)
        check_tree(bball, new, "S_A", new.leaves())
        assert oracle_valid(new.leaves(), "S_A")
        assert new.at(path).symbol == tree.at(path).symbol
        assert lq_f == pytest.approx(model.log_prob(new.at(path), len(path)))
        assert lq_r == pytest.approx(model.log_prob(tree.at(path), len(path)))
        # the proposal factorises: q(tree') / q(tree) == q(new subtree) / q(old subtree)
        assert model.log_prob(new) - lp_tree == pytest.approx(lq_f - lq_r)
        # untouched parts are shared, the old tree is unchanged
        assert tree.at(path) is not new.at(path)
        assert model.log_prob(tree) == pytest.approx(lp_tree)
    wrapped = regrow(bball, tree, (), random.Random(0), expected_length=10.0)
    assert wrapped[0].symbol == "S_A"
    leaf = tree.leaf_paths()[0] if tree.leaf_paths() else None
    if leaf is not None:
        with pytest.raises(ValueError):
            model.regrow(tree, leaf, rnd)


def test_node_errors_equation_3_10():
    x, y, z = ParseNode("x"), ParseNode("y"), ParseNode("z")
    b = ParseNode("B", [x, y], 1)
    e = ParseNode("E", [], 2)
    a = ParseNode("A", [b, z, e], 0)
    errs = node_errors(a, [4.0, 1.0, 8.0])
    eb = (4.0 * 1.0) ** (1 / 3)
    assert errs[(0,)] == pytest.approx(eb)
    assert errs[(2,)] == pytest.approx(1.0)  # ε node: empty product
    assert errs[()] == pytest.approx((eb * 8.0 * 1.0) ** (1 / 4))
    assert errs[(0, 0)] == pytest.approx(4.0) and errs[(1,)] == pytest.approx(8.0)
    # equal child errors e: the parent gets e^(n/(n+1)), a mixed parent less than its worst child
    same = node_errors(ParseNode("A", [ParseNode("x"), ParseNode("y")], 0), [9.0, 9.0])
    assert same[()] == pytest.approx(9.0 ** (2 / 3))
    assert node_errors(a, {(0, 0): 0.0, (0, 1): 2.0, (1,): 3.0})[()] == 0.0
    with pytest.raises(ValueError):
        node_errors(a, [1.0])


def test_select_node_is_proportional_to_error(bball):
    tree = bball.parse("run catch dribble shoot".split(), "offense")
    errs = node_errors(tree, [1.0, 5.0, 1.0, 1.0])
    rnd = random.Random(0)
    counts: Counter = Counter()
    for _ in range(6000):
        path, lp = select_node(tree, errs, rnd)
        counts[path] += 1
        assert lp == pytest.approx(selection_log_prob(tree, errs, path))
    total = sum(errs[p] for p, n in tree.walk() if n.production is not None)
    for path, c in counts.items():
        assert tree.at(path).production is not None
        assert c / 6000 == pytest.approx(errs[path] / total, abs=0.02)


def test_g_user_equation_3_8():
    pat = RolePattern.parse("(walk|run)* catch dribble* shoot")
    assert [sorted(e.symbols) for e in pat.elements] == [["run", "walk"], ["catch"],
                                                          ["dribble"], ["shoot"]]
    assert [e.star for e in pat.elements] == [True, False, True, False]
    assert len(pat) == 4
    assert g_user(pat, "run catch dribble dribble shoot".split()) == 0
    assert g_user(pat, "walk idle catch pivot_left dribble pass shoot".split()) == 0
    assert g_user(pat, "catch shoot".split()) == 2
    assert g_user(pat, []) == 4
    assert g_user("catch", ["hold"]) == 1
    rnd = random.Random(3)
    alphabet = ["a", "b", "c"]
    for _ in range(300):
        tokens = [rnd.choice(alphabet) for _ in range(rnd.randrange(0, 7))]
        elems = [frozenset(rnd.sample(alphabet, rnd.randrange(1, 3))) for _ in range(rnd.randrange(1, 4))]
        pattern = RolePattern.of([tuple(e) for e in elems])
        best = 0
        for k in range(len(elems), 0, -1):  # brute force: largest k-subsequence matching
            if any(all(tokens[i] in elems[j] for i, j in zip(idx, js))
                   for idx in itertools.combinations(range(len(tokens)), k)
                   for js in itertools.combinations(range(len(elems)), k)):
                best = k
                break
        assert g_user(pattern, tokens) == len(elems) - best


@pytest.mark.parametrize("text", ["(walk|", "walk )", "(walk||run)", "walk * *", "wa-lk"])
def test_bad_patterns_are_reported(text):
    with pytest.raises(GrammarError):
        RolePattern.parse(text)


REAL_PLAYS = {
    "offense": ["(walk|run)* catch dribble* shoot", "walk catch pass run catch pivot_left layup",
                "screen walk", "hold pass screen run catch dribble dribble shoot",
                "feint run catch fake_shot dribble pass walk", "(walk|run)* hold pass",
                "catch pivot_right fake_shot fake_shot dribble layup", ""],
    "defense": ["guard* block", "(run|walk)* push guard", "guard"],
}


@pytest.mark.parametrize("start", ["offense", "defense"])
def test_bootstrap_real_plays(bball, start):
    rnd = random.Random(9)
    for text in REAL_PLAYS[start]:
        pattern = RolePattern.parse(text)
        for _ in range(5):
            tree = bootstrap(bball, start, pattern, rnd)
            symbol = bball.start_symbol(start)
            check_tree(bball, tree, symbol, tree.leaves())
            assert oracle_valid(tree.leaves(), symbol)
            assert g_user(pattern, tree.leaves()) == 0


def test_bootstrap_infeasible_names_the_element(bball):
    with pytest.raises(GrammarError) as info:
        bootstrap(bball, "defense", "guard* shoot", random.Random(0))
    assert "element 2" in info.value.message and "shoot" in info.value.message
    assert info.value.where == "pattern:8"
    with pytest.raises(GrammarError) as info:
        bootstrap(bball, "offense", "catch layup pass", random.Random(0))
    assert "element 3" in info.value.message and "pass" in info.value.message
    with pytest.raises(GrammarError, match="dunk is not a terminal"):
        bootstrap(bball, "offense", "catch dunk", random.Random(0))


def _short_strings(grammar, start, max_len):
    """All valid strings up to max_len, enumerated through the regex oracle's viable prefixes."""
    out = []
    frontier = [[]]
    while frontier:
        nxt = []
        for prefix in frontier:
            if ORACLE[start].fullmatch(encode(prefix)):
                out.append(prefix)
            if len(prefix) < max_len:
                nxt.extend(prefix + [t] for t in grammar.terminals
                           if ORACLE[start].fullmatch(encode(prefix + [t]), partial=True))
        frontier = nxt
    return out


def test_bootstrap_is_exact_on_random_patterns(bball):
    shorts = _short_strings(bball, "S_A", 6)
    assert len(shorts) > 1000
    rnd = random.Random(5)
    terms = sorted(bball.terminals_of("offense"))
    n_feasible = n_infeasible = 0
    for _ in range(250):
        k = rnd.randrange(1, 4)
        pattern = RolePattern.of([tuple(rnd.sample(terms, rnd.choice([1, 1, 2]))) for _ in range(k)])
        witness = any(g_user(pattern, s) == 0 for s in shorts)
        if feasible(bball, "offense", pattern):
            n_feasible += 1
            tree = bootstrap(bball, "offense", pattern, rnd)
            assert oracle_valid(tree.leaves(), "S_A") and g_user(pattern, tree.leaves()) == 0
        else:
            n_infeasible += 1
            assert not witness, str(pattern)
            with pytest.raises(GrammarError):
                bootstrap(bball, "offense", pattern, rnd)
    assert n_feasible > 50 and n_infeasible > 20


def test_bootstrap_carry():
    carry = load_grammar("carry")
    tree = bootstrap(carry, "actor", "walk* pickup carry carry putdown walk", random.Random(0))
    assert tree.leaves() == ["walk", "pickup", "carry", "carry", "putdown", "walk"]
    with pytest.raises(GrammarError, match="element 2"):
        bootstrap(carry, "actor", "putdown pickup", random.Random(0))


def test_tree_list_round_trip_and_leaf_contexts(bball):
    rnd = random.Random(8)
    model = derivation_model(bball, "S_D", 6.0)
    for _ in range(50):
        tree, _ = model.derive(rnd)
        again = bball.tree_from_list(tree.to_list())
        assert str(again) == str(tree) and again.production == tree.production
        contexts = tree.leaf_contexts()
        assert [t for t, _ in contexts] == tree.leaves()
        assert all(parent == "Defense" for _, parent in contexts)
        assert all(len(bball.rules_for(t, p)) == 2 for t, p in contexts if t in ("run", "walk"))
    with pytest.raises(GrammarError, match="no production"):
        bball.tree_from_list(["S_D", "guard"])


def test_bootstrap_every_role_of_the_shipped_plays(bball, repo_root):
    tactics = pytest.importorskip("motion_grammar_addon.tactics")
    plays = sorted((repo_root / "motion_grammar_addon" / "data" / "plays").glob("*.json"))
    if not plays:
        pytest.skip("no shipped plays")
    rnd = random.Random(0)
    roles = 0
    for path in plays:
        analysis = tactics.analyse(tactics.load_diagram(path), bball)
        for pid, pattern in analysis.patterns.items():
            symbol = analysis.starts[pid]
            tree = bootstrap(bball, symbol, pattern, rnd)
            check_tree(bball, tree, symbol, tree.leaves())
            assert g_user(pattern, tree.leaves()) == 0, (path.name, pid, str(pattern))
            roles += 1
    assert roles >= 20


def test_q_s_metropolis_hastings_samples_the_target():
    """MH with regrow + error-proportional node choice reaches the exact target distribution:
    on carry strings walk^a pickup carry^b putdown walk^c (one tree each) with
    pi ∝ exp(-lam * length), P(length = L) ∝ C(L, 2) exp(-lam * L)."""
    carry = load_grammar("carry")
    model = derivation_model(carry, "S", 6.0)
    lam = 0.6
    rnd = random.Random(12)
    tree = carry.parse(["pickup", "putdown"], "S")
    counts: Counter = Counter()
    steps = 30000

    def errors_of(t):
        return node_errors(t, [1.0] * len(t.leaves()))

    errs = errors_of(tree)
    for step in range(steps):
        path, log_sel = select_node(tree, errs, rnd)
        new, lqf, lqr = model.regrow(tree, path, rnd)
        new_errs = errors_of(new)
        log_sel_back = selection_log_prob(new, new_errs, path)
        log_a = (-lam * len(new.leaves()) + lam * len(tree.leaves())
                 + lqr + log_sel_back - lqf - log_sel)
        if log_a >= 0 or rnd.random() < math.exp(log_a):
            tree, errs = new, new_errs
        if step >= 2000:
            counts[len(tree.leaves())] += 1
    total = sum(counts.values())
    weights = {n: math.comb(n, 2) * math.exp(-lam * n) for n in range(2, 60)}
    z = sum(weights.values())
    for n in range(2, 9):
        expected = weights[n] / z
        assert counts[n] / total == pytest.approx(expected, abs=0.025), (n, counts[n] / total, expected)
