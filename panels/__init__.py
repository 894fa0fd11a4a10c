"""Sidebar (N-panel) panels of the extension, tab "Motion Grammar", one module per area.

REGISTRATION CONVENTION: the same as ``operators/__init__.py`` (read it): add your module to
``MODULES``; the module exposes ``classes`` and optional ``register()``/``unregister()`` hooks.
Panels use ``bl_space_type = 'VIEW_3D'``, ``bl_region_type = 'UI'``,
``bl_category = "Motion Grammar"`` (``panels.library_panel.CATEGORY``); sub-panels set
``bl_parent_id``. Order in ``MODULES`` is the order of the panels in the tab.
"""

from __future__ import annotations

from ..registration import load_modules, register_modules, unregister_modules

MODULES: tuple[str, ...] = (
    "library_panel",
    "tactics_panel",
    "grammar_panel",
    "synthesis_panel",
    "characters_panel",
    "script_panel",
    "embedding_panel",
)


def register() -> None:
    register_modules(load_modules(__package__, MODULES))


def unregister() -> None:
    unregister_modules(load_modules(__package__, MODULES))
