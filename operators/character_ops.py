"""Characters: put a play on the user's own rigs, per player or per team, and export it.

*Assign character* takes an armature of the scene or a ``.blend``/``.fbx``/``.glb`` file
(optionally naming the armature) and, optionally, a JSON bone map, for one player, a team
(``offense``/``defense``) or every player (``*``). The rig is loaded and mapped before the
assignment is stored; a rig that cannot be mapped is refused with the mapping report and
nothing changes. The stored play is then rebuilt on the characters (one undo step).
Assignments live in the scene (``blender_io.retarget``), so Synthesize and Update keep them.
*Keep NLA strips* keys the characters as one NLA strip per player instead of the active
action (rebuilt, one undo step). *Export play* writes the play's characters to glTF
(``.glb``) or FBX.
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..blender_io import export, nla
from ..blender_io import retarget as retarget_io
from ..motion_grammar_addon.errors import MotionGrammarError
from ._common import report_error


def _rebuild(context) -> str | None:
    """Re-apply the scene's stored plan (Update without re-synthesis); the play's name."""
    plan = nla.stored_plan(context.scene)
    if plan is None:
        return None
    from . import synthesis_ops
    library = synthesis_ops.run_library(context)
    nla.apply_plan(plan, library, scene=context.scene)
    return nla.play_name(plan)


def _check(context, source: retarget_io.CharacterSource) -> None:
    """Load and map the character now (RetargetError with the report if it cannot be used);
    a file's objects are removed again when it fails."""
    before = set(bpy.data.objects)
    try:
        template = retarget_io.load_template(source, context.scene)
        override = retarget_io.load_map(source.map) if source.map else None
        rig = retarget_io.target_rig(template)
        retarget_io.require(retarget_io.map_bones(template.name, rig.bones, list(rig.parents),
                                                  override, map_source=source.map or "bone map"))
    except MotionGrammarError:
        for obj in [o for o in bpy.data.objects if o not in before]:
            bpy.data.objects.remove(obj, do_unlink=True)
        raise


class MOTIONGRAMMAR_OT_character_assign(bpy.types.Operator):
    """Put a player, a team or every player on your own character (an armature of the scene
    or of a .blend, .fbx or .glb file)"""

    bl_idname = "motion_grammar.character_assign"
    bl_label = "Assign Character"
    bl_options = {'REGISTER', 'UNDO'}

    target: StringProperty(name="Players", default="*",
                           description="A player id (A1), a team (offense, defense) or * for "
                                       "every player")
    source: EnumProperty(name="From", items=[('SCENE', "Scene", "An armature in this scene"),
                                             ('FILE', "File", "A .blend, .fbx or .glb file")],
                         default='SCENE')
    object_name: StringProperty(name="Armature",
                                description="The armature (in the file: optional when it has "
                                            "only one)")
    filepath: StringProperty(name="File", subtype='FILE_PATH')
    map_path: StringProperty(name="Bone map", subtype='FILE_PATH',
                             description="Optional JSON map {\"roles\": {\"hips\": \"bone\"}} "
                                         "completing the automatic bone names")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self, width=420)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "target")
        layout.prop(self, "source", expand=True)
        if self.source == 'SCENE':
            layout.prop_search(self, "object_name", context.scene, "objects")
        else:
            layout.prop(self, "filepath")
            layout.prop(self, "object_name")
        layout.prop(self, "map_path")

    def execute(self, context):
        source = retarget_io.CharacterSource(
            file=self.filepath or None if self.source == 'FILE' else None,
            object=self.object_name or None, map=self.map_path or None)
        try:
            _check(context, source)
            previous = retarget_io.assignments(context.scene)
            retarget_io.assign(context.scene, self.target.strip() or "*", source)
            try:
                play = _rebuild(context)
            except MotionGrammarError:
                retarget_io.set_assignments(context.scene, previous)
                raise
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        self.report({'INFO'}, f"{self.target}: {source.label()}"
                    + (f" (play {play!r} rebuilt)" if play else ""))
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_character_clear(bpy.types.Operator):
    """Put these players back on the add-on's own mannequins"""

    bl_idname = "motion_grammar.character_clear"
    bl_label = "Clear Character"
    bl_options = {'REGISTER', 'UNDO'}

    target: StringProperty(name="Players", default="*")

    def execute(self, context):
        retarget_io.assign(context.scene, self.target, None)
        try:
            _rebuild(context)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_character_strips(bpy.types.Operator):
    """Key the characters as one NLA strip per player (for NLA editing) or as each player's
    active action (the default, what exporters and game engines expect)"""

    bl_idname = "motion_grammar.character_strips"
    bl_label = "Keep NLA Strips"
    bl_options = {'REGISTER', 'UNDO'}

    keep: BoolProperty(name="Keep NLA strips", default=True)

    def execute(self, context):
        previous = retarget_io.keep_strips(context.scene)
        retarget_io.set_keep_strips(context.scene, self.keep)
        try:
            if retarget_io.assignments(context.scene):
                _rebuild(context)
        except MotionGrammarError as exc:
            retarget_io.set_keep_strips(context.scene, previous)
            return report_error(self.report, exc)
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_export_play(bpy.types.Operator):
    """Export the play's characters with one animation per player (glTF or FBX)"""

    bl_idname = "motion_grammar.export_play"
    bl_label = "Export Play"
    bl_options = {'REGISTER'}

    filepath: StringProperty(subtype='FILE_PATH')
    format: EnumProperty(name="Format", items=[('glb', "glTF (.glb)", ""), ('fbx', "FBX", "")],
                         default='glb')
    per_player: BoolProperty(name="One file per player", default=False)

    def invoke(self, context, event):
        plan = nla.stored_plan(context.scene)
        name = nla.play_name(plan) if plan else "play"
        self.filepath = bpy.path.abspath(f"//{bpy.path.clean_name(name)}.{self.format}")
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        plan = nla.stored_plan(context.scene)
        if plan is None:
            self.report({'ERROR'}, "there is no play in this scene (press Synthesize first)")
            return {'CANCELLED'}
        try:
            files = export.export_play(nla.play_name(plan), bpy.path.abspath(self.filepath),
                                       self.format, context.scene, per_player=self.per_player)
        except (MotionGrammarError, ValueError, RuntimeError) as exc:
            return report_error(self.report, exc)
        self.report({'INFO'}, "exported " + ", ".join(str(f) for f in files))
        return {'FINISHED'}


classes = (MOTIONGRAMMAR_OT_character_assign, MOTIONGRAMMAR_OT_character_clear,
           MOTIONGRAMMAR_OT_character_strips, MOTIONGRAMMAR_OT_export_play)
