"""Sidebar tab "Motion Grammar" > Library: import, clip list (filter by terminal), preview,
statistics. Drawing only; the operators in ``operators.library_ops`` do the work."""

from __future__ import annotations

import bpy

from ..blender_io import library_store
from ._common import CATEGORY, SidebarPanel, draw_lines  # noqa: F401  (CATEGORY: public name)


def filter_clip_flags(items, name_filter: str, terminal: str, flag: int) -> list[int]:
    """UIList flags: clips whose id contains ``name_filter`` and whose terminal is ``terminal``.

    A plain function so it can be tested without drawing (panels never draw headless).
    """
    needle = name_filter.lower().strip("*")
    wanted = terminal.strip().lower()
    flags = []
    for item in items:
        ok = (not needle or needle in item.name.lower()) and \
             (not wanted or item.terminal.lower() == wanted)
        flags.append(flag if ok else 0)
    return flags


class MOTIONGRAMMAR_UL_clips(bpy.types.UIList):
    """Clips with terminal, length and source; filter by text and by terminal."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        split = row.split(factor=0.45)
        split.label(text=item.name, icon='ACTION')
        right = split.split(factor=0.4)
        right.label(text=item.terminal)
        rest = right.split(factor=0.35)
        rest.label(text=str(item.length))
        rest.label(text=item.source.rsplit("/", 1)[-1])

    def draw_filter(self, context, layout):
        row = layout.row(align=True)
        row.prop(self, "filter_name", text="")
        row.prop(data_of(context), "filter_terminal", text="", icon='FILTER')

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        flags = filter_clip_flags(items, self.filter_name, data.filter_terminal,
                                  self.bitflag_filter_item)
        return flags, []


def data_of(context):
    return library_store.props(context.scene)


class MOTIONGRAMMAR_PT_library(SidebarPanel, bpy.types.Panel):
    bl_idname = "MOTIONGRAMMAR_PT_library"
    bl_label = "Library"

    def draw(self, context):
        layout = self.layout
        lib_props = data_of(context)
        row = layout.row(align=True)
        op = row.operator("motion_grammar.import_bvh", text="Files", icon='IMPORT')
        op.source = 'FILES'
        op = row.operator("motion_grammar.import_bvh", text="Folder", icon='FILE_FOLDER')
        op.source = 'FOLDER'
        row.operator("motion_grammar.load_library", text="", icon='ASSET_MANAGER')
        layout.template_list("MOTIONGRAMMAR_UL_clips", "", lib_props, "clips",
                             lib_props, "active_index", rows=6)
        row = layout.row(align=True)
        row.operator("motion_grammar.preview_clip", icon='PLAY')
        row.operator("motion_grammar.rebuild_library", text="", icon='FILE_REFRESH')
        row.operator("motion_grammar.clear_library", text="", icon='TRASH')
        if lib_props.library_file:
            layout.label(text=bpy.path.basename(lib_props.library_file), icon='FILE')


def clip_details(item) -> list[str]:
    """Lines describing one stored clip (label, source range, events, partner, ball hand)."""
    lines = [f"{item.terminal} ({item.label})", f"{item.source} [{item.start}, {item.end}]",
             f"{item.length} frames"]
    events = library_store.clip_events(item)
    if events:
        lines.append("events: " + ", ".join(f"{k} @{v}" for k, v in sorted(events.items())))
    if item.partner:
        lines.append(f"partner: {item.partner}")
    if item.ball_hand:
        lines.append(f"ball: {item.ball_hand} hand")
    return lines


class MOTIONGRAMMAR_PT_library_clip(SidebarPanel, bpy.types.Panel):
    bl_idname = "MOTIONGRAMMAR_PT_library_clip"
    bl_label = "Clip"
    bl_parent_id = "MOTIONGRAMMAR_PT_library"

    @classmethod
    def poll(cls, context):
        lib_props = data_of(context)
        return 0 <= lib_props.active_index < len(lib_props.clips)

    def draw(self, context):
        lib_props = data_of(context)
        draw_lines(self.layout.column(align=True),
                   clip_details(lib_props.clips[lib_props.active_index]))


class MOTIONGRAMMAR_PT_library_stats(SidebarPanel, bpy.types.Panel):
    bl_idname = "MOTIONGRAMMAR_PT_library_stats"
    bl_label = "Statistics"
    bl_parent_id = "MOTIONGRAMMAR_PT_library"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        stats = library_store.statistics(context.scene)
        col = self.layout.column(align=True)
        col.label(text=f"{stats['clips']} clips, {stats['seconds']:.1f} s, "
                       f"{stats['source_takes']} takes")
        for terminal, count in stats["terminals"].items():
            icon = 'ERROR' if terminal in stats["thin"] else 'DOT'
            col.label(text=f"{terminal}: {count}", icon=icon)
        lib_props = data_of(context)
        if len(lib_props.sources):
            col.separator()
            for source in lib_props.sources:
                icon = {'FOLDER': 'FILE_FOLDER', 'CSV': 'FILE_TEXT', 'LIBRARY': 'ASSET_MANAGER'}
                col.label(text=bpy.path.basename(source.path.rstrip("/")) or source.path,
                          icon=icon.get(source.kind, 'FILE'))


classes = (MOTIONGRAMMAR_UL_clips, MOTIONGRAMMAR_PT_library, MOTIONGRAMMAR_PT_library_clip,
           MOTIONGRAMMAR_PT_library_stats)
