"""Motion embedding in Blender: Train embedding, Discover clips, review, Add accepted to library.

Train embedding reads the scene library's sources (SNU-layout folders as they are, every other
labelled source as library segments) or a chosen folder and trains the engine's autoencoder
and temporal head in a worker thread that never touches bpy
(``blender_io.embedding_job.TrainingJob``); a modal timer shows the engine's ``Progress``
(stage, epoch, loss or validation accuracy, elapsed) in the status bar and the panel; Esc or
the panel's Cancel sets the job's ``CancelToken``. Only a finished run writes the model. In
background mode ``execute`` runs the same job and waits. Training needs torch; discovering
does not (the model runs in numpy).

Discover clips runs the engine's one discovery path (``embedding.discover.propose_clips``)
with the scene's model or the shipped one on the active take armature or a BVH file
(imported as an armature + Action, ``blender_io.takes``). Everything that can fail (model,
skeleton check, reading) happens before the scene is touched. Each proposed clip becomes a
timeline marker ``"<terminal> <confidence>"`` and a row of the review list with its
confidence and the two best terminals: one click accepts it, rejects it or relabels it as the
runner-up (or any grammar terminal). Add accepted to library appends them, with event frames
estimated from the motion (``embedding.events``), to a labels CSV
(``file,start,end,label,event_frame``) beside the .blend and imports it as a library source:
clip ids are ``<take>:<start>-<end>:<label>``, so a second press adds nothing.
"""

from __future__ import annotations

import csv
import logging
import os
import uuid
from pathlib import Path

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       IntProperty, PointerProperty, StringProperty)
from bpy_extras.io_utils import ImportHelper

from ..blender_io import library_store
from ..blender_io.embedding_job import TrainingJob, TrainInputs
from ..blender_io.takes import (TAKE_FRAME_START, find_take, import_take, take_frame_start,
                                take_source)
from ..motion_grammar_addon.embedding.discover import clip_events, propose_clips
from ..motion_grammar_addon.errors import LibraryError, MotionGrammarError
from ..motion_grammar_addon.library.build import clip_id_of
from ..motion_grammar_addon.library.terminals import BASKETBALL_TERMINALS
from ._common import CancelJobOperator, JobOperator, StatusProgress, report_error

log = logging.getLogger(__name__)

MODEL_SUFFIX = ".mgemb"
DISCOVERED_CSV_SUFFIX = "_discovered_clips.csv"
CSV_HEADER = ("file", "start", "end", "label", "event_frame")

_TERMINAL_ITEMS = [(t, t.replace("_", " "), f"Label the clip '{t}'") for t in BASKETBALL_TERMINALS]
_STATE_ITEMS = [
    ('PENDING', "Pending", "Not reviewed yet", 'RADIOBUT_OFF', 0),
    ('ACCEPTED', "Accept", "Add this clip to the library", 'CHECKMARK', 1),
    ('REJECTED', "Reject", "Do not use this clip", 'X', 2),
]


# ====================================================================== stored data (RNA)
def _scene_of(item):
    return item.id_data if isinstance(item.id_data, bpy.types.Scene) else bpy.context.scene


def _on_review_change(item, context) -> None:
    scene = _scene_of(item)
    if not settings_of(scene).bulk_update:
        sync_markers(scene)


def _on_active_change(props, context) -> None:
    scene = _scene_of(props)
    if not 0 <= props.active_index < len(props.proposals) or props.bulk_update:
        return
    item = props.proposals[props.active_index]
    first = props.take_frame_start + item.start
    if props.loop_active:            # playback loops over the selected clip while reviewing
        scene.use_preview_range = True
        scene.frame_preview_start = first
        scene.frame_preview_end = props.take_frame_start + item.end
    scene.frame_current = first
    for marker in scene.timeline_markers:
        marker.select = marker.name == item.marker and marker.frame == marker_frame(props, item)


