"""Sidebar tab "Motion Grammar" > Grammar: validate the active armature's strip sequence and
append one of the suggested next actions. Drawing only; ``operators.grammar_ops`` works."""

from __future__ import annotations

import bpy

from ..blender_io import sequence
from ..operators import grammar_ops
from ._common import SidebarPanel


class MOTIONGRAMMAR_PT_grammar(SidebarPanel, bpy.types.Panel):
    bl_idname = "MOTIONGRAMMAR_PT_grammar"
    bl_label = "Grammar"

    def draw(self, context):
        layout = self.layout
        gp = grammar_ops.props(context.scene)
        col = layout.column(align=True)
        col.prop(gp, "grammar")
        col.prop(gp, "role")
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            layout.label(text="Select an armature with NLA strips", icon='INFO')
            return
        tokens = sequence.action_string(obj)
        box = layout.box()
        box.label(text=f"{obj.name}: {len(tokens)} strip(s)", icon='NLA')
        if tokens:
            box.label(text=" ".join(tokens[-6:]) if len(tokens) <= 6
                      else "... " + " ".join(tokens[-6:]))
        row = layout.row(align=True)
        row.operator("motion_grammar.validate_sequence", icon='CHECKMARK')
        row.operator("motion_grammar.suggest_next", icon='LIGHT')
        current = gp.checked_object == obj.name and gp.checked_sequence == " ".join(tokens)
        if not gp.message or not current:
            return
        icon = 'CHECKMARK' if gp.valid else ('ERROR' if gp.fail_index < len(tokens) else 'INFO')
        layout.label(text=gp.message, icon=icon)
        if gp.suggestions:
            col = layout.column(align=True)
            col.label(text="Next action:")
            for item in gp.suggestions:
                row = col.row(align=True)
                op = row.operator("motion_grammar.append_action", text=item.name, icon='ADD')
                op.terminal = item.name
                row.label(text=f"{item.clips} clip(s)")
                row.enabled = item.clips > 0


classes = (MOTIONGRAMMAR_PT_grammar,)
