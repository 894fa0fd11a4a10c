"""Earley parser and suggestion against independent oracles.

The appendix language is regular: the oracle below is a regular expression written by hand
from the appendix productions (not from our grammar file), decided with the ``regex`` module
(partial matching gives the viable prefixes for the suggestion check). NLTK's Earley chart
parser (test-only dependency) is a second, independent CFG oracle.
"""

from __future__ import annotations

import random

import pytest
from grammar_oracle import (CARRY_CODE, CARRY_ORACLE, check_tree, encode, oracle_next,
                            oracle_valid, oracle_viable, sample_strings)

from motion_grammar_addon.grammar import Grammar, derivation_model, load_grammar


@pytest.fixture(scope="module")
def bball() -> Grammar:
    return load_grammar("basketball_appendix")


@pytest.mark.parametrize("start", ["S_A", "S_D"])
def test_recognition_and_trees_match_regex_oracle(bball, start):
    strings = sample_strings(bball, start, seed=11, n_valid=500, n_mut=500, n_random=400)
    n_valid = n_invalid = 0
    for tokens in strings:
        expected = oracle_valid(tokens, start)
        tree = bball.parse(tokens, start)
        assert (tree is not None) == expected, tokens
        assert bball.recognises(tokens, start) == expected, tokens
        if expected:
            n_valid += 1
            check_tree(bball, tree, start, tokens)
        else:
            n_invalid += 1
    assert n_valid >= 500 and n_invalid >= 300 and n_valid + n_invalid >= 1000


@pytest.mark.parametrize("start", ["S_A", "S_D"])
def test_suggestion_exact_against_oracle(bball, start):
    rnd = random.Random(5)
    strings = sample_strings(bball, start, seed=3, n_valid=300, n_mut=200, n_random=100)
    checked = 0
    for tokens in strings:
        cut = rnd.randrange(len(tokens) + 1)
        prefix = tokens[:cut]
        nxt, complete = bball.suggest(prefix, start)
        if not oracle_viable(prefix, start):
            assert nxt == set() and complete is False, prefix
            continue
        assert nxt == oracle_next(prefix, start, bball.terminals), prefix
        assert complete == oracle_valid(prefix, start), prefix
        checked += 1
    assert checked >= 400


def test_suggestion_after_catch_includes_terminals_past_nullables(bball):
    # NLTK's stock chart gives only 'pass' here (it does not predict past the end).
    nxt, complete = bball.suggest(["catch"], "offense")
    assert nxt == {"pivot_left", "pivot_right", "dribble", "pass", "shoot", "layup"}
    assert complete is False
    nxt, complete = bball.suggest([], "offense")
    assert nxt == {"run", "walk", "idle", "screen", "hold", "catch", "feint"}
    assert complete is True  # S_A -> Attacks -> ε


def test_carry_grammar_against_oracle():
    carry = load_grammar("carry")
    for tokens in sample_strings(carry, "S", seed=2, n_valid=300, n_mut=300, n_random=400):
        expected = CARRY_ORACLE.fullmatch(encode(tokens, CARRY_CODE)) is not None
        tree = carry.parse(tokens, "actor")
        assert (tree is not None) == expected, tokens
        if tree is not None:
            check_tree(carry, tree, "S", tokens)
        if CARRY_ORACLE.fullmatch(encode(tokens, CARRY_CODE), partial=True):
            nxt, complete = carry.suggest(tokens, "actor")
            assert nxt == oracle_next(tokens, "S", carry.terminals, {"S": CARRY_ORACLE},
                                      CARRY_CODE)
            assert complete == expected


def _nltk_parser(grammar: Grammar, start: str):
    nltk = pytest.importorskip("nltk")
    from nltk.grammar import CFG, Nonterminal, Production
    prods = [Production(Nonterminal(p.lhs),
                        [s if grammar.is_terminal(s) else Nonterminal(s) for s in p.rhs])
             for p in grammar.productions]
    return nltk.parse.EarleyChartParser(CFG(Nonterminal(start), prods))


def nltk_recognises(parser, tokens) -> bool:
    """Complete edges of the start symbol over the whole input (no tree enumeration)."""
    chart = parser.chart_parse(list(tokens))
    start = parser.grammar().start()
    return any(True for _ in chart.select(start=0, end=len(tokens), is_complete=True, lhs=start))


@pytest.mark.parametrize("start", ["S_A", "S_D"])
def test_recognition_matches_nltk_earley(bball, start):
    parser = _nltk_parser(bball, start)
    strings = sample_strings(bball, start, seed=23, n_valid=120, n_mut=120, n_random=60)
    agree = 0
    for tokens in strings:
        theirs = nltk_recognises(parser, tokens)
        assert bball.recognises(tokens, start) == theirs, tokens
        agree += 1
    assert agree == 300