class MOTIONGRAMMAR_PG_proposed_clip(bpy.types.PropertyGroup):
    """One clip proposed by the embedding; frames are the take's (source BVH) frames."""

    start: IntProperty(name="Start", description="First frame in the take (0-based)")
    end: IntProperty(name="End", description="Last frame in the take (inclusive)")
    proposed: StringProperty(name="Proposed", description="Terminal the model proposed")
    confidence: FloatProperty(name="Confidence", min=0.0, max=1.0, precision=2,
                              description="Mean probability of the proposed terminal over "
                                          "the clip")
    second: StringProperty(name="Runner-up", description="The second most probable terminal")
    second_confidence: FloatProperty(name="Runner-up confidence", min=0.0, max=1.0,
                                     precision=2, description="Its mean probability")
    event: StringProperty(name="Event", description="Event frame given to the library clip")
    terminal: EnumProperty(name="Terminal", items=_TERMINAL_ITEMS, update=_on_review_change,
                           description="Terminal the clip is added as (relabel here)")
    state: EnumProperty(name="Review", items=_STATE_ITEMS, default='PENDING',
                        update=_on_review_change)
    marker: StringProperty(name="Marker", description="Name of this clip's timeline marker")
    added_clip: StringProperty(name="Library clip",
                               description="Id of the library clip made from it (once added)")


class MOTIONGRAMMAR_PG_embedding(bpy.types.PropertyGroup):
    """Embedding settings, the live training status and the clips under review."""

    model_file: StringProperty(
        name="Model", subtype='FILE_PATH',
        description="Embedding model (.mgemb); empty: the model shipped with the extension")
    train_folder: StringProperty(
        name="Folder", subtype='DIR_PATH',
        description="Train on this folder (SNU layout or BVH files); empty: the library's sources")
    train_out: StringProperty(
        name="Save as", subtype='FILE_PATH',
        description="Where the trained model goes; empty: beside the library file")
    epochs: IntProperty(name="Epochs", default=5, min=1, max=500,
                        description="Epochs per autoencoder stage (the temporal head stops "
                                    "early on a validation session)")
    head_epochs: IntProperty(name="Head epochs", default=25, min=1, max=500,
                             description="Temporal head epochs at most (it stops early when "
                                         "the validation session stops improving)")
    seed: IntProperty(name="Seed", default=0, min=0)
    code_size: IntProperty(name="Code size", default=2, min=1, max=32,
                           description="Units of the autoencoder's code (thesis: 2)")
    use_grammar: BoolProperty(name="Grammar", default=True,
                              description="Decode with the grammar's transitions (which "
                                          "action may follow which)")
    confidence_threshold: FloatProperty(name="Threshold", default=0.6, min=0.0, max=1.0,
                                        description="Accept confident: clips at least this sure")
    # live training status (not saved)
    running: BoolProperty(default=False, options={'SKIP_SAVE'})
    cancel_requested: BoolProperty(default=False, options={'SKIP_SAVE'})
    stage: StringProperty(default="", options={'SKIP_SAVE'})
    message: StringProperty(default="", options={'SKIP_SAVE'})
    fraction: FloatProperty(default=0.0, min=0.0, max=1.0, subtype='FACTOR',
                            options={'SKIP_SAVE'})
    elapsed: FloatProperty(default=0.0, options={'SKIP_SAVE'})
    status: StringProperty(default="")
    # clips under review
    take_file: StringProperty(name="Take", subtype='FILE_PATH')
    take_object: PointerProperty(name="Take armature", type=bpy.types.Object)
    take_frame_start: IntProperty(default=TAKE_FRAME_START)
    discovered_csv: StringProperty(name="Added clips", subtype='FILE_PATH',
                                   description="Labels CSV of the clips added from discovery")
    discovered_with: StringProperty(name="Discovered with", description="Model used")
    proposals: CollectionProperty(type=MOTIONGRAMMAR_PG_proposed_clip)
    active_index: IntProperty(name="Clip", default=0, update=_on_active_change)
    bulk_update: BoolProperty(default=False, options={'SKIP_SAVE'})
    loop_active: BoolProperty(name="Loop clip", default=True,
                              description="Selecting a clip sets the preview range to it, so "
                                          "playback loops over the clip")


def settings_of(scene) -> MOTIONGRAMMAR_PG_embedding:
    return scene.motion_grammar_embedding


def settings(context) -> MOTIONGRAMMAR_PG_embedding:
    return settings_of(context.scene)


