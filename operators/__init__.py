"""Operators of the extension, one module per area.

REGISTRATION CONVENTION (operators/ and panels/ alike):
- Add your module's name to ``MODULES`` below (one line; order = registration order).
- The module exposes ``classes``: a tuple of bpy classes, registered in that order
  (PropertyGroups before the classes that point at them) and unregistered in reverse.
- Optional module-level ``register()`` / ``unregister()`` hooks run after the classes are
  registered / before they are unregistered: add Scene/WindowManager properties, menu entries
  (``bpy.types.TOPBAR_MT_file_import.append``) and app handlers there, and remove them again.
- Keep work out of import time; import the engine relatively (``from ..motion_grammar_addon``)
  and optional heavy packages (torch, spaCy, gensim) lazily inside ``execute``.
- bl_idname prefix: ``motion_grammar.``; class names ``MOTIONGRAMMAR_OT_<what>``. Blender
  files an operator under its RNA idname derived from ``bl_idname``, so a registration test
  checks ``hasattr(bpy.types, "MOTION_GRAMMAR_OT_<what>")`` (panels/lists/file handlers keep
  their ``bl_idname``/class name, e.g. ``MOTIONGRAMMAR_PT_library``). Never test
  ``hasattr(bpy.ops...)``: it is always True.
"""

from __future__ import annotations

from ..registration import load_modules, register_modules, unregister_modules

MODULES: tuple[str, ...] = (
    "library_ops",
    "tactics_ops",
    "grammar_ops",
    "synthesis_ops",
    "character_ops",
    "script_ops",
    "embedding_ops",
)


def register() -> None:
    register_modules(load_modules(__package__, MODULES))


def unregister() -> None:
    unregister_modules(load_modules(__package__, MODULES))