def test_long_string_parses_with_a_tree(bball):
    tokens = (["run", "walk"] * 20 + ["catch", "pivot_left", "fake_shot", "dribble"]
              + ["dribble"] * 30 + ["pivot_right", "pass", "screen", "hold", "layup"])
    tree = bball.parse(tokens, "offense")
    assert tree is not None
    check_tree(bball, tree, "S_A", tokens)
    bad = tokens[:50] + ["guard"] + tokens[50:]
    report = bball.diagnose(bad, "offense")
    assert not report.valid and report.fail_index == 50
    assert "dribble" in report.expected


def test_diagnose_names_the_break(bball):
    r = bball.diagnose(["run", "catch", "walk"], "offense")
    assert not r.valid and r.fail_index == 2
    assert r.expected == {"pivot_left", "pivot_right", "dribble", "pass", "shoot", "layup"}
    assert "action 3 'walk'" in r.message()
    r = bball.diagnose(["run", "catch"], "offense")
    assert not r.valid and r.fail_index == 2 and "incomplete" in r.message()
    r = bball.diagnose(["run", "jump"], "offense")
    assert r.unknown == ("jump",) and "not a terminal" in r.message()
    r = bball.diagnose(["guard", "block"], "defense")
    assert r.valid and r.tree is not None


def test_empty_productions_and_cycles_general_grammar():
    from motion_grammar_addon.grammar import load_grammar_text
    g = load_grammar_text("""
terminals a b
start x S
S -> A S B | A | ε
A -> B | a | ε
B -> A | b
""")
    # ε, unit cycles (A -> B -> A) and nullable recursion; NLTK's chart is the reference
    parser = _nltk_parser(g, "S")
    rnd = random.Random(1)
    for _ in range(150):
        tokens = [rnd.choice("ab") for _ in range(rnd.randrange(0, 7))]
        tokens = ["a" if c == "a" else "b" for c in tokens]
        theirs = nltk_recognises(parser, tokens)
        tree = g.parse(tokens, "x")
        assert (tree is not None) == theirs
        if tree is not None:
            check_tree(g, tree, "S", tokens)


def test_long_strings_through_leo_chains(bball):
    """Long right-recursive lists (Leo's optimisation skips their chain completions): trees
    must still be complete and correct, and recognition must match the oracle."""
    rnd = random.Random(21)
    model = derivation_model(bball, "S_A", 80.0)
    checked = 0
    while checked < 40:
        tokens = model.derive(rnd)[0].leaves()
        if len(tokens) < 40:
            continue
        tree = bball.parse(tokens, "S_A")
        check_tree(bball, tree, "S_A", tokens)
        bad = list(tokens)
        k = rnd.randrange(len(bad))
        bad[k] = rnd.choice(bball.terminals)
        assert bball.recognises(bad, "S_A") == oracle_valid(bad, "S_A")
        nxt, complete = bball.suggest(tokens[:k], "S_A")
        assert nxt == oracle_next(tokens[:k], "S_A", bball.terminals)
        checked += 1
    tokens = ["run"] * 600 + ["catch"] + ["dribble"] * 600 + ["pivot_left"] * 3 + ["layup"]
    check_tree(bball, bball.parse(tokens, "S_A"), "S_A", tokens)


def test_right_recursion_with_nullable_tails_matches_nltk():
    from motion_grammar_addon.grammar import load_grammar_text
    g = load_grammar_text("""
terminals a b c
start x S
S -> a S | B | c S C
B -> ε | b B
C -> ε | c
""")
    parser = _nltk_parser(g, "S")
    rnd = random.Random(4)
    for _ in range(200):
        tokens = [rnd.choice("abc") for _ in range(rnd.randrange(0, 12))]
        theirs = nltk_recognises(parser, tokens)
        tree = g.parse(tokens, "x")
        assert (tree is not None) == theirs, tokens
        if tree is not None:
            check_tree(g, tree, "S", tokens)
        assert g.suggest(tokens, "x")[1] == theirs


def test_continuations_and_start_for_a_character():
    """What the Grammar panel offers after an armature's strips, and which start symbol a rig
    of a team checks against (the panel's 'auto' role)."""
    from motion_grammar_addon.grammar import load_grammar
    g = load_grammar("basketball")
    offense = g.start_for("auto", "offense")
    assert offense == g.starts["offense"] and g.start_for("defense") == g.starts["defense"]
    assert g.start_for(None, "no such team") == next(iter(g.starts.values()))
    assert g.start_for(" S_A ", "defense") == "S_A"          # a symbol named by the user wins
    valid = g.diagnose(["run", "catch"], offense)
    assert valid.valid and valid.continuations == valid.next and "shoot" in valid.continuations
    partial = g.diagnose(["run", "catch", "pass"], offense)   # a passer must move on
    assert not partial.valid and not partial.broken
    assert partial.continuations == partial.expected and "run" in partial.continuations
    broken = g.diagnose(["shoot", "catch", "run"], offense)
    assert broken.broken and broken.continuations == frozenset() and broken.expected
