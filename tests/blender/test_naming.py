"""One naming convention for everything the add-on registers (docs/ARCHITECTURE.md, Names):
classes ``MOTIONGRAMMAR_<OT|PT|PG|UL|FH|AP|MT>_<name>``, operators ``motion_grammar.<name>``,
properties on Blender types ``motion_grammar_<area>``."""

from __future__ import annotations

import re

import bpy

CLASS_NAME = re.compile(r"^MOTIONGRAMMAR_(OT|PT|PG|UL|FH|AP|MT)_[a-z0-9_]+$")


def _registered_classes(addon, mg) -> list[type]:
    modules = [mg("preferences")]
    for package in ("operators", "panels"):
        pkg = mg(package)
        modules += [mg(f"{package}.{name}") for name in pkg.MODULES]
    return [cls for module in modules for cls in getattr(module, "classes", ())]


def test_every_class_follows_the_convention(addon, mg):
    classes = _registered_classes(addon, mg)
    assert len(classes) > 30                     # the scan sees the add-on's classes
    assert all(cls.is_registered for cls in classes)
    bad = [cls.__name__ for cls in classes if not CLASS_NAME.match(cls.__name__)]
    assert not bad, bad
    operators = [cls for cls in classes if issubclass(cls, bpy.types.Operator)]
    assert operators and all(cls.bl_idname.startswith("motion_grammar.") for cls in operators)


def test_every_property_on_blender_types_is_motion_grammar_area(addon):
    """The add-on's properties on Scene and WindowManager (and nothing with the old ``mg_``
    prefix) are ``motion_grammar_<area>``."""
    found = {}
    for owner in (bpy.types.Scene, bpy.types.WindowManager, bpy.types.Object):
        names = [p.identifier for p in owner.bl_rna.properties]
        found[owner.__name__] = [n for n in names if n.startswith(("mg_", "motion_grammar"))]
    assert set(found["Scene"]) >= {"motion_grammar_library", "motion_grammar_grammar",
                                    "motion_grammar_synthesis", "motion_grammar_script",
                                    "motion_grammar_embedding"}
    assert found["WindowManager"] == ["motion_grammar_tactics"]
    for names in found.values():
        assert all(re.match(r"^motion_grammar_[a-z]+$", n) for n in names), found
