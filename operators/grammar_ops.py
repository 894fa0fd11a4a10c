"""Grammar operators: validate an armature's NLA strip sequence, suggest the next action and
append a library clip of a suggested terminal.

The action string and the appended strip are ``blender_io.sequence``'s; the grammar is the
scene's choice (a shipped name or a ``.mg`` path) and the start symbol comes from the rig's
``mg_team`` (set by ``blender_io.characters``) unless the panel names a role
(``Grammar.start_for``).
"""

from __future__ import annotations

import logging

import bpy
from bpy.props import BoolProperty, CollectionProperty, IntProperty, PointerProperty, StringProperty

from ..blender_io import sequence
from ..motion_grammar_addon.errors import MotionGrammarError
from ..motion_grammar_addon.grammar.model import AUTO_ROLE
from ._common import report_error

log = logging.getLogger(__name__)


class MOTIONGRAMMAR_PG_grammar_suggestion(bpy.types.PropertyGroup):
    """One terminal that may come next (``name``) and how many library clips it has."""

    clips: IntProperty(name="Clips")


class MOTIONGRAMMAR_PG_grammar(bpy.types.PropertyGroup):
    grammar: StringProperty(name="Grammar", default="basketball",
                            description="Shipped grammar (basketball, basketball_appendix, carry) or a .mg file")
    role: StringProperty(name="Role", default=AUTO_ROLE,
                         description="Start role (offense, defense, actor, ...) or a start "
                                     "symbol; 'auto' reads the rig's team")
    checked_object: StringProperty()
    checked_sequence: StringProperty(description="Action string that was last checked")
    message: StringProperty(name="Result")
    valid: BoolProperty()
    complete: BoolProperty()
    fail_index: IntProperty(default=-1)
    suggestions: CollectionProperty(type=MOTIONGRAMMAR_PG_grammar_suggestion)


def props(scene) -> MOTIONGRAMMAR_PG_grammar:
    return scene.motion_grammar_grammar


def load_scene_grammar(scene):
    from ..motion_grammar_addon.grammar import load_grammar

    path = props(scene).grammar.strip() or "basketball"
    if path.endswith(".mg"):
        path = bpy.path.abspath(path)
    return load_grammar(path)


def check_object(scene, obj):
    """Diagnose ``obj``'s strip sequence and store the result in the scene's grammar props."""
    grammar = load_scene_grammar(scene)
    start = grammar.start_for(props(scene).role, obj.get("mg_team") if obj is not None else None)
    tokens = sequence.action_string(obj)
    report = grammar.diagnose(tokens, start)
    gp = props(scene)
    gp.checked_object = obj.name
    gp.checked_sequence = " ".join(tokens)
    gp.valid = report.valid
    gp.fail_index = -1 if report.fail_index is None else report.fail_index
    gp.message = f"{start}: {report.message()}"
    gp.complete = report.valid
    counts = sequence.clip_counts(scene)
    gp.suggestions.clear()
    for terminal in sorted(report.continuations):
        item = gp.suggestions.add()
        item.name = terminal
        item.clips = counts.get(terminal, 0)
    for k, strip in enumerate(sequence.strip_sequence(obj)):
        strip.select = report.broken and k == report.fail_index
    return report, tokens, start


# ------------------------------------------------------------------ operators
def _armature(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == 'ARMATURE' else None


class _ArmatureOperator:
    """Mixin: an operator on the active armature's strip sequence."""

    @classmethod
    def poll(cls, context):
        return _armature(context) is not None


class _CheckOperator(_ArmatureOperator):
    """Mixin: diagnose the active armature's strip sequence (stored in the scene's grammar
    props, which the panel shows), then ``_tell`` the user the outcome."""

    def _tell(self, obj, report, tokens, gp) -> None:
        raise NotImplementedError

    def execute(self, context):
        obj = _armature(context)
        try:
            report, tokens, _start = check_object(context.scene, obj)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        self._tell(obj, report, tokens, props(context.scene))
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_validate_sequence(_CheckOperator, bpy.types.Operator):
    """Check whether the active armature's NLA strip sequence parses in the grammar, and where
    it breaks (the breaking strip is selected)"""

    bl_idname = "motion_grammar.validate_sequence"
    bl_label = "Validate Sequence"

    def _tell(self, obj, report, tokens, gp) -> None:
        self.report({'INFO'} if report.valid else {'WARNING'}, f"{obj.name}: {gp.message}")


class MOTIONGRAMMAR_OT_suggest_next(_CheckOperator, bpy.types.Operator):
    """List the actions that may follow the active armature's strip sequence"""

    bl_idname = "motion_grammar.suggest_next"
    bl_label = "Suggest Next Action"

    def _tell(self, obj, report, tokens, gp) -> None:
        if report.broken:
            self.report({'WARNING'}, f"{obj.name}: nothing can follow: {gp.message}")
        else:
            names = ", ".join(s.name for s in gp.suggestions) or "nothing"
            done = " (already complete)" if gp.complete else ""
            self.report({'INFO'}, f"{obj.name}{done}: next can be {names}")


class MOTIONGRAMMAR_OT_append_action(_ArmatureOperator, bpy.types.Operator):
    """Append a library clip of this terminal after the last strip of the active armature"""

    bl_idname = "motion_grammar.append_action"
    bl_label = "Append Action"
    bl_options = {'REGISTER', 'UNDO'}

    terminal: StringProperty(name="Terminal")
    clip_id: StringProperty(name="Clip", description="Library clip id (empty: pick one)")

    def execute(self, context):
        obj = _armature(context)
        terminal = self.terminal.strip()
        try:
            grammar = load_scene_grammar(context.scene)
            if not grammar.is_terminal(terminal):
                self.report({'ERROR'}, f"'{terminal}' is not a terminal of grammar "
                                       f"'{grammar.name}'")
                return {'CANCELLED'}
            strip, placed = sequence.append_clip(context.scene, obj, terminal,
                                                 self.clip_id.strip())
            report, _, _ = check_object(context.scene, obj)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        level = 'INFO' if report.valid or report.fail_index == len(report.tokens) else 'WARNING'
        where = "continuing from the previous strip" if placed else "at its capture location"
        self.report({level}, f"appended {strip.name} at frame {int(strip.frame_start)} "
                             f"({where}); {props(context.scene).message}")
        return {'FINISHED'}


classes = (MOTIONGRAMMAR_PG_grammar_suggestion, MOTIONGRAMMAR_PG_grammar,
           MOTIONGRAMMAR_OT_validate_sequence, MOTIONGRAMMAR_OT_suggest_next, MOTIONGRAMMAR_OT_append_action)


def register() -> None:
    bpy.types.Scene.motion_grammar_grammar = PointerProperty(type=MOTIONGRAMMAR_PG_grammar)


def unregister() -> None:
    if hasattr(bpy.types.Scene, "motion_grammar_grammar"):
        del bpy.types.Scene.motion_grammar_grammar