# ====================================================================== markers and review
def marker_name(item) -> str:
    return f"{item.terminal} {item.confidence:.2f}"


def marker_frame(props, item) -> int:
    return props.take_frame_start + item.start


def _remove_markers(scene, props) -> None:
    """Remove the markers this list made (found by the names and frames they were given)."""
    ours = {(item.marker, marker_frame(props, item)) for item in props.proposals if item.marker}
    for marker in list(scene.timeline_markers):
        if (marker.name, marker.frame) in ours:
            scene.timeline_markers.remove(marker)


def sync_markers(scene) -> None:
    """One marker per clip not rejected, named ``"<terminal> <confidence>"`` at its first
    frame; markers of earlier proposals are removed (found by the names they were given)."""
    props = settings_of(scene)
    _remove_markers(scene, props)
    for item in props.proposals:
        if item.state == 'REJECTED':
            item.marker = ""
            continue
        item.marker = marker_name(item)
        scene.timeline_markers.new(item.marker, frame=marker_frame(props, item))


def clear_proposals(scene) -> None:
    props = settings_of(scene)
    _remove_markers(scene, props)
    props.bulk_update = True
    try:
        props.proposals.clear()
        props.active_index = 0
    finally:
        props.bulk_update = False


def show_proposals(scene, take_object, proposals,
                   frame_start: int = TAKE_FRAME_START) -> None:
    """Replace the clips under review with ``proposals`` (markers + list), main thread."""
    unknown = sorted({c.terminal for c in proposals.clips} - set(BASKETBALL_TERMINALS))
    if unknown:
        raise LibraryError(f"proposed terminals {unknown} are not in the basketball grammar",
                           where=proposals.model_path or str(proposals.path),
                           hint="train the model on basketball-labelled takes")
    props = settings_of(scene)
    clear_proposals(scene)
    props.bulk_update = True
    try:
        props.take_file = str(proposals.path)
        props.take_object = take_object
        props.take_frame_start = frame_start
        props.discovered_with = proposals.model_path or "shipped model"
        for clip in proposals.clips:
            item = props.proposals.add()
            item.start, item.end = int(clip.start), int(clip.end)
            item.proposed = clip.terminal
            item.terminal = clip.terminal
            item.confidence = float(clip.confidence)
            item.second = clip.second
            item.second_confidence = float(clip.second_confidence)
            item.state = 'PENDING'
        props.active_index = 0
    finally:
        props.bulk_update = False
    sync_markers(scene)


def review_many(scene, action: str, threshold: float = 0.6) -> int:
    """``ACCEPT_CONFIDENT`` (pending clips at least ``threshold`` sure), ``REJECT_PENDING``,
    ``RESET`` (everything not yet added back to pending). Returns how many changed."""
    props = settings_of(scene)
    changed = 0
    props.bulk_update = True
    try:
        for item in props.proposals:
            new = item.state
            if action == 'ACCEPT_CONFIDENT' and item.state == 'PENDING' \
                    and item.confidence >= threshold:
                new = 'ACCEPTED'
            elif action == 'REJECT_PENDING' and item.state == 'PENDING':
                new = 'REJECTED'
            elif action == 'RESET' and not item.added_clip:
                new = 'PENDING'
            if new != item.state:
                item.state = new
                changed += 1
    finally:
        props.bulk_update = False
    sync_markers(scene)
    return changed


def review_one(scene, index: int, action: str) -> None:
    """One click on a row: ``ACCEPT``, ``REJECT``, ``PENDING`` or ``SECOND`` (relabel as the
    runner-up terminal and accept). A clip already added to the library does not change."""
    props = settings_of(scene)
    if not 0 <= index < len(props.proposals):
        raise LibraryError(f"no proposed clip {index + 1}", where=f"scene {scene.name!r}",
                           hint="run Discover clips first")
    item = props.proposals[index]
    if item.added_clip:
        raise LibraryError("this clip is already in the library", where=item.added_clip,
                           hint="undo the Add to library to change it")
    if action == 'SECOND' and item.second not in BASKETBALL_TERMINALS:
        raise LibraryError(f"no runner-up terminal for this clip ({item.second!r})",
                           where=f"clip {index + 1}", hint="pick a terminal in the list")
    props.bulk_update = True
    try:
        if action == 'SECOND':
            item.terminal = item.second
            item.state = 'ACCEPTED'
        else:
            item.state = {'ACCEPT': 'ACCEPTED', 'REJECT': 'REJECTED'}.get(action, 'PENDING')
        props.active_index = index
    finally:
        props.bulk_update = False
    sync_markers(scene)


