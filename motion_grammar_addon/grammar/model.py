"""The grammar as data: symbols, productions and semantic rules (parse trees: ``tree``).

A :class:`Grammar` is built only by :mod:`.fileformat` (after full validation) and is treated as
immutable afterwards. Everything the parser, the derivation and the bootstrap need per grammar
(nullable set, FIRST sets, dotted-rule tables, shortest yields) is computed once here, so the
hot paths of the MCMC only index tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence, TypeVar

from . import earley
from .earley import EarleyTables
from .tree import ParseNode, Path

T = TypeVar("T")

ROLE_TARGETS = ("receiver", "opponent", "partner")
BUILTIN_TARGETS = ("rim",) + ROLE_TARGETS
RULE_KINDS = ("pos", "dir", "synch", "dist", "line")
AUTO_ROLE = "auto"          # a character's start symbol from its team (Grammar.start_for)


@dataclass(frozen=True)
class SemanticRule:
    """One semantic rule f_k attached to a terminal (thesis eqs. 3.1-3.5).

    ``targets``: what the rule refers to (``rim``, ``receiver``, ``opponent``, ``partner`` or a
    named scene object declared with ``objects``); ``line`` has two, the others one.
    ``dist``: ``comparison`` is ``"<"``, ``"<="``, ``">"``, ``">="`` for a one-sided bound or
    two of them joined by a space for a band (``"> <="`` = low < d <= high); ``low``/``high``
    are metres (None when unbounded). ``synch``: ``partner_terminals`` are the partner's
    terminals and ``offset`` the time offset in seconds (t_partner - t_self, eq. 3.3); when
    ``auto_offset`` is true the file said ``flight`` and the synthesiser estimates the offset
    (ball flight time), ``offset`` is then 0.
    """

    kind: str
    targets: tuple[str, ...]
    comparison: str | None = None
    low: float | None = None
    high: float | None = None
    partner_terminals: frozenset[str] = frozenset()
    offset: float = 0.0
    auto_offset: bool = False
    where: str = ""  # file:line:col of the rule in its grammar file, for messages

    def distance_ok(self, distance: float) -> bool:
        """f_dist of eq. 3.4 as a predicate: is ``distance`` (metres) inside the band?"""
        if self.kind != "dist":
            raise ValueError("distance_ok is only defined for dist rules")
        ops = (self.comparison or "").split()
        if len(ops) == 2:
            lo_op, hi_op = ops
            lo_ok = distance > self.low if lo_op == ">" else distance >= self.low
            hi_ok = distance < self.high if hi_op == "<" else distance <= self.high
            return lo_ok and hi_ok
        op = ops[0]
        if op in ("<", "<="):
            return distance < self.high if op == "<" else distance <= self.high
        return distance > self.low if op == ">" else distance >= self.low

    def describe(self) -> str:
        """The rule written back in grammar-file syntax."""
        if self.kind == "dist":
            parts = []
            ops = (self.comparison or "").split()
            if len(ops) == 2:
                parts = [f"{ops[0]} {_metres(self.low)}", f"{ops[1]} {_metres(self.high)}"]
            elif ops[0] in ("<", "<="):
                parts = [f"{ops[0]} {_metres(self.high)}"]
            else:
                parts = [f"{ops[0]} {_metres(self.low)}"]
            return f"dist({self.targets[0]}, {' and '.join(parts)})"
        if self.kind == "synch":
            terms = sorted(self.partner_terminals)
            term_text = terms[0] if len(terms) == 1 else "{" + ", ".join(terms) + "}"
            off = "flight" if self.auto_offset else f"{self.offset:g}s"
            return f"synch({self.targets[0]}, {term_text}, {off})"
        return f"{self.kind}({', '.join(self.targets)})"


def _metres(value: float | None) -> str:
    return f"{value:g}m"


@dataclass(frozen=True)
class Production:
    """``lhs -> rhs``; ``index`` is its position in ``Grammar.productions``."""

    index: int
    lhs: str
    rhs: tuple[str, ...]
    where: str = ""

    def __str__(self) -> str:
        return f"{self.lhs} -> {' '.join(self.rhs) if self.rhs else 'ε'}"


class Grammar:
    """A validated motion grammar. Build it with :func:`load_grammar`, not directly."""

    def __init__(self, *, name: str, source: str, terminals: Sequence[str],
                 nonterminals: Sequence[str], starts: dict[str, str],
                 productions: Sequence[Production], objects: Sequence[str],
                 rules: dict[tuple[str, str | None, int | None], list[SemanticRule]],
                 warnings: Sequence[str] = ()) -> None:
        self.name = name
        self.source = source
        self.terminals: tuple[str, ...] = tuple(terminals)
        self.nonterminals: tuple[str, ...] = tuple(nonterminals)
        self.starts: dict[str, str] = dict(starts)
        self.productions: tuple[Production, ...] = tuple(productions)
        self.objects: tuple[str, ...] = tuple(objects)
        self._rules = {k: tuple(v) for k, v in rules.items()}
        self.warnings: tuple[str, ...] = tuple(warnings)
        self._terminal_set = frozenset(self.terminals)
        self.by_lhs: dict[str, tuple[int, ...]] = {
            nt: tuple(p.index for p in self.productions if p.lhs == nt)
            for nt in self.nonterminals}
        self.nullable: frozenset[str] = self._compute_nullable()
        self.productive: frozenset[str] = self._compute_productive()
        self.min_size: dict[str, int] = self._compute_min_size()
        self.first: dict[str, frozenset[str]] = self._compute_first()
        self._cache: dict = {}  # per-grammar derived tables (derivation models, bootstrap)
        self.earley = EarleyTables(self)

    def cached(self, key: tuple, build: Callable[[], T]) -> T:
        """The table stored under ``key`` for this grammar, built once by ``build()``: the
        derivation models and bootstrap tables the sampler asks for again and again."""
        found = self._cache.get(key)
        if found is None:
            found = self._cache[key] = build()
        return found

    # ----- symbols -------------------------------------------------------------------------
    def is_terminal(self, symbol: str) -> bool:
        return symbol in self._terminal_set

    def start_symbol(self, start: str) -> str:
        """Accept a role (``offense``) or a start symbol (``S_A``); return the symbol."""
        from ..errors import GrammarError
        if start in self.starts:
            return self.starts[start]
        if start in self.starts.values():
            return start
        if start in self.by_lhs:
            return start
        choices = ", ".join(f"{r} ({s})" for r, s in self.starts.items())
        raise GrammarError(f"unknown start '{start}'", where=self.source,
                           hint=f"use one of: {choices}")

    def start_for(self, role: str | None, team: str | None = None) -> str:
        """The start symbol of a character: ``role`` (a role or symbol) when given and not
        ``auto``, else its team's start (a rig's ``mg_team``), else the grammar's first role."""
        role = (role or AUTO_ROLE).strip()
        if role != AUTO_ROLE:
            return self.start_symbol(role)
        if isinstance(team, str) and team in self.starts:
            return self.starts[team]
        return next(iter(self.starts.values()))

    def tree_from_list(self, data: list | str) -> ParseNode:
        """Rebuild a tree from ``ParseNode.to_list()`` output (plan@1 ``parse_tree``),
        resolving production indices; GrammarError if a node matches no production."""
        from ..errors import GrammarError
        if isinstance(data, str):
            if not self.is_terminal(data):
                raise GrammarError(f"'{data}' is not a terminal of grammar '{self.name}'",
                                   where="parse_tree")
            return ParseNode(data)
        if not data or not isinstance(data[0], str):
            raise GrammarError("a parse-tree node is [symbol, child, ...]", where="parse_tree")
        symbol, kids = data[0], [self.tree_from_list(c) for c in data[1:]]
        rhs = tuple(k.symbol for k in kids)
        for i in self.by_lhs.get(symbol, ()):
            if self.productions[i].rhs == rhs:
                return ParseNode(symbol, kids, i)
        raise GrammarError(f"no production {symbol} -> {' '.join(rhs) or 'ε'} in grammar "
                           f"'{self.name}'", where="parse_tree")

    def rules_for(self, terminal: str, parent: str | None = None,
                  production: int | None = None) -> list[SemanticRule]:
        """Semantic rules of ``terminal``: its global rules, plus those attached to it inside
        productions of ``parent`` (the appendix's dagger rules, e.g. ``run`` under
        ``Defense``), plus those attached inside the one ``production`` (an index into
        ``productions``) when it is given."""
        out = list(self._rules.get((terminal, None, None), ()))
        if production is not None:
            parent = self.productions[production].lhs
        if parent is not None:
            out.extend(self._rules.get((terminal, parent, None), ()))
        if production is not None:
            out.extend(self._rules.get((terminal, parent, production), ()))
        return out

    def leaf_rules(self, tree: ParseNode) -> list[list[SemanticRule]]:
        """The semantic rules of every action of ``tree``, in string order."""
        out: list[list[SemanticRule]] = []
        stack: list[tuple[ParseNode, ParseNode | None]] = [(tree, None)]
        while stack:
            node, parent = stack.pop()
            if node.production is None:
                out.append(self.rules_for(node.symbol, None if parent is None else parent.symbol,
                                          None if parent is None else parent.production))
            else:
                stack.extend((c, node) for c in reversed(node.children))
        return out

    @property
    def rule_table(self) -> dict[str, tuple[SemanticRule, ...]]:
        """Rules by scope, as written: ``pass``, ``run in Defense``, ``run in Defense -> run``."""
        out = {}
        for (terminal, parent, production), rules in self._rules.items():
            scope = (f" in {self.productions[production]}" if production is not None
                     else f" in {parent}" if parent else "")
            out[terminal + scope] = rules
        return out

    # ----- parsing (delegates to earley) -----------------------------------------------------
    def parse(self, tokens: Sequence[str], start: str) -> ParseNode | None:
        return earley.parse(self, tokens, self.start_symbol(start))

    def recognises(self, tokens: Sequence[str], start: str) -> bool:
        return earley.recognise(self, tokens, self.start_symbol(start))

    def suggest(self, prefix: Sequence[str], start: str) -> tuple[set[str], bool]:
        """(terminals that can follow ``prefix``, whether ``prefix`` is itself complete)."""
        return earley.suggest(self, prefix, self.start_symbol(start))

    def diagnose(self, tokens: Sequence[str], start: str):
        """A :class:`~.earley.ParseReport`: valid or not, and where and why it breaks."""
        return earley.diagnose(self, tokens, self.start_symbol(start))

    # ----- static analysis -----------------------------------------------------------------
    def _derives_from(self, seed) -> set[str]:
        """Least fixpoint: ``seed`` plus every nonterminal with a production whose right-hand
        side lies entirely in the set (nullable from the empty seed, productive from the
        terminals)."""
        found: set[str] = set(seed)
        changed = True
        while changed:
            changed = False
            for p in self.productions:
                if p.lhs not in found and all(s in found for s in p.rhs):
                    found.add(p.lhs)
                    changed = True
        return found

    def _compute_nullable(self) -> frozenset[str]:
        return frozenset(self._derives_from(()))

    def _compute_productive(self) -> frozenset[str]:
        prod = self._derives_from(self.terminals)
        return frozenset(s for s in prod if s not in self._terminal_set)

    def _compute_min_size(self) -> dict[str, int]:
        """Smallest parse-tree size (node count) per symbol; inf when non-productive."""
        size: dict[str, float] = {t: 1 for t in self.terminals}
        for nt in self.nonterminals:
            size[nt] = math.inf
        changed = True
        while changed:
            changed = False
            for p in self.productions:
                s = 1 + sum(size.get(x, math.inf) for x in p.rhs)
                if s < size[p.lhs]:
                    size[p.lhs] = s
                    changed = True
        return size  # type: ignore[return-value]

    def production_min_size(self, index: int) -> float:
        p = self.productions[index]
        return 1 + sum(self.min_size.get(x, math.inf) for x in p.rhs)

    def _compute_first(self) -> dict[str, frozenset[str]]:
        first: dict[str, set[str]] = {nt: set() for nt in self.nonterminals}
        changed = True
        while changed:
            changed = False
            for p in self.productions:
                acc = first[p.lhs]
                before = len(acc)
                for s in p.rhs:
                    if s in self._terminal_set:
                        acc.add(s)
                        break
                    acc |= first[s]
                    if s not in self.nullable:
                        break
                if len(acc) != before:
                    changed = True
        return {k: frozenset(v) for k, v in first.items()}

    def reachable_from(self, symbol: str) -> frozenset[str]:
        seen = {symbol}
        stack = [symbol]
        while stack:
            s = stack.pop()
            for i in self.by_lhs.get(s, ()):
                for x in self.productions[i].rhs:
                    if x not in seen:
                        seen.add(x)
                        stack.append(x)
        return frozenset(seen)

    def terminals_of(self, start: str) -> frozenset[str]:
        """Terminals that occur in some string of ``start`` (productive derivations only)."""
        sym = self.start_symbol(start)
        usable = self.productive | self._terminal_set
        seen = {sym}
        stack = [sym]
        while stack:
            s = stack.pop()
            for i in self.by_lhs.get(s, ()):
                rhs = self.productions[i].rhs
                if all(x in usable for x in rhs):
                    for x in rhs:
                        if x not in seen:
                            seen.add(x)
                            stack.append(x)
        return frozenset(s for s in seen if s in self._terminal_set)

    def __repr__(self) -> str:
        return (f"Grammar({self.name!r}: {len(self.nonterminals)} nonterminals, "
                f"{len(self.terminals)} terminals, starts={self.starts})")
