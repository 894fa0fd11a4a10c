"""Extraction accuracy of the script reader against scripts with expected action chains.

Each expected action is ``[verb, object, [[prep, target], ...]]`` under its character. An
expected action counts per field (character, verb, object, targets) when the reader produced
an action at the same position of the same character's chain with that field equal.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .extract import extract_script
from .model import ParsedScript

FIELDS = ("character", "verb", "object", "targets")


def chains(parsed: ParsedScript) -> dict[str, list[list[Any]]]:
    """The reader's chains in the expectation format (characters with no action left out)."""
    return {c.name: [[a.verb, a.object, [[t.prep, t.name] for t in a.targets]]
                     for a in c.actions]
            for c in parsed.characters if c.actions}


@dataclass
class Accuracy:
    scripts: int = 0
    exact_scripts: int = 0
    actions: int = 0
    correct: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FIELDS, 0))
    spurious_actions: int = 0
    mismatches: list[tuple[str, dict, dict]] = field(default_factory=list)

    def rate(self, name: str) -> float:
        return self.correct[name] / self.actions if self.actions else 1.0

    def table(self) -> str:
        rows = [f"scripts {self.scripts}, exactly right {self.exact_scripts}",
                f"expected actions {self.actions}, spurious actions {self.spurious_actions}"]
        rows += [f"{name:<10} {self.rate(name):6.1%}" for name in FIELDS]
        return "\n".join(rows)


def evaluate(path: Path, nlp: Any | None = None) -> Accuracy:
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    acc = Accuracy()
    for script in data["scripts"]:
        got = chains(extract_script(script["text"], nlp=nlp))
        want = script["expect"]
        acc.scripts += 1
        if got == want:
            acc.exact_scripts += 1
        else:
            acc.mismatches.append((script["text"], got, want))
        for name, expected in want.items():
            produced = got.get(name, [])
            for k, action in enumerate(expected):
                acc.actions += 1
                if k >= len(produced):
                    continue
                acc.correct["character"] += 1
                acc.correct["verb"] += produced[k][0] == action[0]
                acc.correct["object"] += produced[k][1] == action[1]
                acc.correct["targets"] += produced[k][2] == action[2]
        acc.spurious_actions += sum(max(0, len(v) - len(want.get(n, []))) for n, v in got.items())
    return acc
