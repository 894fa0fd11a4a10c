"""Synthesize / Update / Cancel / Bake play: the sketch or a diagram file -> an animated play.

Synthesize reads the Tactics board (``grease_pencil.read_diagram``) or a diagram file on
the main thread, runs ``synthesize`` in a worker thread (``blender_io.synthesis_job``,
which never touches bpy) and polls it from a modal timer: progress goes to the status bar and
the panel, Esc or the panel's Cancel button stops it. The result is applied on the main thread
in the operator's one undo step; a failed or cancelled run changes nothing. In background mode
(no event loop, no timers) ``execute`` runs the same job and waits for it (``operators._common
.JobOperator``).

Update re-synthesises from the plan stored in the scene by the last run (``init=``), so an edit
of the sketch keeps what still fits.

Chains, time limit and seed come from the add-on preferences (``preferences.py``) unless the
scene overrides them (``use_preferences`` off; setting a scene value turns it off):
``run_settings``. The settings of the last run are kept in ``last_settings``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import bpy

from .. import preferences
from ..blender_io import nla, play as play_mod, render
from ..blender_io.synthesis_job import JobInputs, SynthesisJob
from ..motion_grammar_addon.errors import MotionGrammarError
from ._common import CancelJobOperator, JobOperator, report_error, set_status_bar

log = logging.getLogger(__name__)


_OVERRIDABLE = ("chains", "time_limit", "seed")


def _use_preferences_changed(self, context) -> None:
    """Turning the override on: the scene's values start from the current preferences."""
    if self.use_preferences:
        return
    prefs = preferences.addon_preferences(context)
    if prefs is not None:
        for name in _OVERRIDABLE:
            setattr(self, name, getattr(prefs, name))


def _overrides(name: str):
    """Update callback of a scene value: setting it (panel or Python) makes the scene override
    the preferences; the other values are taken over from the preferences, so the effective
    settings change only in the value that was set."""
    def update(self, context) -> None:
        if not self.use_preferences:
            return
        value = getattr(self, name)
        self.use_preferences = False       # copies the preferences into all three
        setattr(self, name, value)
    return update


class MOTIONGRAMMAR_PG_synthesis(bpy.types.PropertyGroup):
    """Synthesis settings and the live status of a run (shown by the panel)."""

    source: bpy.props.EnumProperty(
        name="Source", items=[('SKETCH', "Sketch", "The Tactics Grease Pencil board"),
                              ('FILE', "Diagram file", "A diagram@1 JSON file")],
        default='SKETCH')
    diagram_file: bpy.props.StringProperty(name="Diagram", subtype='FILE_PATH')
    library_file: bpy.props.StringProperty(
        name="Library", subtype='FILE_PATH',
        description="Action library (.mglib); empty: the scene's library, else the shipped one")
    use_preferences: bpy.props.BoolProperty(
        name="Use preferences", default=True, update=_use_preferences_changed,
        description="Run with the add-on preferences' chains, time limit and seed. Off: this "
                    "scene's own values (setting one of them turns this off)")
    chains: preferences.chains_property(update=_overrides("chains"))
    time_limit: preferences.time_limit_property(update=_overrides("time_limit"))
    seed: preferences.seed_property(update=_overrides("seed"))
    running: bpy.props.BoolProperty(default=False, options={'SKIP_SAVE'})
    cancel_requested: bpy.props.BoolProperty(default=False, options={'SKIP_SAVE'})
    iteration: bpy.props.IntProperty(default=0, options={'SKIP_SAVE'})
    best_neg_log_p: bpy.props.FloatProperty(default=0.0, options={'SKIP_SAVE'})
    elapsed: bpy.props.FloatProperty(default=0.0, options={'SKIP_SAVE'})
    status: bpy.props.StringProperty(default="")
    last_feasible: bpy.props.BoolProperty(default=False)
    last_violations: bpy.props.IntProperty(default=0)
    last_settings: bpy.props.StringProperty(
        default="", description="Chains, time limit and seed of the last run, and their source")