# ====================================================================== library side
def _absolute(path: str) -> str:
    return os.path.normpath(os.path.abspath(bpy.path.abspath(path)))


def _inside_extension(path: Path) -> bool:
    from ..motion_grammar_addon import __file__ as engine_init
    return Path(engine_init).resolve().parent in Path(path).resolve().parents


def scratch_folder(scene) -> Path:
    """Where this scene's files go: beside the .blend, else the extension's user folder."""
    if bpy.data.filepath:
        return Path(bpy.data.filepath).parent
    return library_store.default_library_file(scene).parent


def discovered_csv_path(scene) -> Path:
    """The scene's labels CSV of added clips: the one it recorded, else a new one beside the
    .blend (``<blend>_discovered_clips.csv``) or, unsaved, a fresh name in the user folder (so
    two unsaved files never share rows)."""
    props = settings_of(scene)
    if props.discovered_csv:
        return Path(bpy.path.abspath(props.discovered_csv))
    if bpy.data.filepath:
        return scratch_folder(scene) / f"{Path(bpy.data.filepath).stem}{DISCOVERED_CSV_SUFFIX}"
    return scratch_folder(scene) / f"{scene.name}_{uuid.uuid4().hex[:8]}{DISCOVERED_CSV_SUFFIX}"


def default_model_file(scene) -> Path:
    """Beside the scene's library file (not the shipped one), else beside the .blend."""
    lib_file = library_store.props(scene).library_file
    if lib_file:
        path = Path(bpy.path.abspath(lib_file))
        if not _inside_extension(path):
            return path.with_suffix(MODEL_SUFFIX)
    stem = Path(bpy.data.filepath).stem if bpy.data.filepath else scene.name
    return scratch_folder(scene) / f"{stem}_embedding{MODEL_SUFFIX}"


def _read_rows(csv_path: Path) -> list[tuple[str, int, int, str, int]]:
    if not csv_path.is_file():
        return []
    with csv_path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        return [(r["file"], int(r["start"]), int(r["end"]), r["label"],
                 int(r.get("event_frame") or -1)) for r in reader]


def add_accepted(scene, progress=None) -> tuple[int, int, "library_store.ImportReport | None"]:
    """Add accepted, not yet added clips to the library. Returns (clips asked, rows new to
    the CSV, the library import's report or None when nothing was asked). On failure the CSV
    is put back as it was and the scene is unchanged (``import_sources`` rolls its part
    back)."""
    props = settings_of(scene)
    todo = [item for item in props.proposals if item.state == 'ACCEPTED' and not item.added_clip]
    if not todo:
        return 0, 0, None
    if not props.take_file or not Path(bpy.path.abspath(props.take_file)).is_file():
        raise LibraryError("the source take of these clips is gone", where=props.take_file,
                           hint="run Discover clips again on the BVH file")
    lib_props = library_store.props(scene)
    if len(lib_props.clips) and not len(lib_props.sources):
        raise LibraryError("the scene's library was loaded from a library file and has no "
                           "sources, so it cannot be rebuilt with the new clips",
                           where=lib_props.library_file or f"scene {scene.name!r}",
                           hint="import the library's source folder (Library > Folder) or "
                                "clear the library, then add the clips again")
    take = _absolute(props.take_file)
    events = clip_events(Path(take), [(item.start, item.end, item.terminal) for item in todo])
    csv_path = discovered_csv_path(scene)
    before = csv_path.read_bytes() if csv_path.is_file() else None
    rows = _read_rows(csv_path)
    known = {(os.path.normpath(r[0]), r[1], r[2], r[3]) for r in rows}
    wanted = [(take, item.start, item.end, item.terminal, -1 if ev is None else ev[1])
              for item, ev in zip(todo, events)]
    new_rows = [r for r in wanted if (r[0], r[1], r[2], r[3]) not in known]
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    if new_rows:
        with csv_path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_HEADER)
            writer.writerows(rows + new_rows)
    try:
        report = library_store.import_sources(scene, [('CSV', str(csv_path), "")],
                                              units=lib_props.units or "auto",
                                              progress=progress)
    except BaseException:
        if before is None:
            csv_path.unlink(missing_ok=True)
        else:
            csv_path.write_bytes(before)
        raise
    props.discovered_csv = str(csv_path)
    in_library = {c.name for c in lib_props.clips}
    for item, row in zip(todo, wanted):
        cid = clip_id_of(row[0], row[1], row[2], row[3])
        if cid not in in_library:
            log.warning("clip %s was not found in the library after the import", cid)
        item.added_clip = cid
        item.event = f"{row[4] - row[1]}" if row[4] >= 0 else ""
    return len(todo), len(new_rows), report


