"""Own Earley parser (pure Python, no NLTK at run time): recognition, parse trees, suggestion.

Empty productions are handled with the Aycock-Horspool fix: when the predictor meets a
nullable nonterminal after the dot it also advances the dot over it, so completions of empty
spans never need to revisit a column. The predictor also runs on the last column, which makes
the next-terminal suggestion exact (it includes terminals reachable through nullable symbols).

Right recursion (``Moves -> Move Moves``, ``Dribbles -> dribble Dribbles``) would make the
chart quadratic in the list length; Leo's optimisation jumps straight to the top of a
deterministic right-recursive chain, so lists parse in linear time. The skipped completions are
recovered on demand (``Chart.implied``) for the columns the tree extraction looks at.

Items are plain ints ``dotted_rule * stride + origin`` (stride = n + 1): advancing the dot is
``item + stride``, which keeps the inner loop to a few integer operations.
"""

from __future__ import annotations

import bisect
import itertools
import math
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterable, Sequence

from .tree import ParseNode

if TYPE_CHECKING:
    from .model import Grammar

_COMPLETE, _TERMINAL, _NONTERMINAL = 0, 1, 2


class EarleyTables:
    """Dotted-rule tables of one grammar, built once."""

    def __init__(self, grammar: "Grammar") -> None:
        self.grammar = grammar
        base: list[int] = []
        nxt: list[str | None] = []
        kind: list[int] = []
        lhs: list[str] = []
        prod: list[int] = []
        dot: list[int] = []
        for p in grammar.productions:
            base.append(len(nxt))
            for k in range(len(p.rhs) + 1):
                sym = p.rhs[k] if k < len(p.rhs) else None
                nxt.append(sym)
                kind.append(_COMPLETE if sym is None else
                            _TERMINAL if grammar.is_terminal(sym) else _NONTERMINAL)
                lhs.append(p.lhs)
                prod.append(p.index)
                dot.append(k)
        self.base = tuple(base)
        self.next = tuple(nxt)
        self.kind = tuple(kind)
        self.lhs = tuple(lhs)
        self.prod = tuple(prod)
        self.dot = tuple(dot)
        self.init = {nt: tuple(base[i] for i in grammar.by_lhs[nt]) for nt in grammar.nonterminals}
        # completed dotted rules whose last symbol is a nonterminal: only these can be skipped
        # inside a Leo chain
        self.leo_able = tuple(kind[d] == _COMPLETE and dot[d] > 0 and kind[d - 1] == _NONTERMINAL
                              for d in range(len(nxt)))
        self.leo_lhs = frozenset(lhs[d] for d in range(len(nxt)) if self.leo_able[d])
        self.nullable = grammar.nullable
        self.empty_trees = self._empty_trees(grammar)

    @staticmethod
    def _empty_trees(grammar: "Grammar") -> dict[str, ParseNode]:
        """The smallest parse tree with an empty yield, per nullable nonterminal."""
        best: dict[str, tuple[float, int]] = {nt: (math.inf, -1) for nt in grammar.nullable}
        changed = True
        while changed:
            changed = False
            for p in grammar.productions:
                if p.lhs in best and all(s in best for s in p.rhs):
                    size = 1 + sum(best[s][0] for s in p.rhs)
                    if size < best[p.lhs][0]:
                        best[p.lhs] = (size, p.index)
                        changed = True

        def build(sym: str) -> ParseNode:
            index = best[sym][1]
            return ParseNode(sym, [build(s) for s in grammar.productions[index].rhs], index)

        return {nt: build(nt) for nt in best}


