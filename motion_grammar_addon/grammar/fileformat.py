"""Reader of motion-grammar files (``.mg``; the format is documented in docs/grammar-format.md).

Everything is checked before a :class:`Grammar` exists: the reader collects every problem with
its ``file:line:col`` and raises one :class:`GrammarError` (``problems`` lists all of them), so
a half-loaded grammar can never be used. Unreachable or non-productive symbols are warnings
(``Grammar.warnings``, also logged) unless they break a start symbol.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import GrammarError
from ..problems import Problem
from .model import BUILTIN_TARGETS, ROLE_TARGETS, RULE_KINDS, Grammar, Production, SemanticRule

log = logging.getLogger(__name__)

SHIPPED_DIR = Path(__file__).resolve().parent.parent / "data" / "grammars"
KEYWORDS = ("grammar", "terminals", "nonterminals", "objects", "start", "rule")
DIST_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
TIME_UNITS = {"s": 1.0, "ms": 0.001}

_TOKEN_RE = re.compile(r"""
    (?P<ws>[ \t\r]+)
  | (?P<comment>\#.*)
  | (?P<arrow>->|→)
  | (?P<eps>ε|<empty>)
  | (?P<op><=|>=|<|>|≤|≥)
  | (?P<num>(?:\d+(?:\.\d*)?|\.\d+)[A-Za-zµ]*)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_.']*)
  | (?P<punct>[|:,(){}])
""", re.VERBOSE)


@dataclass(frozen=True)
class Tok:
    kind: str   # arrow eps op num ident punct
    text: str
    col: int    # 1-based


class _Problems:
    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[tuple[str, str, str]] = []

    def where(self, line: int, col: int) -> str:
        return f"{self.source}:{line}:{col}"

    def add(self, line: int, col: int, message: str, hint: str = "") -> None:
        self.items.append((self.where(line, col), message, hint))

    def raise_if_any(self) -> None:
        if not self.items:
            return
        where, message, hint = self.items[0]
        more = f" (and {len(self.items) - 1} more problem(s))" if len(self.items) > 1 else ""
        err = GrammarError(message + more, where=where, hint=hint)
        err.problems = [Problem(m, h, where=w) for w, m, h in self.items]
        raise err


def _tokenize(text: str, line: int, problems: _Problems) -> list[Tok]:
    toks: list[Tok] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            problems.add(line, pos + 1, f"unexpected character {text[pos]!r}")
            return []
        kind = m.lastgroup or ""
        if kind == "comment":
            break
        if kind != "ws":
            toks.append(Tok(kind, m.group(), pos + 1))
        pos = m.end()
    return toks


@dataclass
class _Alt:
    lhs: str
    rhs: list[Tok]
    line: int
    col: int


@dataclass
class _RuleDecl:
    terminals: list[Tok]
    parent: Tok | None
    rules: list[SemanticRule]
    line: int
    rhs: list[Tok] | None = None  # 'in PARENT -> rhs': only inside that one production


class _Reader:
    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.p = _Problems(source)
        self.name: str | None = None
        self.terminals: dict[str, tuple[int, int]] = {}
        self.declared_nts: dict[str, tuple[int, int]] | None = None
        self.objects: dict[str, tuple[int, int]] = {}
        self.starts: dict[str, tuple[str, int, int]] = {}
        self.alts: list[_Alt] = []
        self.lhs_order: dict[str, tuple[int, int]] = {}
        self.rule_decls: list[_RuleDecl] = []
        self._last_lhs: str | None = None
        self._synch_terms: list[tuple[str, int, int]] = []
        for number, raw in enumerate(text.splitlines(), start=1):
            toks = _tokenize(raw, number, self.p)
            if toks:
                self._statement(toks, number)

    # ----- statements ---------------------------------------------------------------------
    def _statement(self, toks: list[Tok], line: int) -> None:
        head = toks[0]
        if head.text == "|":
            if self._last_lhs is None:
                self.p.add(line, head.col, "'|' continues a production, but none precedes it",
                           "write 'Symbol -> alternatives' first")
                return
            self._alternatives(self._last_lhs, toks, line)
            return
        if len(toks) > 1 and toks[1].kind == "arrow":
            if head.kind != "ident":
                self.p.add(line, head.col, f"a production needs a symbol name before '->', "
                           f"not {head.text!r}")
                return
            self._last_lhs = head.text
            self.lhs_order.setdefault(head.text, (line, head.col))
            self._alternatives(head.text, toks[1:], line)
            return
        self._last_lhs = None
        if head.kind != "ident" or head.text not in KEYWORDS:
            self.p.add(line, head.col, f"cannot read {head.text!r} here",
                       "a line is a production 'A -> b c | ε', a '|' continuation, or starts "
                       "with one of: " + ", ".join(KEYWORDS))
            return
        getattr(self, "_kw_" + head.text)(toks[1:], line, head)

    def _names(self, toks: list[Tok], line: int, head: Tok) -> list[Tok]:
        out = []
        for t in toks:
            if t.kind == "punct" and t.text == ",":
                continue
            if t.kind != "ident":
                self.p.add(line, t.col, f"expected a name in the {head.text} list, got {t.text!r}")
                continue
            out.append(t)
        if not out:
            self.p.add(line, head.col, f"'{head.text}' needs at least one name")
        return out

    def _kw_grammar(self, toks: list[Tok], line: int, head: Tok) -> None:
        if len(toks) != 1 or toks[0].kind != "ident":
            self.p.add(line, head.col, "write 'grammar NAME'")
            return
        if self.name is not None:
            self.p.add(line, toks[0].col, "duplicate 'grammar' line")
            return
        self.name = toks[0].text

    def _declare(self, table: dict, toks: list[Tok], line: int, head: Tok, what: str) -> None:
        for t in self._names(toks, line, head):
            if t.text in table:
                first = table[t.text]
                self.p.add(line, t.col, f"duplicate {what} '{t.text}'",
                           f"first declared at line {first[0]}")
            else:
                table[t.text] = (line, t.col)

    def _kw_terminals(self, toks: list[Tok], line: int, head: Tok) -> None:
        self._declare(self.terminals, toks, line, head, "terminal")

    def _kw_nonterminals(self, toks: list[Tok], line: int, head: Tok) -> None:
        if self.declared_nts is None:
            self.declared_nts = {}
        self._declare(self.declared_nts, toks, line, head, "nonterminal")

    def _kw_objects(self, toks: list[Tok], line: int, head: Tok) -> None:
        for t in self._names(toks, line, head):
            if t.text in BUILTIN_TARGETS:
                self.p.add(line, t.col, f"'{t.text}' is a built-in target, not an object name")
            elif t.text in self.objects:
                self.p.add(line, t.col, f"duplicate object '{t.text}'")
            else:
                self.objects[t.text] = (line, t.col)

    def _kw_start(self, toks: list[Tok], line: int, head: Tok) -> None:
        if len(toks) != 2 or any(t.kind != "ident" for t in toks):
            self.p.add(line, head.col, "write 'start ROLE SYMBOL', e.g. 'start offense S_A'")
            return
        role, sym = toks
        if role.text in self.starts:
            self.p.add(line, role.col, f"duplicate start role '{role.text}'",
                       f"first given at line {self.starts[role.text][1]}")
            return
        self.starts[role.text] = (sym.text, line, sym.col)

    def _alternatives(self, lhs: str, toks: list[Tok], line: int) -> None:
        """``toks`` begins with '->' or '|' and holds alternatives separated by '|'."""
        current: list[Tok] = []
        sep = toks[0]
        for t in toks[1:] + [Tok("punct", "|", -1)]:
            if t.kind == "punct" and t.text == "|":
                col = current[0].col if current else sep.col
                if not current:
                    self.p.add(line, col if t.col < 0 else t.col,
                               f"empty alternative for {lhs}", "write ε or <empty>")
                else:
                    self._one_alternative(lhs, current, line)
                current = []
                sep = t
            else:
                current.append(t)

    def _one_alternative(self, lhs: str, toks: list[Tok], line: int) -> None:
        eps = [t for t in toks if t.kind == "eps"]
        if eps and len(toks) > 1:
            self.p.add(line, eps[0].col, "ε must stand alone in its alternative")
            return
        syms = []
        for t in toks:
            if t.kind not in ("ident", "eps"):
                self.p.add(line, t.col, f"unexpected {t.text!r} in a production of {lhs}")
                return
            if t.kind == "ident":
                syms.append(t)
        self.alts.append(_Alt(lhs, syms, line, toks[0].col))

    # ----- semantic rules -----------------------------------------------------------------
    def _kw_rule(self, toks: list[Tok], line: int, head: Tok) -> None:
        colon = next((i for i, t in enumerate(toks) if t.text == ":"), None)
        if colon is None:
            self.p.add(line, head.col, "write 'rule TERMINAL[, TERMINAL] [in PARENT]: rule, ...'")
            return
        names, body = toks[:colon], toks[colon + 1:]
        parent = None
        rhs: list[Tok] | None = None
        at = next((i for i, t in enumerate(names) if t.kind == "ident" and t.text == "in"), None)
        if at is not None:
            tail = names[at + 1:]
            names = names[:at]
            if not tail or tail[0].kind != "ident":
                self.p.add(line, (tail[0] if tail else head).col,
                           "write 'in PARENT' or 'in PARENT -> production' before ':'")
                return
            parent = tail[0]
            if len(tail) > 1:
                if tail[1].kind != "arrow" or len(tail) < 3:
                    self.p.add(line, tail[1].col, f"after 'in {parent.text}' write '->' and "
                               f"the production's right-hand side, or nothing")
                    return
                rhs = [t for t in tail[2:]]
                if any(t.kind not in ("ident", "eps") for t in rhs):
                    self.p.add(line, rhs[0].col, "a production's right-hand side holds names")
                    return
        terms = [t for t in names if t.text != ","]
        bad = [t for t in terms if t.kind != "ident"]
        if bad or not terms:
            self.p.add(line, (bad[0] if bad else head).col,
                       "rule needs terminal names before ':'")
            return
        rules = self._rule_list(body, line, toks[colon].col)
        self.rule_decls.append(_RuleDecl(terms, parent, rules, line, rhs))

    def _rule_list(self, body: list[Tok], line: int, col: int) -> list[SemanticRule]:
        groups: list[list[Tok]] = [[]]
        depth = 0
        for t in body:
            if t.text in "({" and t.kind == "punct":
                depth += 1
            elif t.text in ")}" and t.kind == "punct":
                depth -= 1
            if depth == 0 and (t.text == "," or t.text == "and"):
                groups.append([])
                continue
            groups[-1].append(t)
        out = []
        for g in groups:
            if not g:
                self.p.add(line, col, "empty semantic rule (stray ',' or 'and')")
                continue
            rule = self._one_rule(g, line)
            if rule is not None:
                out.append(rule)
        return out

    def _one_rule(self, g: list[Tok], line: int) -> SemanticRule | None:
        kind = g[0]
        if kind.kind != "ident" or kind.text not in RULE_KINDS:
            self.p.add(line, kind.col, f"unknown rule kind {kind.text!r}",
                       "rule kinds are " + ", ".join(RULE_KINDS))
            return None
        if len(g) < 3 or g[1].text != "(" or g[-1].text != ")":
            what = ("missing ')'" if len(g) >= 2 and g[1].text == "(" else
                    f"missing '(' after {kind.text!r}")
            self.p.add(line, kind.col, f"{what} in the {kind.text} rule",
                       "write it like " + _RULE_EXAMPLES.get(kind.text, f"{kind.text}(rim)"))
            return None
        depth = 0
        for pos, t in enumerate(g[1:], start=1):
            if t.kind == "punct" and t.text == "(":
                depth += 1
            elif t.kind == "punct" and t.text == ")":
                depth -= 1
                if depth == 0 and pos != len(g) - 1:
                    self.p.add(line, g[pos + 1].col, f"unexpected {g[pos + 1].text!r} after "
                               f"{kind.text}(...)", "separate rules with ',' or 'and'")
                    return None
        args = self._split_args(g[2:-1])
        where = self.p.where(line, kind.col)
        handler = getattr(self, "_rule_" + kind.text)
        return handler(kind, args, line, where)

    @staticmethod
    def _split_args(toks: list[Tok]) -> list[list[Tok]]:
        args: list[list[Tok]] = [[]]
        depth = 0
        for t in toks:
            if t.kind == "punct" and t.text == "{":
                depth += 1
            elif t.kind == "punct" and t.text == "}":
                depth -= 1
            if depth == 0 and t.text == ",":
                args.append([])
            else:
                args[-1].append(t)
        return [] if args == [[]] else args

    def _target(self, arg: list[Tok], line: int, col: int, roles_only: bool = False) -> str | None:
        if len(arg) != 1 or arg[0].kind != "ident":
            self.p.add(line, arg[0].col if arg else col, "expected one target name")
            return None
        name = arg[0].text
        allowed = ROLE_TARGETS if roles_only else BUILTIN_TARGETS + tuple(self.objects)
        if name not in allowed:
            hint = ("synch needs a character: " + ", ".join(ROLE_TARGETS)) if roles_only else \
                ("targets are " + ", ".join(BUILTIN_TARGETS) +
                 " or an object declared with 'objects NAME'")
            self.p.add(line, arg[0].col, f"unknown target '{name}'", hint)
            return None
        return name

    def _arity(self, kind: Tok, args: list, n: int | tuple[int, ...], line: int) -> bool:
        ns = (n,) if isinstance(n, int) else n
        if len(args) not in ns:
            self.p.add(line, kind.col, f"{kind.text} takes {' or '.join(map(str, ns))} "
                       f"argument(s), got {len(args)}")
            return False
        return True

    def _rule_pos(self, kind: Tok, args, line: int, where: str) -> SemanticRule | None:
        if not self._arity(kind, args, 1, line):
            return None
        t = self._target(args[0], line, kind.col)
        return SemanticRule(kind.text, (t,), where=where) if t else None

    _rule_dir = _rule_pos

    def _rule_line(self, kind: Tok, args, line: int, where: str) -> SemanticRule | None:
        if not self._arity(kind, args, 2, line):
            return None
        a = self._target(args[0], line, kind.col)
        b = self._target(args[1], line, kind.col)
        return SemanticRule("line", (a, b), where=where) if a and b else None

    def _rule_dist(self, kind: Tok, args, line: int, where: str) -> SemanticRule | None:
        if not self._arity(kind, args, 2, line):
            return None
        target = self._target(args[0], line, kind.col)
        parts: list[list[Tok]] = [[]]
        for t in args[1]:
            if t.text == "and":
                parts.append([])
            else:
                parts[-1].append(t)
        bounds = []
        for part in parts:
            if len(part) != 2 or part[0].kind != "op" or part[1].kind != "num":
                col = part[0].col if part else kind.col
                self.p.add(line, col, "a distance bound is a comparison and a length, "
                           "e.g. '<= 2.5m' or '> 50cm and <= 2m'")
                return None
            op = {"≤": "<=", "≥": ">="}.get(part[0].text, part[0].text)
            value = self._quantity(part[1], DIST_UNITS, line, "distance")
            if value is None:
                return None
            bounds.append((op, value, part[1].col))
        if len(bounds) > 2:
            self.p.add(line, bounds[2][2], "at most two distance bounds (a lower and an upper)")
            return None
        low = high = None
        ops = []
        for op, value, col in sorted(bounds, key=lambda b: b[0][0] == "<"):
            if op.startswith(">"):
                if low is not None:
                    self.p.add(line, col, "two lower bounds in one dist rule")
                    return None
                low = value
            else:
                if high is not None:
                    self.p.add(line, col, "two upper bounds in one dist rule")
                    return None
                high = value
            ops.append(op)
        if low is not None and high is not None and low >= high:
            self.p.add(line, bounds[0][2], f"empty distance band: {low:g} m to {high:g} m")
            return None
        if target is None:
            return None
        return SemanticRule("dist", (target,), " ".join(ops), low, high, where=where)

    def _quantity(self, tok: Tok, units: dict[str, float], line: int, what: str) -> float | None:
        m = re.fullmatch(r"((?:\d+(?:\.\d*)?|\.\d+))([A-Za-zµ]*)", tok.text)
        assert m is not None
        number, unit = float(m.group(1)), m.group(2)
        if not unit:
            self.p.add(line, tok.col, f"{what} {tok.text} has no unit",
                       "write e.g. " + " or ".join(f"{m.group(1)}{u}" for u in units))
            return None
        if unit not in units:
            self.p.add(line, tok.col, f"bad unit '{unit}' for a {what}",
                       "units are " + ", ".join(units))
            return None
        return number * units[unit]

    def _rule_synch(self, kind: Tok, args, line: int, where: str) -> SemanticRule | None:
        if not self._arity(kind, args, (2, 3), line):
            return None
        target = self._target(args[0], line, kind.col, roles_only=True)
        term_toks = [t for t in args[1] if t.text not in "{},"]
        if not term_toks or any(t.kind != "ident" for t in term_toks):
            self.p.add(line, args[1][0].col if args[1] else kind.col,
                       "synch needs the partner's terminal or a set {a, b}")
            return None
        terms = frozenset(t.text for t in term_toks)
        self._synch_terms.extend((t.text, line, t.col) for t in term_toks)
        offset, auto = 0.0, False
        if len(args) == 3:
            arg = args[2]
            if len(arg) == 1 and arg[0].kind == "ident" and arg[0].text in ("flight", "Δt"):
                auto = True
            elif len(arg) == 1 and arg[0].kind == "num":
                if re.fullmatch(r"[\d.]+", arg[0].text):
                    offset = float(arg[0].text)  # bare number: seconds
                else:
                    value = self._quantity(arg[0], TIME_UNITS, line, "time offset")
                    if value is None:
                        return None
                    offset = value
            else:
                self.p.add(line, arg[0].col if arg else kind.col,
                           "a synch offset is a time such as 0, 0.5s, 300ms, or 'flight'")
                return None
        if target is None:
            return None
        return SemanticRule("synch", (target,), partner_terminals=terms, offset=offset,
                            auto_offset=auto, where=where)


def _build(text: str, source: str) -> Grammar:
    """Every semantic check of a grammar file in the order users read their errors (symbols,
    productions, start roles, rules), all problems collected before one GrammarError."""
    r = _Reader(text, source)
    p = r.p
    nt_order = _nonterminal_order(r)
    nt_set = set(nt_order)
    productions = _productions(r, nt_set)
    starts = _start_symbols(r, nt_set)
    for sym, line, col in r._synch_terms:
        if sym not in r.terminals:
            p.add(line, col, f"unknown terminal '{sym}' in synch")
    rules = _rules(r, nt_set, productions)
    p.raise_if_any()
    grammar = Grammar(name=r.name or Path(source).stem, source=source,
                      terminals=list(r.terminals), nonterminals=nt_order, starts=starts,
                      productions=productions, objects=list(r.objects), rules=rules)
    for role, sym in starts.items():
        line, col = r.starts[role][1], r.starts[role][2]
        if sym not in grammar.productive:
            p.add(line, col, f"start symbol '{sym}' ({role}) derives no finite action string",
                  "every recursion needs a way out (a non-recursive alternative)")
    p.raise_if_any()
    warnings = _unused_symbol_warnings(r, grammar)
    for w in warnings:
        log.warning("%s", w)
    grammar.warnings = tuple(warnings)
    return grammar


def _nonterminal_order(r: _Reader) -> list[str]:
    """The nonterminals in declaration order (the 'nonterminals' line, else first production),
    after checking terminals and nonterminals against each other."""
    p = r.p
    if not r.terminals:
        p.add(1, 1, "no terminals declared", "add a line 'terminals walk run ...'")
    lhs_set = set(r.lhs_order)
    for nt, (line, col) in r.lhs_order.items():
        if nt in r.terminals:
            p.add(line, col, f"terminal '{nt}' cannot have productions",
                  "rename the nonterminal or remove it from 'terminals'")
    if r.declared_nts is None:
        return [nt for nt in r.lhs_order if nt not in r.terminals]
    for nt, (line, col) in r.declared_nts.items():
        if nt in r.terminals:
            p.add(line, col, f"'{nt}' is declared both terminal and nonterminal")
        elif nt not in lhs_set:
            p.add(line, col, f"nonterminal '{nt}' has no production",
                  f"add '{nt} -> ...' or remove it from 'nonterminals'")
    for nt, (line, col) in r.lhs_order.items():
        if nt not in r.declared_nts and nt not in r.terminals:
            p.add(line, col, f"nonterminal '{nt}' is not in the 'nonterminals' line")
    return list(r.declared_nts)


def _productions(r: _Reader, nt_set: set[str]) -> list[Production]:
    """The alternatives whose symbols are all known, numbered; duplicates and unknown symbols
    reported."""
    p = r.p
    productions: list[Production] = []
    seen_alts: dict[tuple[str, tuple[str, ...]], int] = {}
    for alt in r.alts:
        rhs = tuple(t.text for t in alt.rhs)
        ok = True
        for t in alt.rhs:
            if t.text not in r.terminals and t.text not in nt_set:
                ok = False
                if r.declared_nts is not None and t.text in r.declared_nts:
                    continue
                p.add(alt.line, t.col, f"unknown symbol '{t.text}'",
                      "declare it in 'terminals' or give it a production")
        key = (alt.lhs, rhs)
        if key in seen_alts:
            p.add(alt.line, alt.col, f"duplicate alternative {alt.lhs} -> "
                  f"{' '.join(rhs) or 'ε'}", f"first at line {seen_alts[key]}")
            continue
        seen_alts[key] = alt.line
        if ok and alt.lhs in nt_set:
            productions.append(Production(len(productions), alt.lhs, rhs,
                                          p.where(alt.line, alt.col)))
    return productions


def _start_symbols(r: _Reader, nt_set: set[str]) -> dict[str, str]:
    """role -> start nonterminal, each checked."""
    p = r.p
    starts: dict[str, str] = {}
    if not r.starts:
        p.add(1, 1, "no start symbol", "add a line 'start ROLE SYMBOL', e.g. 'start offense S_A'")
    for role, (sym, line, col) in r.starts.items():
        if sym in r.terminals:
            p.add(line, col, f"start symbol '{sym}' is a terminal")
        elif sym not in nt_set:
            p.add(line, col, f"unknown start symbol '{sym}'", "it needs productions")
        else:
            starts[role] = sym
    return starts


def _rule_production(r: _Reader, decl, parent: str | None, nt_set: set[str],
                     productions: list[Production]) -> tuple[bool, int | None]:
    """(usable, production index) of a rule block's 'in PARENT [-> RHS]' scope."""
    p = r.p
    if decl.parent is not None and parent not in nt_set:
        p.add(decl.line, decl.parent.col, f"unknown nonterminal '{parent}' after 'in'")
        return False, None
    if decl.rhs is None:
        return True, None
    rhs = tuple(t.text for t in decl.rhs if t.kind == "ident")
    production = next((pr.index for pr in productions if pr.lhs == parent and pr.rhs == rhs),
                      None)
    if production is None:
        p.add(decl.line, decl.rhs[0].col, f"no production {parent} -> {' '.join(rhs) or 'ε'}")
        return False, None
    return True, production


def _rules(r: _Reader, nt_set: set[str], productions: list[Production]
           ) -> dict[tuple[str, str | None, int | None], list[SemanticRule]]:
    """(terminal, parent, production) -> its semantic rules, each scope and terminal checked."""
    p = r.p
    rules: dict[tuple[str, str | None, int | None], list[SemanticRule]] = {}
    seen_rules: dict[tuple, str] = {}
    for decl in r.rule_decls:
        parent = decl.parent.text if decl.parent else None
        usable, production = _rule_production(r, decl, parent, nt_set, productions)
        if not usable:
            continue
        scope = (f" in {productions[production]}" if production is not None
                 else f" in {parent}" if parent else "")
        for t in decl.terminals:
            if t.text not in r.terminals:
                p.add(decl.line, t.col, f"unknown terminal '{t.text}' in rule",
                      "semantic rules attach to declared terminals")
                continue
            if production is not None and t.text not in productions[production].rhs:
                p.add(decl.line, t.col, f"'{t.text}' does not occur in {productions[production]}")
                continue
            if parent is not None and not any(pr.lhs == parent and t.text in pr.rhs
                                              for pr in productions):
                p.add(decl.line, t.col, f"'{t.text}' occurs in no production of {parent}")
                continue
            for rule in decl.rules:
                key = (t.text, parent, production, rule.kind, rule.targets)
                if key in seen_rules:
                    p.add(decl.line, t.col, f"duplicate {rule.kind} rule for '{t.text}'{scope}",
                          f"first at {seen_rules[key]}")
                    continue
                seen_rules[key] = rule.where
                rules.setdefault((t.text, parent, production), []).append(rule)
    return rules


def _unused_symbol_warnings(r: _Reader, grammar: Grammar) -> list[str]:
    """Nonterminals that derive nothing finite, symbols no start symbol reaches (placed)."""
    p = r.p
    warnings: list[str] = []
    for nt in grammar.nonterminals:
        if nt not in grammar.productive:
            line, col = r.lhs_order.get(nt, (1, 1))
            warnings.append(f"{p.where(line, col)}: nonterminal '{nt}' derives no finite "
                            f"string; its alternatives are never used")
    reach: set[str] = set()
    for sym in grammar.starts.values():
        reach |= grammar.reachable_from(sym)
    for nt in grammar.nonterminals:
        if nt not in reach:
            line, col = r.lhs_order.get(nt, (1, 1))
            warnings.append(f"{p.where(line, col)}: nonterminal '{nt}' is unreachable from "
                            f"every start symbol")
    for t, (line, col) in r.terminals.items():
        if t not in reach:
            warnings.append(f"{p.where(line, col)}: terminal '{t}' is unreachable from every "
                            f"start symbol")
    return warnings


def load_grammar_text(text: str, source: str = "<string>") -> Grammar:
    """Read a grammar from text (``source`` names it in messages)."""
    return _build(text, source)


def shipped_grammars() -> list[str]:
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.mg"))


def resolve_grammar_path(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.is_file():
        return path
    if isinstance(name_or_path, str) and re.fullmatch(r"[A-Za-z0-9_\-]+", name_or_path):
        shipped = SHIPPED_DIR / f"{name_or_path}.mg"
        if shipped.is_file():
            return shipped
    raise GrammarError(f"no grammar file or shipped grammar named '{name_or_path}'",
                       where=str(name_or_path),
                       hint="shipped grammars: " + ", ".join(shipped_grammars()))


_RULE_EXAMPLES = {"pos": "pos(rim)", "dir": "dir(receiver)",
                  "synch": "synch(receiver, catch, flight)", "dist": "dist(rim, <= 2.5m)",
                  "line": "line(opponent, rim)"}


def load_grammar(name_or_path: str | Path) -> Grammar:
    """Load a shipped grammar by name (``basketball``, ``basketball_appendix``, ``carry``)
    or a ``.mg`` file."""
    path = resolve_grammar_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # tolerate a BOM
    except UnicodeDecodeError as exc:
        raise GrammarError(f"not a text grammar file (byte {exc.start} is not UTF-8)",
                           where=str(path),
                           hint="a grammar is a UTF-8 text file (.mg) as described in "
                                "docs/grammar-format.md, or a shipped name: "
                                + ", ".join(shipped_grammars())) from exc
    except OSError as exc:
        raise GrammarError(f"cannot read grammar file: {exc}", where=str(path),
                           hint="check the path and its permissions") from exc
    return _build(text, str(path))
