"""Role patterns and the user term g_user of eq. 3.8.

A role pattern such as ``(walk|run)* catch dribble* shoot`` describes what the diagram asks of
one player. Following the thesis, the stars are dropped and the pattern is matched as a
subsequence: ``g_user = length(pattern) - LCS(tokens, pattern)``, where an alternation element
matches any token in its set.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

from ..errors import GrammarError

_PAT_TOKEN = re.compile(r"\s*(?:(\()|(\))|(\|)|(\*)|([A-Za-z_][A-Za-z0-9_.']*))")


@dataclass(frozen=True)
class PatternElement:
    """One element: a set of terminals (an alternation) and whether it was starred."""

    symbols: frozenset[str]
    star: bool = False
    column: int = 1  # 1-based position in the pattern text

    def __str__(self) -> str:
        body = next(iter(self.symbols)) if len(self.symbols) == 1 else \
            "(" + "|".join(sorted(self.symbols)) + ")"
        return body + ("*" if self.star else "")


@dataclass(frozen=True)
class RolePattern:
    elements: tuple[PatternElement, ...]
    text: str = ""

    @classmethod
    def parse(cls, text: str) -> "RolePattern":
        """Read ``a (b|c)* d``; raises GrammarError at the column of a malformed part."""
        elements: list[PatternElement] = []
        pos = 0
        text_s = text.rstrip()
        while pos < len(text_s):
            m = _PAT_TOKEN.match(text_s, pos)
            if m is None or m.end() == pos:
                raise GrammarError(f"cannot read {text_s[pos:]!r} in role pattern",
                                   where=f"pattern:{pos + 1}", hint="write e.g. (walk|run)* catch shoot")
            col = m.start(m.lastindex) + 1 if m.lastindex else pos + 1
            if m.group(1):
                names: list[str] = []
                pos = m.end()
                expect_name = True
                while True:
                    m2 = _PAT_TOKEN.match(text_s, pos)
                    if m2 is None:
                        raise GrammarError("unclosed '(' in role pattern", where=f"pattern:{col}")
                    pos = m2.end()
                    if m2.group(5) and expect_name:
                        names.append(m2.group(5))
                        expect_name = False
                    elif m2.group(3) and not expect_name:
                        expect_name = True
                    elif m2.group(2) and not expect_name:
                        break
                    else:
                        raise GrammarError("malformed alternation in role pattern",
                                           where=f"pattern:{m2.start() + 1}",
                                           hint="write (a|b|c)")
                symbols = frozenset(names)
            elif m.group(5):
                symbols = frozenset([m.group(5)])
                pos = m.end()
            else:
                raise GrammarError(f"unexpected {m.group().strip()!r} in role pattern",
                                   where=f"pattern:{col}")
            star = False
            m3 = _PAT_TOKEN.match(text_s, pos)
            if m3 is not None and m3.group(4):
                star = True
                pos = m3.end()
            elements.append(PatternElement(symbols, star, col))
        return cls(tuple(elements), text)

    @classmethod
    def of(cls, elements: Sequence[str | Sequence[str] | PatternElement]) -> "RolePattern":
        """Build from a list: ``["walk", ("run", "walk"), "shoot"]`` (no stars)."""
        out = []
        for e in elements:
            if isinstance(e, PatternElement):
                out.append(e)
            elif isinstance(e, str):
                out.append(PatternElement(frozenset([e])))
            else:
                out.append(PatternElement(frozenset(e)))
        pattern = cls(tuple(out))
        return cls(pattern.elements, str(pattern))

    def __len__(self) -> int:
        return len(self.elements)

    def __str__(self) -> str:
        return " ".join(str(e) for e in self.elements)

    def symbols(self) -> frozenset[str]:
        out: frozenset[str] = frozenset()
        for e in self.elements:
            out |= e.symbols
        return out


def lcs_length(pattern: RolePattern, tokens: Sequence[str]) -> int:
    """Longest common subsequence of ``tokens`` and the star-free pattern (sets match members)."""
    sets = [e.symbols for e in pattern.elements]
    m = len(sets)
    prev = [0] * (m + 1)
    for tok in tokens:
        cur = [0] * (m + 1)
        for k in range(m):
            if tok in sets[k]:
                cur[k + 1] = prev[k] + 1
            else:
                a, b = prev[k + 1], cur[k]
                cur[k + 1] = a if a > b else b
        prev = cur
    return prev[m]


def g_user(pattern: RolePattern | str, tokens: Sequence[str]) -> int:
    """Eq. 3.8: length of the pattern (stars dropped) minus the LCS with ``tokens``."""
    if isinstance(pattern, str):
        pattern = RolePattern.parse(pattern)
    return len(pattern.elements) - lcs_length(pattern, tokens)