@dataclass
class Chart:
    """The Earley chart of one token string from one start symbol.

    With Leo's optimisation the completions inside a deterministic right-recursive chain are
    not stored; ``has_item``/``origins`` add them back on demand (only for the columns that a
    caller asks about), walking the chain links recorded while parsing.
    """

    tokens: tuple[str, ...]
    start: str
    stride: int
    columns: list[set[int]]
    completed: list[dict[str, list[int]]]
    terminals_next: list[set[str]]
    broke_at: int | None  # first token index that no item could scan (None = all scanned)
    leo_links: list[dict[str, int]] = field(default_factory=list)
    leo_used: list[list[tuple[int, int, str]]] = field(default_factory=list)
    _implied: dict[int, tuple[set[int], dict[str, set[int]]]] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.tokens)

    def implied(self, j: int) -> tuple[set[int], dict[str, set[int]]]:
        """Items and completions (symbol -> origins) of column j skipped by Leo chains."""
        hit = self._implied.get(j)
        if hit is not None:
            return hit
        items: set[int] = set()
        done: dict[str, set[int]] = {}
        stride = self.stride
        for top, origin, sym in (self.leo_used[j] if j < len(self.leo_used) else ()):
            ci, ca = origin, sym
            for _ in range(len(self.columns) + len(self._lhs) + 8):  # a chain is finite
                w = self.leo_links[ci].get(ca)
                if w is None:
                    break
                full = w + stride
                if full == top:
                    break
                items.add(full)
                dr = w // stride
                k = w - dr * stride
                lhs = self._lhs[dr]
                done.setdefault(lhs, set()).add(k)
                ci, ca = k, lhs
        self._implied[j] = (items, done)
        return items, done

    _lhs: tuple[str, ...] = ()
    _leo_able: tuple[bool, ...] = ()
    _leo_lhs: frozenset[str] = frozenset()

    def has_item(self, j: int, item: int) -> bool:
        """Membership of an item whose dot is not at the end (never skipped by Leo)."""
        return item in self.columns[j]

    def has_complete(self, j: int, item: int) -> bool:
        """Membership of a completed item, including those a Leo chain skipped."""
        if item in self.columns[j]:
            return True
        return self._leo_able[item // self.stride] and item in self.implied(j)[0]

    def origins(self, j: int, sym: str) -> set[int]:
        out = set(self.completed[j].get(sym, ()))
        if sym not in self._leo_lhs:
            return out
        extra = self.implied(j)[1].get(sym)
        return out | extra if extra else out

    def complete(self, tables: EarleyTables | None = None) -> bool:
        if self.broke_at is not None:
            return False
        return 0 in self.origins(self.n, self.start)


@dataclass
class _ChartColumns:
    """What ``build_chart`` accumulates, one entry per column (the chart's raw material)."""

    completed: list[dict[str, list[int]]] = field(default_factory=list)
    columns: list[set[int]] = field(default_factory=list)
    waiting: list[dict[str, list[int]]] = field(default_factory=list)   # symbol -> items
    terminals_next: list[set[str]] = field(default_factory=list)
    leo_links: list[dict[str, int]] = field(default_factory=list)   # symbol -> penultimate item
    leo_tops: list[dict[str, int | None]] = field(default_factory=list)  # symbol -> chain top
    leo_used: list[list[tuple[int, int, str]]] = field(default_factory=list)


def _leo_finder(tables: EarleyTables, stride: int, cols: _ChartColumns):
    """``leo(i, sym)``: the topmost completed item of the deterministic right-recursive chain
    above (sym, i), or None; links and tops are memoised in ``cols`` as chains are walked."""
    t_kind, t_lhs = tables.kind, tables.lhs
    waiting_cols, leo_links, leo_tops = cols.waiting, cols.leo_links, cols.leo_tops

    def leo(i: int, sym: str) -> int | None:
        chain: list[tuple[int, str, int]] = []
        ci, ca = i, sym
        top: int | None = None
        while True:
            cache = leo_tops[ci]
            if ca in cache:
                top = cache[ca]
                break
            ws = waiting_cols[ci].get(ca)
            if ws is None or len(ws) != 1 or t_kind[ws[0] // stride + 1] != _COMPLETE:
                cache[ca] = None
                top = None
                break
            w = ws[0]
            leo_links[ci][ca] = w
            chain.append((ci, ca, w + stride))
            dr = w // stride
            k = w - dr * stride
            if k == ci:  # the chain would stay in this column: stop here
                top = None
                break
            ci, ca = k, t_lhs[dr]
        for ci, ca, candidate in reversed(chain):
            if top is None:
                top = candidate
            leo_tops[ci][ca] = top
        return top

    return leo


def _fill_column(tables: EarleyTables, cols: _ChartColumns, leo, j: int, stride: int,
                 pending: list[int]) -> dict[str, list[int]]:
    """Column ``j`` from the items ``pending`` scanned into it: predict, complete (through
    Leo's jumps) and collect the items waiting for each terminal, which it returns."""
    # One loop on purpose: the Earley hot loop over flat tables; the sampler parses many
    # strings, and a call per chart item would slow every one of them.
    t_next, t_kind, t_lhs, t_init = tables.next, tables.kind, tables.lhs, tables.init
    nullable = tables.nullable
    waiting_cols = cols.waiting
    used: list[tuple[int, int, str]] = []
    col_set: set[int] = set(pending)
    col_list: list[int] = list(dict.fromkeys(pending))
    waiting: dict[str, list[int]] = {}
    done: dict[str, list[int]] = {}
    scan: dict[str, list[int]] = {}
    predicted: set[str] = set()
    idx = 0
    while idx < len(col_list):
        item = col_list[idx]
        idx += 1
        dr = item // stride
        k = t_kind[dr]
        if k == _NONTERMINAL:
            sym = t_next[dr]
            lst = waiting.get(sym)
            if lst is None:
                waiting[sym] = [item]
            else:
                lst.append(item)
            if sym not in predicted:
                predicted.add(sym)
                for d in t_init[sym]:
                    new = d * stride + j
                    if new not in col_set:
                        col_set.add(new)
                        col_list.append(new)
            if sym in nullable:
                new = item + stride
                if new not in col_set:
                    col_set.add(new)
                    col_list.append(new)
        elif k == _TERMINAL:
            sym = t_next[dr]
            lst = scan.get(sym)
            if lst is None:
                scan[sym] = [item]
            else:
                lst.append(item)
        else:
            a = t_lhs[dr]
            origin = item - dr * stride
            lst = done.get(a)
            if lst is None:
                done[a] = [origin]
            else:
                lst.append(origin)
            if origin == j:
                continue  # empty span: a is nullable, waiting items were advanced already
            top = leo(origin, a)
            if top is not None:  # Leo: jump to the top of a deterministic chain
                used.append((top, origin, a))
                if top not in col_set:
                    col_set.add(top)
                    col_list.append(top)
                continue
            for w in waiting_cols[origin].get(a, ()):
                new = w + stride
                if new not in col_set:
                    col_set.add(new)
                    col_list.append(new)
    cols.columns.append(col_set)
    cols.completed.append(done)
    waiting_cols.append(waiting)
    cols.leo_links.append({})
    cols.leo_tops.append({})
    cols.leo_used.append(used)
    cols.terminals_next.append(set(scan))
    return scan


def build_chart(grammar: "Grammar", tokens: Sequence[str], start: str) -> Chart:
    """The Earley chart of ``tokens`` from ``start``: a column per position, filled until a
    token cannot be scanned (``Chart.broke_at``) or the string ends."""
    tables = grammar.earley
    tokens = tuple(tokens)
    n = len(tokens)
    stride = n + 1
    cols = _ChartColumns()
    leo = _leo_finder(tables, stride, cols)
    pending = [d * stride for d in tables.init[start]]
    broke_at: int | None = None
    for j in range(n + 1):
        scan = _fill_column(tables, cols, leo, j, stride, pending)
        if j < n:
            pending = [it + stride for it in scan.get(tokens[j], ())]
            if not pending:
                broke_at = j
                break
    chart = Chart(tokens, start, stride, cols.columns, cols.completed, cols.terminals_next,
                  broke_at, cols.leo_links, cols.leo_used)
    chart._lhs = tables.lhs
    chart._leo_able = tables.leo_able
    chart._leo_lhs = tables.leo_lhs
    return chart


def recognise(grammar: "Grammar", tokens: Sequence[str], start: str) -> bool:
    return build_chart(grammar, tokens, start).complete(grammar.earley)


def suggest(grammar: "Grammar", prefix: Sequence[str], start: str) -> tuple[set[str], bool]:
    chart = build_chart(grammar, prefix, start)
    if chart.broke_at is not None:
        return set(), False
    return set(chart.terminals_next[chart.n]), chart.complete(grammar.earley)


@dataclass
class ParseReport:
    """Outcome of checking one action string: where it breaks and what was expected there."""

    valid: bool
    tokens: tuple[str, ...]
    start: str
    fail_index: int | None = None      # token index that cannot be accepted; n = ends early
    expected: frozenset[str] = frozenset()
    unknown: tuple[str, ...] = ()       # tokens that are not terminals of the grammar
    tree: ParseNode | None = None
    next: frozenset[str] = field(default_factory=frozenset)

    @property
    def broken(self) -> bool:
        """The string breaks at one of its own actions (not merely ends early)."""
        return self.fail_index is not None and self.fail_index < len(self.tokens)

    @property
    def continuations(self) -> frozenset[str]:
        """Terminals that may be appended: none when the string breaks inside, else what may
        follow a valid string or what an incomplete one still needs."""
        if self.broken:
            return frozenset()
        return self.next if self.valid else self.expected

    def message(self) -> str:
        if self.valid:
            return f"valid {self.start} string of {len(self.tokens)} actions"
        exp = ", ".join(sorted(self.expected)) or "nothing"
        if self.fail_index is not None and self.fail_index < len(self.tokens):
            tok = self.tokens[self.fail_index]
            extra = " (not a terminal of this grammar)" if tok in self.unknown else ""
            return (f"breaks at action {self.fail_index + 1} '{tok}'{extra}: "
                    f"expected one of {exp}")
        return f"incomplete: the string ends after {len(self.tokens)} actions; it needs one of {exp}"


def diagnose(grammar: "Grammar", tokens: Sequence[str], start: str) -> ParseReport:
    tokens = tuple(tokens)
    unknown = tuple(t for t in tokens if not grammar.is_terminal(t))
    chart = build_chart(grammar, tokens, start)
    if chart.broke_at is not None:
        j = chart.broke_at
        return ParseReport(False, tokens, start, j, frozenset(chart.terminals_next[j]), unknown)
    nxt = frozenset(chart.terminals_next[chart.n])
    if chart.complete(grammar.earley):
        return ParseReport(True, tokens, start, tree=_extract(grammar, chart), next=nxt)
    return ParseReport(False, tokens, start, len(tokens), nxt, unknown, next=nxt)


def parse(grammar: "Grammar", tokens: Sequence[str], start: str) -> ParseNode | None:
    chart = build_chart(grammar, tokens, start)
    if not chart.complete(grammar.earley):
        return None
    return _extract(grammar, chart)


def _extract(grammar: "Grammar", chart: Chart) -> ParseNode:
    """One parse tree from a successful chart (right-to-left split search with memo)."""
    _allow_recursion(grammar, chart.n)
    tree = _tree_search(grammar, chart)(chart.start, 0, chart.n)
    assert tree is not None, "chart says complete but no tree was found"
    return tree


def _allow_recursion(grammar: "Grammar", n: int) -> None:
    """The tree search recurses about once per tree level; long strings need more than
    Python's default limit. The limit is only ever raised (never restored lower), so a parse
    in another thread cannot have it pulled from under it; Python-to-Python calls in 3.11 do
    not grow the C stack."""
    widest = max((len(p.rhs) for p in grammar.productions), default=1)
    needed = (widest + 2) * (n + 16) + 500
    if needed > sys.getrecursionlimit():
        sys.setrecursionlimit(needed)


def _origin_lookups(chart: Chart):
    """Memoised ``chart.origins``: (sorted list, set) per (column, symbol)."""
    origin_cache: dict[tuple[int, str], list[int]] = {}
    origin_sets: dict[tuple[int, str], set[int]] = {}

    def origins(j: int, sym: str) -> list[int]:
        key = (j, sym)
        hit = origin_cache.get(key)
        if hit is None:
            hit = origin_cache[key] = sorted(chart.origins(j, sym))
        return hit

    def origin_set(j: int, sym: str) -> set[int]:
        key = (j, sym)
        hit = origin_sets.get(key)
        if hit is None:
            hit = origin_sets[key] = chart.origins(j, sym)
        return hit

    return origins, origin_set


def _tree_search(grammar: "Grammar", chart: Chart):
    """``build(sym, i, j)``: a parse tree of ``sym`` over ``tokens[i:j]`` or None; ``build``
    and ``split`` recurse into each other and share one memo."""
    tables = grammar.earley
    stride = chart.stride
    tokens = chart.tokens
    prods = grammar.productions
    origins, origin_set = _origin_lookups(chart)
    memo: dict[tuple[str, int, int], ParseNode] = {}
    active: set[tuple[str, int, int]] = set()

    def build(sym: str, i: int, j: int) -> ParseNode | None:
        if grammar.is_terminal(sym):
            return ParseNode(sym) if j == i + 1 and tokens[i] == sym else None
        if i == j:
            return tables.empty_trees.get(sym)
        key = (sym, i, j)
        hit = memo.get(key)
        if hit is not None:
            return hit
        if key in active:
            return None  # unit cycle over the same span; another production will do
        active.add(key)
        try:
            for p_index in grammar.by_lhs[sym]:
                rhs = prods[p_index].rhs
                full = (tables.base[p_index] + len(rhs)) * stride + i
                if not chart.has_complete(j, full):
                    continue
                kids = split(p_index, rhs, len(rhs), i, j)
                if kids is not None:
                    node = ParseNode(sym, kids, p_index)
                    memo[key] = node
                    return node
            return None
        finally:
            active.discard(key)

    def split(p_index: int, rhs: tuple[str, ...], k: int, i: int, j: int) -> list[ParseNode] | None:
        """Children for rhs[:k] spanning tokens[i:j], given item (p, k, i) is in column j."""
        if k == 0:
            return [] if i == j else None
        sym = rhs[k - 1]
        before = (tables.base[p_index] + k - 1) * stride + i
        if grammar.is_terminal(sym):
            if j > i and tokens[j - 1] == sym and chart.has_item(j - 1, before):
                rest = split(p_index, rhs, k - 1, i, j - 1)
                if rest is not None:
                    return rest + [ParseNode(sym)]
            return None
        if k == 1:  # the first symbol must start where the production starts
            candidates: Iterable[int] = (i,) if i in origin_set(j, sym) else ()
        else:
            ordered = origins(j, sym)
            candidates = itertools.islice(ordered, bisect.bisect_left(ordered, i), None)
        for m in candidates:  # ascending: right-recursive lists split at once
            if not chart.has_item(m, before):
                continue
            child = build(sym, m, j)
            if child is None:
                continue
            rest = split(p_index, rhs, k - 1, i, m)
            if rest is not None:
                return rest + [child]
        return None

    return build