def training_inputs(scene, folder: str = "") -> tuple[list[Path], list]:
    """What to train on: ``folder`` alone; else the library's sources: SNU-layout folders as
    they are, and the labelled segments of every other source (CSV rows, ``<label>_*.bvh``
    files, the clips added from discovery), which the corpus reads directly. Spans in takes
    of an SNU source (human labels) are not repeated."""
    if folder:
        path = Path(bpy.path.abspath(folder))
        if not path.is_dir():
            raise LibraryError("not a folder", where=str(path),
                               hint="choose a folder of BVH files (SNU layout or plain)")
        return [path], []
    lib_props = library_store.props(scene)
    if not len(lib_props.sources):
        raise LibraryError("the library has no source takes to train on",
                           where=f"scene {scene.name!r}",
                           hint="import a folder in the Library panel, or choose a folder to "
                                "train on in the Embedding panel")
    snu_folders, segments = library_store.source_segments(lib_props.sources)
    found = list(dict.fromkeys(Path(f).resolve() for f in snu_folders))
    covered = {(f / "motion").resolve() for f in found}
    segments = [seg for seg in segments if Path(seg.file).resolve().parent not in covered]
    return found, segments


# ====================================================================== operators
def show_progress(props, job: TrainingJob) -> str:
    """Copy the job's latest ``Progress`` into the panel's properties (main thread); returns
    the status-bar line (stage, epoch, loss or accuracy, elapsed)."""
    report = job.progress.report
    props.stage, props.message = report.stage, report.message
    props.fraction, props.elapsed = job.progress.fraction, job.progress.elapsed
    return f"Embedding: {report.message or 'starting'}, {job.progress.elapsed:.0f} s"


