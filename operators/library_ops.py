"""Library operators: import BVH clips (files, folder, CSV labels), load a library file,
preview a clip, statistics, rebuild, clear; File > Import entry and BVH drag-and-drop.

The work lives in ``blender_io.library_store``; operators only collect input, drive the
status-bar progress and report. Everything runs synchronously in ``execute`` (background
mode has no event loop, so there is no modal variant to test).
"""

from __future__ import annotations

import logging
from pathlib import Path

import bpy
from bpy.props import CollectionProperty, EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..blender_io import library_store
from ..motion_grammar_addon.errors import MotionGrammarError
from ._common import StatusProgress, report_error

log = logging.getLogger(__name__)

_UNITS = [
    ('auto', "Auto", "Guess the file unit from the skeleton's size"),
    ('cm', "Centimetres", "SNU and cmu16 files"),
    ('cmu', "CMU units", "Original CMU files (1 unit = 0.05644 m)"),
    ('m', "Metres", ""),
    ('inch', "Inches", ""),
]


def _run_import(op, context, work) -> set[str]:
    """Run one ``library_store`` step ``work(progress)`` with status-bar progress; report its
    ``ImportReport`` message, or the error (the scene is left as the step left it)."""
    with StatusProgress(context) as progress:
        try:
            report = work(progress)
        except MotionGrammarError as exc:
            return report_error(op.report, exc)
    op.report({'INFO'}, report.message())
    return {'FINISHED'}


class MOTIONGRAMMAR_OT_import_bvh(bpy.types.Operator, ImportHelper):
    """Import BVH clips into the scene's action library (labels from .lab, CSV or file names)"""

    bl_idname = "motion_grammar.import_bvh"
    bl_label = "Import BVH Clips"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh;*.csv", options={'HIDDEN'})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement,
                              options={'HIDDEN', 'SKIP_SAVE'})
    directory: StringProperty(subtype='DIR_PATH', options={'HIDDEN', 'SKIP_SAVE'})
    source: EnumProperty(
        name="Import", default='FILES',
        items=[('FILES', "Selected Files", "The selected BVH files (and labels CSVs)"),
               ('FOLDER', "Whole Folder", "Every labelled take in the folder (SNU layout: "
                                          "motion/ + annotation/*.lab, or <label>_*.bvh)")])
    labels_csv: StringProperty(name="Labels CSV", subtype='FILE_PATH',
                               description="file,start,end,label[,event_frame] per clip")
    label: StringProperty(name="Label", description="Label of files whose name has none")
    units: EnumProperty(name="Units", items=_UNITS, default='auto')

    def _entries(self) -> list[tuple[str, str, str]]:
        entries: list[tuple[str, str, str]] = []
        directory = Path(bpy.path.abspath(self.directory)) if self.directory else None
        if self.source == 'FOLDER':
            folder = directory or Path(bpy.path.abspath(self.filepath)).parent
            entries.append(('FOLDER', str(folder), ""))
        else:
            names = [f.name for f in self.files if f.name]
            paths = [directory / n for n in names] if directory else []
            if not paths and self.filepath:
                paths = [Path(bpy.path.abspath(self.filepath))]
            for path in paths:
                if path.is_dir():
                    entries.append(('FOLDER', str(path), ""))
                elif path.suffix.lower() == ".csv":
                    entries.append(('CSV', str(path), ""))
                else:
                    entries.append(('FILE', str(path), self.label.strip()))
        if self.labels_csv:
            entries.append(('CSV', bpy.path.abspath(self.labels_csv), ""))
        return entries

    def invoke(self, context, event):
        if self.directory and len(self.files):        # drag-and-drop (FileHandler) or script
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        entries = self._entries()
        if not entries:
            self.report({'ERROR'}, "nothing to import: select BVH files, a folder or a CSV")
            return {'CANCELLED'}
        missing = [p for kind, p, _ in entries if not Path(p).exists()]
        if missing:
            self.report({'ERROR'}, f"{missing[0]}: not found (check the path)")
            return {'CANCELLED'}
        return _run_import(self, context, lambda progress: library_store.import_sources(
            context.scene, entries, units=self.units, progress=progress))

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "source")
        layout.prop(self, "labels_csv")
        layout.prop(self, "label")
        layout.prop(self, "units")


