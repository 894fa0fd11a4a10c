"""Synthesis > Characters: which players are on which of the user's rigs, assign, export."""

from __future__ import annotations

import bpy

from ..blender_io import retarget as retarget_io
from ._common import SidebarPanel

KEY_LABELS = {"*": "Every player", "offense": "Offense", "defense": "Defense"}


def assignment_lines(scene) -> list[tuple[str, str]]:
    """(key, "label: source") rows the panel shows (plain function, testable headless)."""
    rows = []
    for key, source in sorted(retarget_io.assignments(scene).items()):
        label = KEY_LABELS.get(key, key)
        extra = f" + map {bpy.path.basename(source.map)}" if source.map else ""
        rows.append((key, f"{label}: {source.label()}{extra}"))
    return rows


class MOTIONGRAMMAR_PT_characters(SidebarPanel, bpy.types.Panel):
    bl_idname = "MOTIONGRAMMAR_PT_characters"
    bl_label = "Characters"
    bl_parent_id = "MOTIONGRAMMAR_PT_synthesis"

    def draw(self, context):
        layout = self.layout
        rows = assignment_lines(context.scene)
        if not rows:
            layout.label(text="The add-on's own players", icon='ARMATURE_DATA')
        for key, text in rows:
            row = layout.row(align=True)
            row.label(text=text, icon='OUTLINER_OB_ARMATURE')
            row.operator("motion_grammar.character_clear", text="", icon='X').target = key
        layout.operator("motion_grammar.character_assign", icon='ADD')
        keep = retarget_io.keep_strips(context.scene)
        layout.operator("motion_grammar.character_strips", text="Keep NLA Strips",
                        icon='NLA', depress=keep).keep = not keep
        row = layout.row(align=True)
        row.operator("motion_grammar.export_play", text="Export glTF").format = 'glb'
        row.operator("motion_grammar.export_play", text="Export FBX").format = 'fbx'


classes = (MOTIONGRAMMAR_PT_characters,)
