"""What changed between two versions of a diagram, for incremental updates (thesis 3.5).

After a small edit (a moved circle, a bent path) the synthesiser can keep the action strings
of every player whose *structure* did not change and re-place only the geometry. A change is
structural for a player when its sequence of elements (types, partners, steps) or its role
pattern changed (moving a shooter out of layup range turns ``layup`` into ``shoot``);
geometric when only positions, paths or facing moved.
"""

from __future__ import annotations

from dataclasses import dataclass

from .model import Diagram, Element


@dataclass(frozen=True)
class DiagramChanges:
    """``structural``: players whose role must be rebuilt; ``geometric``: players whose
    positions, paths or facing moved (structure kept); ``added`` / ``removed`` players."""

    structural: frozenset[str]
    geometric: frozenset[str]
    added: frozenset[str]
    removed: frozenset[str]

    @property
    def unchanged(self) -> bool:
        return not (self.structural or self.geometric or self.added or self.removed)


def _shape(e: Element) -> tuple:
    return (e.type, e.player, e.to, e.on, e.step)


def _involving(d: Diagram, pid: str) -> list[Element]:
    return [e for e in d.elements if pid in e.participants() or e.on == pid]


def _patterns(d: Diagram) -> dict[str, str]:
    from ..errors import DiagramError
    from .analysis import analyse
    try:
        return analyse(d, None).pattern_text
    except DiagramError:
        return {}


def diagram_changes(old: Diagram, new: Diagram) -> DiagramChanges:
    """Compare two diagrams player by player (see the module docstring)."""
    old_ids, new_ids = set(old.player_ids), set(new.player_ids)
    structural: set[str] = set()
    geometric: set[str] = set()
    for pid in old_ids & new_ids:
        po, pn = old.player(pid), new.player(pid)
        eo, en = _involving(old, pid), _involving(new, pid)
        if po.team != pn.team or po.marks != pn.marks or [_shape(e) for e in eo] != \
                [_shape(e) for e in en]:
            structural.add(pid)
        elif po.at != pn.at or po.facing != pn.facing or any(
                a.path != b.path for a, b in zip(eo, en)):
            geometric.add(pid)
    # geometry can change structure too: a shot moved out of 2.5 m is no longer a layup
    old_text, new_text = _patterns(old), _patterns(new)
    for pid in list(geometric):
        if old_text.get(pid) != new_text.get(pid):
            geometric.discard(pid)
            structural.add(pid)
    return DiagramChanges(structural=frozenset(structural), geometric=frozenset(geometric),
                          added=frozenset(new_ids - old_ids),
                          removed=frozenset(old_ids - new_ids))
