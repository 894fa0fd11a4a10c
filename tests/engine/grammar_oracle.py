"""Independent oracles for the grammar tests: the appendix language as a regular expression.

Written by hand from the thesis appendix productions (not from our grammar file) and decided
with the ``regex`` module, whose partial matching gives the viable prefixes for suggestion.
"""

from __future__ import annotations

import random

import regex

from motion_grammar_addon.grammar import Grammar, ParseNode, derivation_model

CODE = {"run": "r", "walk": "w", "idle": "i", "screen": "s", "hold": "h", "catch": "c",
        "feint": "f", "pivot_left": "L", "pivot_right": "R", "dribble": "d", "pass": "p",
        "shoot": "S", "layup": "y", "fake_shot": "F", "guard": "g", "block": "b", "push": "u"}
_MOVE = "[rwis]"
_CATCH = "(?:h|c|fr*c)"
_PIVOT = "(?:L+F*|R+F*)?"
_DRIBBLE = f"(?:d+{_PIVOT})?"
_BALL = f"(?:{_CATCH}{_PIVOT}{_DRIBBLE})"
_ATTACKS = f"(?:{_BALL}p{_MOVE}+)*(?:{_BALL}[Sy])?"
ORACLE = {"S_A": regex.compile(f"{_MOVE}*{_ATTACKS}"), "S_D": regex.compile("[rwgbu]+")}
CARRY_CODE = {"walk": "w", "pickup": "k", "carry": "c", "putdown": "d"}
CARRY_ORACLE = regex.compile("w*kc*dw*")


def encode(tokens, code=CODE) -> str:
    return "".join(code[t] for t in tokens)


def oracle_valid(tokens, start, oracle=ORACLE, code=CODE) -> bool:
    return oracle[start].fullmatch(encode(tokens, code)) is not None


def oracle_viable(tokens, start, oracle=ORACLE, code=CODE) -> bool:
    return oracle[start].fullmatch(encode(tokens, code), partial=True) is not None


def oracle_next(tokens, start, terminals, oracle=ORACLE, code=CODE) -> set[str]:
    return {t for t in terminals if oracle_viable(list(tokens) + [t], start, oracle, code)}


def check_tree(grammar: Grammar, tree: ParseNode, start: str, tokens) -> None:
    assert tree.symbol == start
    assert tree.leaves() == list(tokens)
    for _, node in tree.walk():
        if node.production is None:
            assert grammar.is_terminal(node.symbol)
        else:
            prod = grammar.productions[node.production]
            assert prod.lhs == node.symbol
            assert tuple(c.symbol for c in node.children) == prod.rhs


def sample_strings(grammar: Grammar, start: str, seed: int, n_valid: int, n_mut: int,
                   n_random: int) -> list[list[str]]:
    rnd = random.Random(seed)
    terms = list(grammar.terminals)
    model = derivation_model(grammar, start, 6.0)
    valid = [model.derive(rnd)[0].leaves() for _ in range(n_valid)]
    out = [list(v) for v in valid]
    for _ in range(n_mut):
        s = list(rnd.choice(valid))
        op = rnd.randrange(3)
        k = rnd.randrange(len(s) + 1)
        if op == 0:
            s.insert(k, rnd.choice(terms))
        elif op == 1 and s:
            s.pop(min(k, len(s) - 1))
        elif s:
            s[min(k, len(s) - 1)] = rnd.choice(terms)
        out.append(s)
    for _ in range(n_random):
        out.append([rnd.choice(terms) for _ in range(rnd.randrange(0, 9))])
    return out
