"""What every sidebar panel shares: the tab, and drawing lines of text and a job's status.

Not a panel module itself (it is not in ``MODULES`` and has no ``classes``): ``SidebarPanel``
becomes a panel only combined with ``bpy.types.Panel`` in an area's module.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

CATEGORY = "Motion Grammar"


class SidebarPanel:
    """Mixin: a panel in the 3D viewport's sidebar (N panel), tab "Motion Grammar"."""

    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = CATEGORY


def draw_lines(layout, lines: Iterable[str], icon: str = 'NONE') -> None:
    """One label a line; ``icon`` on the first line only."""
    for k, line in enumerate(lines):
        layout.label(text=line, icon=icon if k == 0 else 'NONE')


def job_status_lines(props: Any, running: Callable[[Any], list[str]]) -> list[str]:
    """What a panel shows about its background job (``props.running``, ``props.status``):
    ``running(props)`` while it runs, else the last result or error (nothing before the
    first run). A plain function so it is testable headless (panels never draw there)."""
    if props.running:
        return running(props)
    return [props.status] if props.status else []