def settings(context) -> MOTIONGRAMMAR_PG_synthesis:
    return context.scene.motion_grammar_synthesis


def run_library(context, props=None):
    """The library a run uses: the panel's Library file, else the scene's library, else the
    shipped one (the Script panel makes the same choice)."""
    from ..blender_io import library_store
    from ..motion_grammar_addon.library import default_library_path, load_library
    props = props or settings(context)
    if props.library_file:
        return load_library(Path(bpy.path.abspath(props.library_file)))
    if library_store.props(context.scene).library_file:
        return library_store.engine_library(context.scene)
    return load_library(default_library_path())


def _diagram(context, props):
    """The diagram to synthesise, read on the main thread; MotionGrammarError when unusable."""
    from ..motion_grammar_addon.errors import DiagramError
    if props.source == 'FILE':
        if not props.diagram_file:
            raise DiagramError("no diagram file chosen", where="Synthesis panel",
                               hint="pick a diagram@1 .json file or switch Source to Sketch")
        from ..motion_grammar_addon.tactics import load_diagram
        return load_diagram(Path(bpy.path.abspath(props.diagram_file)))
    from ..blender_io import grease_pencil
    read = grease_pencil.read_diagram(scene=context.scene)
    if not read.ok:
        from ..motion_grammar_addon.problems import Problem
        problems = read.problems or [Problem("the sketch has no players",
                                             "draw the players first")]
        raise DiagramError("the Tactics sketch cannot be synthesised", where="Tactics board",
                           problems=problems, hint=str(problems[0]))
    return read.diagram


def run_settings(context) -> preferences.SynthesisSettings:
    """Chains, time limit and seed the next run gets: the scene's override, else the add-on
    preferences (``preferences.synthesis_settings``)."""
    return preferences.synthesis_settings(settings(context),
                                          preferences.addon_preferences(context))


def job_inputs(context, *, update: bool) -> JobInputs:
    props = settings(context)
    run = run_settings(context)
    init = None
    if update:
        init = nla.stored_plan(context.scene)
        if init is None:
            raise MotionGrammarError("there is no earlier plan in this scene",
                                     where="Update", hint="press Synthesize first")
    return JobInputs(diagram=_diagram(context, props), library=run_library(context, props),
                     seed=run.seed, time_limit=run.time_limit, chains=run.chains, init=init)


def apply_result(context, job: SynthesisJob) -> str:
    """Build the play of a finished job (main thread). Returns a one-line summary."""
    result = job.result
    plan = result.plan
    scene = context.scene
    # the scene the synthesiser evaluated (SynthesisResult.scene, issue 13) is written as it
    # is, not evaluated again; the play camera frames it unless the animator has a camera of
    # their own
    play_mod.build_play(plan, job.inputs.library, scene,
                        scene_motion=result.scene,
                        frame_camera=render.animator_camera(scene) is None)
    props = settings(context)
    props.last_feasible = bool(result.feasible)
    props.last_violations = len(result.violations)
    return (f"{nla.play_name(plan)}: {len(plan['players'])} players, {plan['frame_count']} "
            f"frames, -log P {result.neg_log_p:.1f}, "
            f"{'feasible' if result.feasible else f'{len(result.violations)} violation(s)'}")


def reset_progress(props) -> None:
    """A new run: no cancel request, no iterations yet (panel properties)."""
    props.cancel_requested = False
    props.iteration, props.elapsed, props.best_neg_log_p = 0, 0.0, 0.0


def copy_progress(job: SynthesisJob, props) -> None:
    """The job's latest iteration, elapsed time and best -log P into the panel properties."""
    p = job.progress
    props.iteration = p.iteration
    props.elapsed = p.elapsed
    if p.best_neg_log_p is not None:
        props.best_neg_log_p = p.best_neg_log_p