class MOTIONGRAMMAR_OT_train_embedding(JobOperator, bpy.types.Operator):
    """Train the motion embedding on the library's source takes (or a folder), in the background"""

    bl_idname = "motion_grammar.train_embedding"
    bl_label = "Train Embedding"
    bl_options = {'REGISTER', 'UNDO'}     # one undo step that records the new model path
    job_settings = staticmethod(settings)
    timer_interval = 0.25
    starting_status = "Embedding: starting (Esc to cancel)"
    show_progress_bar = True
    consume_esc = True                    # Esc is ours while training
    early_poll_after_cancel = False

    def _start(self, context) -> TrainingJob | None:
        from ..motion_grammar_addon.embedding.torch_support import import_torch
        props = settings(context)
        try:
            import_torch(threads=1)          # main thread: a missing torch is reported now
            sources, segments = training_inputs(context.scene, props.train_folder)
        except MotionGrammarError as exc:
            report_error(self.report, exc)
            props.status = f"Failed: {exc}"
            return None
        out = Path(bpy.path.abspath(props.train_out)) if props.train_out \
            else default_model_file(context.scene)
        if out.suffix != MODEL_SUFFIX:
            out = out.with_suffix(MODEL_SUFFIX)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.report({'ERROR'}, f"{out.parent}: cannot create the folder ({exc.strerror})")
            return None
        props.cancel_requested = False
        props.running = True
        props.stage, props.message = "starting", "starting"
        props.fraction, props.elapsed = 0.0, 0.0
        props.status = (f"Training on {len(sources)} folder(s) and {len(segments)} library "
                        f"segment(s)")
        log.info("training embedding on %s + %d segments -> %s", [str(s) for s in sources],
                 len(segments), out)
        return TrainingJob(TrainInputs(sources, out, segments, props.epochs, props.seed,
                                       props.code_size, props.head_epochs)).start()

    def _finish(self, context, job: TrainingJob) -> set[str]:
        props = settings(context)
        props.running = False
        show_progress(settings(context), job)
        self._set_status(context, None)
        if job.state != "done":
            job.discard()
            if job.state == "cancelled":
                props.status = "Cancelled: no model was saved"
                self.report({'WARNING'}, props.status)
            else:
                props.status = f"Failed: {job.error}"
                report_error(self.report, job.error)
                if not isinstance(job.error, MotionGrammarError):
                    log.error("embedding training failed", exc_info=job.error)
            return {'CANCELLED'}
        try:
            path = job.commit()
        except OSError as exc:
            job.discard()
            props.status = f"Failed: cannot write {job.inputs.out} ({exc.strerror})"
            self.report({'ERROR'}, props.status)
            return {'CANCELLED'}
        props.model_file = str(path)
        info = job.info
        props.status = (f"Trained on {info.get('frames', 0)} frames "
                        f"({', '.join(info.get('terminals', []))}) in "
                        f"{info.get('seconds', 0)} s -> {path.name}")
        self.report({'INFO'}, props.status)
        return {'FINISHED'}

    def _poll_job(self, context, job: TrainingJob) -> tuple[str, str]:
        state = job.poll()
        text = show_progress(settings(context), job)
        return state, text + (" (cancelling...)" if job.cancelled else " (Esc to cancel)")

    def _progress_fraction(self, job: TrainingJob) -> float:
        return job.progress.fraction

    def cancel(self, context):          # Blender ends the modal (file load, quit)
        job = getattr(self, "_job", None)
        if job is not None:
            job.cancel()
            job.wait()
            job.discard()
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
        wm.progress_end()
        settings(context).running = False


class MOTIONGRAMMAR_OT_cancel_embedding(CancelJobOperator, bpy.types.Operator):
    """Stop the running embedding training; no model is saved"""

    bl_idname = "motion_grammar.cancel_embedding"
    bl_label = "Cancel Training"
    job_settings = staticmethod(settings)


