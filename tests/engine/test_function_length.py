"""No function in the repository is over 80 lines unless a comment in it says why.

The reason is written next to the code as a comment starting ``# Over 80 lines`` (for
example the tempering round loop, kept whole so seeded plans stay bit-identical).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 80
SKIP = {".venv", ".venv-blender5", ".venv-min45", ".venv-min50", ".scratch", ".git",
        "node_modules", "dist", "out"}
REASON = re.compile(r"#\s*over 80 lines\b", re.IGNORECASE)


def long_functions() -> list[str]:
    """``path:line name (N lines)`` of every function over LIMIT lines without a reason."""
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if SKIP.intersection(path.relative_to(ROOT).parts):
            continue
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text, filename=str(path))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            length = node.end_lineno - node.lineno + 1
            body = "\n".join(lines[node.lineno - 1:node.end_lineno])
            if length > LIMIT and not REASON.search(body):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} "
                             f"({length} lines)")
    return found


def test_no_long_function_without_a_written_reason():
    assert not long_functions(), "split these or write '# Over 80 lines ...: why' in them: " \
        + "; ".join(long_functions())


def test_the_rule_sees_long_functions():
    """The scan is not blind: the known long functions with a reason are over the limit."""
    text = (ROOT / "motion_grammar_addon" / "synthesis" / "tempering.py").read_text()
    (node,) = [n for n in ast.walk(ast.parse(text))
               if isinstance(n, ast.FunctionDef) and n.name == "run_tempering"]
    assert node.end_lineno - node.lineno + 1 > LIMIT
    assert REASON.search(text)