class MOTIONGRAMMAR_OT_load_library(bpy.types.Operator, ImportHelper):
    """Load an engine library file (.mglib), e.g. the shipped sample library, into the scene"""

    bl_idname = "motion_grammar.load_library"
    bl_label = "Load Library File"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".mglib"
    filter_glob: StringProperty(default="*.mglib", options={'HIDDEN'})

    def invoke(self, context, event):
        if not self.filepath:
            from ..motion_grammar_addon.library import default_library_path

            self.filepath = str(default_library_path())
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        from ..motion_grammar_addon.library import default_library_path

        path = Path(bpy.path.abspath(self.filepath)) if self.filepath else default_library_path()
        return _run_import(self, context, lambda progress: library_store.load_library_file(
            context.scene, path, progress))


class MOTIONGRAMMAR_OT_preview_clip(bpy.types.Operator):
    """Play the clip on the reference armature (sets the scene frame range)"""

    bl_idname = "motion_grammar.preview_clip"
    bl_label = "Preview Clip"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Clip", default=-1, description="-1: the active clip of the list")

    @classmethod
    def poll(cls, context):
        return context.scene is not None and len(library_store.props(context.scene).clips) > 0

    def execute(self, context):
        lib_props = library_store.props(context.scene)
        index = lib_props.active_index if self.index < 0 else self.index
        try:
            library_store.preview_clip(context.scene, index)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        self.report({'INFO'}, f"previewing {lib_props.clips[index].name}")
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_library_stats(bpy.types.Operator):
    """Report clip counts per terminal, frames and thin terminals of the scene's library"""

    bl_idname = "motion_grammar.library_stats"
    bl_label = "Library Statistics"

    def execute(self, context):
        stats = library_store.statistics(context.scene)
        terms = ", ".join(f"{t} {n}" for t, n in stats["terminals"].items()) or "none"
        self.report({'INFO'}, f"{stats['clips']} clips, {stats['seconds']:.1f} s "
                              f"from {stats['source_takes']} takes; {terms}")
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_rebuild_library(bpy.types.Operator):
    """Build the engine library again from the recorded sources (adds missing clips)"""

    bl_idname = "motion_grammar.rebuild_library"
    bl_label = "Rebuild Library"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        return _run_import(self, context,
                           lambda progress: library_store.rebuild(context.scene, progress))


class MOTIONGRAMMAR_OT_clear_library(bpy.types.Operator):
    """Remove the scene's library: clip Actions, reference armature and clip table"""

    bl_idname = "motion_grammar.clear_library"
    bl_label = "Clear Library"
    bl_options = {'REGISTER', 'UNDO'}

    def invoke(self, context, event):
        return context.window_manager.invoke_confirm(self, event)

    def execute(self, context):
        library_store.clear(context.scene)
        return {'FINISHED'}


class MOTIONGRAMMAR_FH_bvh(bpy.types.FileHandler):
    """Drop .bvh files on the 3D viewport to add them to the library."""

    bl_idname = "MOTIONGRAMMAR_FH_bvh"
    bl_label = "Motion Grammar clips"
    bl_import_operator = "motion_grammar.import_bvh"
    bl_file_extensions = ".bvh"

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type == 'VIEW_3D'


def menu_import(self, context):
    self.layout.operator(MOTIONGRAMMAR_OT_import_bvh.bl_idname,
                         text="Motion Grammar clips (.bvh)")


classes = (
    *library_store.classes,
    MOTIONGRAMMAR_OT_import_bvh,
    MOTIONGRAMMAR_OT_load_library,
    MOTIONGRAMMAR_OT_preview_clip,
    MOTIONGRAMMAR_OT_library_stats,
    MOTIONGRAMMAR_OT_rebuild_library,
    MOTIONGRAMMAR_OT_clear_library,
    MOTIONGRAMMAR_FH_bvh,
)


def register() -> None:
    library_store.register()
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    library_store.unregister()