class MOTIONGRAMMAR_OT_discover_clips(bpy.types.Operator, ImportHelper):
    """Propose labelled clips in a long take (the active take or a BVH file) with the embedding"""

    bl_idname = "motion_grammar.discover_clips"
    bl_label = "Discover Clips"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={'HIDDEN'})
    # not remembered: "Discover in Active Take" must not reuse the last browsed file
    filepath: StringProperty(name="File Path", subtype='FILE_PATH',
                             options={'HIDDEN', 'SKIP_SAVE', 'SKIP_PRESET'})
    use_active: BoolProperty(name="Active take", default=True,
                             description="Use the active armature's take when it has one")

    def invoke(self, context, event):
        if self.use_active and not self.filepath and take_source(context.active_object):
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    def _take_path(self, context) -> Path | None:
        if self.filepath:
            return Path(_absolute(self.filepath))
        source = take_source(context.active_object) if self.use_active else ""
        return Path(source) if source else None

    def execute(self, context):
        path = self._take_path(context)
        if path is None:
            self.report({'ERROR'}, "no take: make an imported take armature active or choose "
                                   "a BVH file")
            return {'CANCELLED'}
        if not path.is_file():
            self.report({'ERROR'}, f"{path}: not found (check the path)")
            return {'CANCELLED'}
        props = settings(context)
        model = bpy.path.abspath(props.model_file) if props.model_file else None
        try:
            proposals = propose_clips(path, model, grammar=props.use_grammar)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        scene = context.scene
        obj = find_take(scene, path)
        try:
            if obj is None:
                obj = import_take(context, path, library_store.props(scene).units or "auto")
            show_proposals(scene, obj, proposals, take_frame_start(obj))
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        if context.view_layer.objects.get(obj.name) is not None:
            context.view_layer.objects.active = obj
        self.report({'INFO'}, f"{len(proposals.clips)} clip(s) proposed in {path.name}")
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_review_clips(bpy.types.Operator):
    """Review many proposed clips at once"""

    bl_idname = "motion_grammar.review_clips"
    bl_label = "Review Clips"
    bl_options = {'REGISTER', 'UNDO'}

    action: EnumProperty(items=[
        ('ACCEPT_CONFIDENT', "Accept Confident",
         "Accept pending clips at least the threshold sure"),
        ('REJECT_PENDING', "Reject Pending", "Reject every clip not reviewed yet"),
        ('RESET', "Reset", "Back to pending (except clips already added)")])

    @classmethod
    def poll(cls, context):
        return context.scene is not None and len(settings(context).proposals) > 0

    def execute(self, context):
        props = settings(context)
        changed = review_many(context.scene, self.action, props.confidence_threshold)
        self.report({'INFO'}, f"{changed} clip(s) changed")
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_review_clip(bpy.types.Operator):
    """Accept, reject or relabel one proposed clip"""

    bl_idname = "motion_grammar.review_clip"
    bl_label = "Review Clip"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    index: IntProperty(name="Clip", default=0, min=0)
    action: EnumProperty(items=[
        ('ACCEPT', "Accept", "Add this clip to the library with its label"),
        ('REJECT', "Reject", "Do not use this clip"),
        ('SECOND', "Use Runner-up", "Relabel as the second most probable terminal, accept"),
        ('PENDING', "Pending", "Back to not reviewed")])

    @classmethod
    def description(cls, context, properties):
        if properties.action == 'SECOND' and context is not None:
            items = settings(context).proposals
            if 0 <= properties.index < len(items):
                item = items[properties.index]
                return f"Relabel as {item.second} ({item.second_confidence:.2f}) and accept"
        return {'ACCEPT': "Accept this clip", 'REJECT': "Reject this clip",
                'SECOND': "Relabel as the runner-up and accept",
                'PENDING': "Back to pending"}[properties.action]

    def execute(self, context):
        try:
            review_one(context.scene, self.index, self.action)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        return {'FINISHED'}


class MOTIONGRAMMAR_OT_add_discovered(bpy.types.Operator):
    """Add the accepted clips to the scene's action library (labels CSV beside the .blend)"""

    bl_idname = "motion_grammar.add_discovered_clips"
    bl_label = "Add Accepted to Library"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and any(
            item.state == 'ACCEPTED' for item in settings(context).proposals)

    def execute(self, context):
        progress = StatusProgress(context, "add clips")
        try:
            asked, _new_rows, report = add_accepted(context.scene, progress=progress)
        except MotionGrammarError as exc:
            return report_error(self.report, exc)
        finally:
            progress.end()
        if report is None:
            self.report({'INFO'}, "no new accepted clips: the accepted ones are already in "
                                  "the library")
            return {'CANCELLED'}
        self.report({'INFO'}, f"{asked} accepted clip(s): {report.message()}")
        return {'FINISHED'}


classes = (
    MOTIONGRAMMAR_PG_proposed_clip,
    MOTIONGRAMMAR_PG_embedding,
    MOTIONGRAMMAR_OT_train_embedding,
    MOTIONGRAMMAR_OT_cancel_embedding,
    MOTIONGRAMMAR_OT_discover_clips,
    MOTIONGRAMMAR_OT_review_clips,
    MOTIONGRAMMAR_OT_review_clip,
    MOTIONGRAMMAR_OT_add_discovered,
)


@bpy.app.handlers.persistent
def reset_training_status(_dummy=None) -> None:
    """A file saved during a training run must not open with a run that no longer exists."""
    for scene in bpy.data.scenes:
        props = getattr(scene, "motion_grammar_embedding", None)
        if props is not None and props.running:
            props.running = False
            props.cancel_requested = False
            props.status = "The training run ended when the file was closed"


def register() -> None:
    bpy.types.Scene.motion_grammar_embedding = PointerProperty(type=MOTIONGRAMMAR_PG_embedding)
    bpy.app.handlers.load_post.append(reset_training_status)


def unregister() -> None:
    if reset_training_status in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(reset_training_status)
    if hasattr(bpy.types.Scene, "motion_grammar_embedding"):
        del bpy.types.Scene.motion_grammar_embedding