def poll_into(job: SynthesisJob, props) -> tuple[str, str]:
    """One main-thread poll: copy the job's progress into the panel properties.

    Returns (state, status-bar text). A plain function so the modal loop's work is testable
    headless, where modal operators never run.
    """
    state = job.poll()
    copy_progress(job, props)
    p = job.progress
    best = "-" if p.best_neg_log_p is None else f"{p.best_neg_log_p:.1f}"
    return state, (f"Motion Grammar: iteration {p.iteration}, best -log P {best}, "
                   f"{p.elapsed:.1f} s (Esc to cancel)")


class _SynthesisBase(JobOperator):
    bl_options = {'REGISTER', 'UNDO'}
    _update = False
    job_settings = staticmethod(settings)
    starting_status = "Motion Grammar: synthesising... (Esc to cancel)"

    def _set_status(self, context, text: str | None) -> None:
        settings(context).status = text or ""
        set_status_bar(context, text)

    def _start(self, context) -> SynthesisJob | None:
        try:
            inputs = job_inputs(context, update=self._update)
        except MotionGrammarError as exc:
            report_error(self.report, exc)
            return None
        props = settings(context)
        reset_progress(props)
        props.last_settings = run_settings(context).describe()
        job = SynthesisJob(inputs).start()
        props.running = True
        return job

    def _poll_job(self, context, job: SynthesisJob) -> tuple[str, str]:
        return poll_into(job, settings(context))

    def _finish(self, context, job: SynthesisJob) -> set[str]:
        props = settings(context)
        props.running = False
        props.elapsed = job.progress.elapsed
        self._set_status(context, None)
        if job.state == "cancelled":
            props.status = "Cancelled: the scene was not changed"
            self.report({'WARNING'}, props.status)
            return {'CANCELLED'}
        if job.state == "failed":
            props.status = f"Failed: {job.error}"
            report_error(self.report, job.error)
            if not isinstance(job.error, MotionGrammarError):
                log.error("synthesis failed", exc_info=job.error)
            return {'CANCELLED'}
        try:
            summary = apply_result(context, job)
        except MotionGrammarError as exc:
            props.status = f"Failed: {exc}"
            return report_error(self.report, exc)
        props.status = summary
        self.report({'INFO'}, summary)
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_synthesize(_SynthesisBase, bpy.types.Operator):
    """Synthesise a play from the Tactics sketch (or a diagram file) and animate it"""

    bl_idname = "motion_grammar.synthesize"
    bl_label = "Synthesize"


class MOTIONGRAMMAR_OT_synthesize_update(_SynthesisBase, bpy.types.Operator):
    """Re-synthesise after editing the sketch, starting from the last plan of this scene"""

    bl_idname = "motion_grammar.synthesize_update"
    bl_label = "Update"
    _update = True


class MOTIONGRAMMAR_OT_synthesize_cancel(CancelJobOperator, bpy.types.Operator):
    """Stop the running synthesis; the scene stays as it was"""

    bl_idname = "motion_grammar.synthesize_cancel"
    bl_label = "Cancel synthesis"
    job_settings = staticmethod(settings)


class MOTIONGRAMMAR_OT_bake_play(bpy.types.Operator):
    """Bake every character's NLA stack of the last play into one action (for FBX/glTF export)"""

    bl_idname = "motion_grammar.bake_play"
    bl_label = "Bake play"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and nla.stored_plan(context.scene) is not None

    def execute(self, context):
        plan = nla.stored_plan(context.scene)
        try:
            baked = nla.bake_play(nla.play_name(plan), context.scene)
        except ValueError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, f"baked {len(baked)} characters: {', '.join(baked.values())}")
        return {'FINISHED'}


classes = (MOTIONGRAMMAR_PG_synthesis, MOTIONGRAMMAR_OT_synthesize,
           MOTIONGRAMMAR_OT_synthesize_update, MOTIONGRAMMAR_OT_synthesize_cancel,
           MOTIONGRAMMAR_OT_bake_play)


def register() -> None:
    bpy.types.Scene.motion_grammar_synthesis = bpy.props.PointerProperty(
        type=MOTIONGRAMMAR_PG_synthesis)


def unregister() -> None:
    if hasattr(bpy.types.Scene, "motion_grammar_synthesis"):
        del bpy.types.Scene.motion_grammar_synthesis
