"""The action library kept inside the .blend.

What is stored, so that reopening the file restores the library without the source data:
- ``scene.motion_grammar_library`` (``MOTIONGRAMMAR_PG_library``): the clip table (id, terminal,
  label, source, frame range, length, events, partner, ball hand, and a pointer to the clip's
  Action), the list of imported sources, the skeleton (JSON), fps, the reference armature and
  the path of the engine library file (``.mglib``) written at the last import;
- one Action per clip (fake user, so it survives without users), slotted, bulk keyed
  (``actions.write_action``), tagged with ``mg_clip_id``. The clip table names its Action
  (``action_name``; ``clip.action`` looks it up) instead of holding an ID pointer: the
  depsgraph follows ID pointers in scene properties and keeps an evaluated copy of every
  Action they reach, which for a library nobody is playing doubled its memory and made every
  depsgraph rebuild (the first one after each import) copy all of its keys. Files that
  stored the pointer are migrated on load (``migrate_clip_pointers``).

Importing again rebuilds the engine library from *all* recorded sources (one build, so the
transition costs cover every clip) and only writes Actions for clips not yet in the table:
a second import of the same files adds nothing. Progress goes to the window manager's
progress bar (status bar) through the ``progress`` callback.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import bpy
from bpy.props import (CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)

from ..motion_grammar_addon.errors import LibraryError
from ..motion_grammar_addon.library.build import LIBRARY_FPS
from ..motion_grammar_addon import library as library_pkg
from ..motion_grammar_addon.library import labels, store
from ..motion_grammar_addon.library.store import save_library
from ..motion_grammar_addon.motion import bvh
from ..motion_grammar_addon.progress import Progress, ProgressFn
from . import actions as actions_mod
from . import armature as armature_mod
from .characters import scene_collection

log = logging.getLogger(__name__)

ACTION_PREFIX = "MG:"
COLLECTION_NAME = "Motion Grammar"
REFERENCE_NAME = "MG_Reference"
CLIP_ID_PROP = "mg_clip_id"



# ------------------------------------------------------------------ stored data (RNA)
class MOTIONGRAMMAR_PG_library_clip(bpy.types.PropertyGroup):
    """One clip of the stored library (``name`` is the clip id)."""

    terminal: StringProperty(name="Terminal")
    label: StringProperty(name="Label")
    source: StringProperty(name="Source", description="Source take (provenance path)")
    start: IntProperty(name="Start", description="First frame in the source take")
    end: IntProperty(name="End", description="Last frame in the source take (inclusive)")
    length: IntProperty(name="Length", description="Frames")
    partner: StringProperty(name="Partner", description="Partner clip id (pass/catch, ...)")
    ball_hand: StringProperty(name="Ball hand")
    events_json: StringProperty(name="Events", description="Event frames from clip start (JSON)")
    action_name: StringProperty(name="Action", description="Name of the clip's Action")

    @property
    def action(self):
        """The clip's Action (by name; a renamed one is found by its ``mg_clip_id`` tag)."""
        return _clip_action(self)

    @action.setter
    def action(self, value) -> None:
        self.action_name = value.name if value is not None else ""


class MOTIONGRAMMAR_PG_library_source(bpy.types.PropertyGroup):
    """One imported source: a folder (SNU layout or prefix-labelled), a CSV or a BVH file."""

    kind: EnumProperty(items=[('FOLDER', "Folder", ""), ('CSV', "CSV", ""), ('FILE', "File", ""),
                              ('LIBRARY', "Library file", "A whole .mglib (not merged with BVH)")])
    path: StringProperty(subtype='FILE_PATH', options={'PATH_SUPPORTS_BLEND_RELATIVE'})
    label: StringProperty(description="Label of a single file (empty: from its name)")


def clip_events(item) -> dict[str, int]:
    """Event name -> frame from the clip's start, of a stored clip (``events_json``)."""
    return json.loads(item.events_json or "{}")


class MOTIONGRAMMAR_PG_library(bpy.types.PropertyGroup):
    """The library of one scene."""

    clips: CollectionProperty(type=MOTIONGRAMMAR_PG_library_clip)
    active_index: IntProperty(name="Clip", default=0)
    sources: CollectionProperty(type=MOTIONGRAMMAR_PG_library_source)
    skeleton_json: StringProperty()
    fps: FloatProperty(default=LIBRARY_FPS)
    units: StringProperty(default="auto")
    library_file: StringProperty(name="Library file", subtype='FILE_PATH',
                                 options={'PATH_SUPPORTS_BLEND_RELATIVE'})
    reference: PointerProperty(name="Reference armature", type=bpy.types.Object)
    filter_terminal: StringProperty(name="Terminal", description="Show only this terminal",
                                    search=lambda self, context, text: _terminals_like(self, text))


def _clip_action(item):
    actions = bpy.data.actions
    found = actions.get(item.action_name) if item.action_name else None
    if found is not None:
        return found
    legacy = item.get("action")            # a file written before the table held names
    if isinstance(legacy, bpy.types.Action):
        return legacy
    if not item.action_name:
        return None
    return next((a for a in actions if a.get(CLIP_ID_PROP) == item.name), None)


def _terminals_like(lib_props, text: str) -> list[str]:
    """Terminals of the library containing ``text`` (suggestions for the list filter)."""
    found = sorted({c.terminal for c in lib_props.clips})
    return [t for t in found if text.lower() in t.lower()]


classes = (MOTIONGRAMMAR_PG_library_clip, MOTIONGRAMMAR_PG_library_source, MOTIONGRAMMAR_PG_library)


def register() -> None:
    bpy.types.Scene.motion_grammar_library = PointerProperty(type=MOTIONGRAMMAR_PG_library)
    if keep_library_beside_blend not in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.append(keep_library_beside_blend)
    if migrate_clip_pointers not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(migrate_clip_pointers)


def unregister() -> None:
    if migrate_clip_pointers in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(migrate_clip_pointers)
    if keep_library_beside_blend in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(keep_library_beside_blend)
    if hasattr(bpy.types.Scene, "motion_grammar_library"):
        del bpy.types.Scene.motion_grammar_library


@bpy.app.handlers.persistent
def migrate_clip_pointers(*_args) -> None:
    """Turn the clip table's Action pointers of older files into names (see module doc)."""
    if not hasattr(bpy.types.Scene, "motion_grammar_library"):
        return
    for scene in bpy.data.scenes:
        for item in props(scene).clips:
            legacy = item.get("action")
            if legacy is None:
                continue
            if isinstance(legacy, bpy.types.Action) and not item.action_name:
                item.action_name = legacy.name
            del item["action"]


@bpy.app.handlers.persistent
def keep_library_beside_blend(filepath: str = "", *_args) -> None:
    """On save, copy each scene's engine library file next to the .blend and point to it
    with a relative path, so the folder can be moved or sent as a whole."""
    if not filepath or not hasattr(bpy.types.Scene, "motion_grammar_library"):
        return
    blend = Path(filepath)
    with_library = [sc for sc in bpy.data.scenes if props(sc).library_file]
    for scene in with_library:
        lib_props = props(scene)
        current = Path(bpy.path.abspath(lib_props.library_file))
        suffix = "" if len(with_library) == 1 else f"_{bpy.path.clean_name(scene.name)}"
        beside = blend.with_name(f"{blend.stem}{suffix}_library.mglib")
        if not current.is_file():
            log.warning("library file %s of scene %s is missing; not copied", current, scene.name)
            continue
        try:
            same = beside.exists() and os.path.samefile(current, beside)
            if not same:
                shutil.copyfile(current, beside)
        except OSError as exc:
            log.warning("could not copy the library file beside %s: %s", blend, exc)
            continue
        lib_props.library_file = "//" + beside.name


def props(scene) -> MOTIONGRAMMAR_PG_library:
    return scene.motion_grammar_library


# ------------------------------------------------------------------ engine side helpers
@dataclass
class ImportReport:
    """What an import did (for the operator's report and the tests)."""

    added: int = 0
    already_present: int = 0
    removed: int = 0
    total: int = 0
    terminals: dict[str, int] = field(default_factory=dict)
    thin_terminals: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    library_file: str = ""

    def message(self) -> str:
        text = f"added {self.added} clip(s), {self.already_present} already in the library, " \
               f"{self.total} in total"
        if self.removed:
            text += f"; removed {self.removed} no longer labelled"
        if self.thin_terminals:
            text += "; thin: " + ", ".join(f"{t} ({n})" for t, n in self.thin_terminals.items())
        return text


def _frame_count(path: Path) -> int:
    """``Frames:`` of a BVH header read from its first 256 KiB (the engine parses it fully
    later); a file without one goes through the engine's reader for a proper BVHError."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(1 << 14)                # a hierarchy is a few KiB
            parts = head.split(b"Frames:", 1)[1:]
            if not parts or len(parts[0].split(None, 1)) < 2:   # not in it, or cut short
                head += handle.read((1 << 18) - len(head))
        return int(head.split(b"Frames:", 1)[1].split(None, 1)[0])
    except (OSError, IndexError, ValueError):
        return bvh.read_bvh_skeleton(path)[1]


def source_segments(sources) -> tuple[list[Path], list]:
    """The scene's recorded sources as ``build_library`` input: SNU-layout folders (read by
    the library with their ball and transition annotations) and labelled spans
    (``library.labels.Segment``) of every other source: CSV rows, ``<label>_*.bvh`` files of
    a folder, single files labelled by name or by the import options (whole takes)."""
    snu_folders: list[Path] = []
    segments: list = []

    def whole_file(path: Path, label: str, where: str, label_source: str) -> None:
        known = labels.terminal_for(label) or labels.terminal_for(label.lower())
        if known is None:
            raise LibraryError(f"unknown label {label!r}", where=where,
                               hint="use a terminal or SNU label: "
                                    + ", ".join(labels.known_labels()))
        if labels.terminal_for(label) is None:
            label = label.lower()
        segments.append(labels.Segment(
            file=Path(_absolute(str(path))), label=label, start=0,
            end=_frame_count(path) - 1, where=where, label_source=label_source))

    for src in sources:
        path = Path(bpy.path.abspath(src.path))
        if src.kind == 'FOLDER':
            if (path / "annotation").is_dir() and any((path / "annotation").glob("*.lab")):
                snu_folders.append(path)
                continue
            found = False
            for sub in (path, path / "motion"):
                if sub.is_dir():
                    for seg in labels.read_prefix_labels(sub)[0]:
                        whole_file(seg.file, seg.label, seg.where, "prefix")
                        found = True
            if not found:
                raise LibraryError("no labelled BVH files in the folder", where=str(path),
                                   hint="use the SNU layout (motion/ + annotation/*.lab), name "
                                        "files <label>_*.bvh, or import a labels CSV")
        elif src.kind == 'CSV':
            segments.extend(dataclasses.replace(seg, file=Path(_absolute(str(seg.file))))
                            for seg in labels.read_labels_csv(path))
        else:
            label = src.label or labels.label_from_file_name(path.stem)
            if not label:
                raise LibraryError("cannot tell the action of this file from its name",
                                   where=str(path),
                                   hint="name it <label>_*.bvh (walk_01.bvh), set a label in the "
                                        "import options, or use a labels CSV")
            whole_file(path, label, str(path), "import" if src.label else "prefix")
    return snu_folders, segments


def build_engine_library(scene, progress: ProgressFn | None = None):
    """Build the engine ``ActionLibrary`` from every source recorded in the scene."""
    lib_props = props(scene)
    if not len(lib_props.sources):
        raise LibraryError("the library has no sources", where=f"scene {scene.name!r}",
                           hint="import BVH files or a folder first")
    kinds = {s.kind for s in lib_props.sources}
    if 'LIBRARY' in kinds:
        library_files = [s.path for s in lib_props.sources if s.kind == 'LIBRARY']
        if len(lib_props.sources) > 1:
            raise LibraryError("this scene's library was loaded from a library file, which "
                               "cannot be merged with BVH imports", where=library_files[0],
                               hint="clear the library first, or import into another scene")
        return library_pkg.load_library(Path(bpy.path.abspath(library_files[0])))
    if progress:
        progress(Progress("reading labels", 0.02, "import"))
    folders, segments = source_segments(lib_props.sources)
    if progress:
        progress(Progress("reading BVH takes", 0.05, "import"))
    return library_pkg.build_library(folders, segments=segments, units=lib_props.units or "auto")


def default_library_file(scene) -> Path:
    """Where an import writes the engine library: beside the .blend, else the user dir."""
    if bpy.data.filepath:
        blend = Path(bpy.data.filepath)
        return blend.with_name(blend.stem + "_library.mglib")
    try:
        base = Path(bpy.utils.extension_path_user(__package__.rsplit(".", 1)[0],
                                                  path="libraries", create=True))
    except ValueError:   # loaded as a plain module, not as an extension
        base = Path(tempfile.gettempdir())
    return base / f"{scene.name}_library.mglib"


# ------------------------------------------------------------------ Blender side
def _collection(scene):
    return scene_collection(COLLECTION_NAME, scene)


def ensure_reference(scene, skeleton, frames=None) -> bpy.types.Object:
    """The scene's reference armature for ``skeleton`` (built once; ``frames``: its
    ``armature.rest_frames`` when the caller has them)."""
    lib_props = props(scene)
    ref = lib_props.reference
    if ref is not None and ref.name in scene.objects and ref.type == 'ARMATURE' \
            and ref.data.get(armature_mod.SIGNATURE_PROP) == armature_mod.skeleton_signature(skeleton):
        return ref
    ref = armature_mod.build_armature(skeleton, REFERENCE_NAME, collection=_collection(scene),
                                      frames=frames)
    lib_props.reference = ref
    return ref


def _check_skeleton(lib_props, skeleton) -> None:
    if not lib_props.skeleton_json:
        return
    old = store.skeleton_from_json(json.loads(lib_props.skeleton_json))
    if armature_mod.skeleton_signature(old) != armature_mod.skeleton_signature(skeleton):
        raise LibraryError("the new files use a different skeleton than the library in this "
                           "scene", where=", ".join(s.path for s in lib_props.sources),
                           hint="one library holds one skeleton: import them into another scene")


def _absolute(path: str) -> str:
    """Absolute, normalised, symlinks kept (a link's name may carry the label)."""
    return os.path.normpath(os.path.abspath(bpy.path.abspath(path)))


def add_sources(scene, entries: list[tuple[str, str, str]]) -> list[int]:
    """Record ``(kind, path, label)`` sources not yet recorded; returns their indices."""
    lib_props = props(scene)
    known = {(s.kind, _absolute(s.path), s.label): i for i, s in enumerate(lib_props.sources)}
    added = []
    for kind, path, label in entries:
        key = (kind, _absolute(path), label)
        if key in known:
            continue
        item = lib_props.sources.add()
        item.kind, item.path, item.label = kind, key[1], label
        known[key] = len(lib_props.sources) - 1
        added.append(known[key])
    return added


def import_sources(scene, entries: list[tuple[str, str, str]], *, units: str = "auto",
                   library_file: str | None = None, progress: ProgressFn | None = None) -> ImportReport:
    """Import sources into the scene's library; raises ``MotionGrammarError`` on bad input.

    Nothing is changed in the scene when the build fails: the new sources are recorded
    first (the build reads them from the scene) and removed again on any error.
    """
    lib_props = props(scene)
    previous_units = lib_props.units
    added_sources = add_sources(scene, entries)
    lib_props.units = units
    try:
        library = build_engine_library(scene, progress)
        _check_skeleton(lib_props, library.skeleton)
    except Exception:
        for index in sorted(added_sources, reverse=True):
            lib_props.sources.remove(index)
        lib_props.units = previous_units
        raise
    report = store_library(scene, library, progress=progress)
    target = Path(bpy.path.abspath(library_file)) if library_file else default_library_file(scene)
    saved = save_library(library, target, compress=False)   # stored: fast, same format
    lib_props.library_file = str(saved)
    report.library_file = str(saved)
    return report


def store_library(scene, library, progress: ProgressFn | None = None) -> ImportReport:
    """Write the clips of an engine library that the scene does not hold yet."""
    lib_props = props(scene)
    _check_skeleton(lib_props, library.skeleton)
    lib_props.skeleton_json = json.dumps(store.skeleton_to_json(library.skeleton))
    lib_props.fps = float(library.fps)
    frames = armature_mod.rest_frames(library.skeleton)
    ensure_reference(scene, library.skeleton, frames)
    signature = armature_mod.skeleton_signature(library.skeleton)
    present = {c.name for c in lib_props.clips if c.action is not None}
    report = ImportReport(terminals=library.terminals(),
                          thin_terminals=dict(library.thin_terminals),
                          skipped=list(library.skipped))
    todo = [i for i, clip in enumerate(library.clips) if clip.clip_id not in present]
    report.already_present = library.num_clips - len(todo)
    # clips the new build no longer has (labels edited, sources gone) leave the table too,
    # so the table, the Actions and the engine library always agree
    wanted = {clip.clip_id for clip in library.clips}
    for k in range(len(lib_props.clips) - 1, -1, -1):
        item = lib_props.clips[k]
        if item.name not in wanted:
            if item.action is not None:
                bpy.data.actions.remove(item.action)
            lib_props.clips.remove(k)
            report.removed += 1
    index_of = {c.name: k for k, c in enumerate(lib_props.clips)}   # indices: add() may move items
    written = _clip_actions(library, todo, frames, signature)
    for n, (i, (action, _slot)) in enumerate(zip(todo, written)):
        clip = library.clips[i]
        action.use_fake_user = True
        action[CLIP_ID_PROP] = clip.clip_id
        k = index_of.get(clip.clip_id)
        item = lib_props.clips[k] if k is not None else lib_props.clips.add()
        item.name = clip.clip_id
        item.terminal, item.label, item.source = clip.terminal, clip.label, clip.source
        item.start, item.end, item.length = clip.start, clip.end, clip.length
        item.partner = clip.partner or ""
        item.ball_hand = clip.ball_hand or ""
        item.events_json = json.dumps(clip.events)
        item.action = action
        report.added += 1
        if progress and (n % 8 == 0 or n == len(todo) - 1):
            progress(Progress(clip.clip_id, 0.3 + 0.7 * (n + 1) / max(len(todo), 1), "import"))
    report.total = len(lib_props.clips)
    log.info("library of scene %s: %s", scene.name, report.message())
    return report


def _clip_actions(library, todo: list[int], frames, signature: str):
    """The Actions of clips ``todo``: one vectorised conversion of every library frame to
    pose channels and one key table (``actions.write_library_actions``), then one Action per
    clip, written as the returned iterator reaches it. All frames, as before: the hemisphere
    continuity of the quaternion keys runs through the library's frame arrays, so a clip's
    keys do not depend on which clips are new.
    """
    if not todo:
        return iter(())
    clips = [(ACTION_PREFIX + library.clips[i].clip_id, library.rows(i)) for i in todo]
    return actions_mod.write_library_actions(library.skeleton, library.root_positions,
                                             library.rotations, clips, frames=frames,
                                             slot_name=REFERENCE_NAME, signature=signature)


def load_library_file(scene, path: Path, progress: ProgressFn | None = None) -> ImportReport:
    """Put a whole ``.mglib`` (e.g. the shipped sample library) into the scene's library."""
    lib_props = props(scene)
    added = add_sources(scene, [('LIBRARY', str(path), "")])
    try:
        if len(lib_props.sources) > 1:
            build_engine_library(scene)            # raises the "cannot merge" error
        library = library_pkg.load_library(Path(path))
        report = store_library(scene, library, progress)
    except Exception:
        for index in sorted(added, reverse=True):
            lib_props.sources.remove(index)
        raise
    lib_props.library_file = _absolute(str(path))
    report.library_file = lib_props.library_file
    return report


def engine_library(scene):
    """The engine ``ActionLibrary`` of the scene, read from the library file of the last import.

    Raises ``LibraryError`` naming the missing file, with the fix, when it is gone.
    """
    lib_props = props(scene)
    if not lib_props.library_file:
        raise LibraryError("the scene has no action library", where=f"scene {scene.name!r}",
                           hint="import BVH clips in the Motion Grammar > Library panel")
    path = Path(bpy.path.abspath(lib_props.library_file))
    if not path.is_file():
        raise LibraryError("library file not found", where=str(path),
                           hint="press Rebuild in the Library panel (needs the source files) "
                                "or set the library file")
    return store.load_library(path)


def rebuild(scene, progress: ProgressFn | None = None) -> ImportReport:
    """Build the engine library again from the recorded sources and rewrite its file."""
    library = build_engine_library(scene, progress)
    report = store_library(scene, library, progress)
    lib_props = props(scene)
    if any(s.kind == 'LIBRARY' for s in lib_props.sources):
        report.library_file = lib_props.library_file
        return report
    target = Path(bpy.path.abspath(lib_props.library_file)) if lib_props.library_file \
        else default_library_file(scene)
    lib_props.library_file = str(save_library(library, target, compress=False))
    report.library_file = lib_props.library_file
    return report


def clear(scene) -> None:
    """Remove every clip Action, the reference armature and the table."""
    lib_props = props(scene)
    for clip in lib_props.clips:
        if clip.action is not None:
            bpy.data.actions.remove(clip.action)
    ref = lib_props.reference
    if ref is not None:
        data = ref.data
        bpy.data.objects.remove(ref)
        if data is not None and data.users == 0:
            bpy.data.armatures.remove(data)
    lib_props.clips.clear()
    lib_props.sources.clear()
    lib_props.skeleton_json = ""
    lib_props.library_file = ""
    lib_props.active_index = 0


def preview_clip(scene, index: int) -> bpy.types.Object:
    """Put clip ``index`` on the reference armature and fit the scene range to it."""
    lib_props = props(scene)
    if not 0 <= index < len(lib_props.clips):
        raise LibraryError(f"no clip number {index}", where=f"scene {scene.name!r}",
                           hint=f"the library has {len(lib_props.clips)} clip(s)")
    clip = lib_props.clips[index]
    if clip.action is None:
        raise LibraryError("the clip's Action is missing", where=clip.name,
                           hint="press Rebuild in the Library panel")
    skeleton = store.skeleton_from_json(json.loads(lib_props.skeleton_json))
    ref = ensure_reference(scene, skeleton)
    action = clip.action
    actions_mod.assign_action(ref, action, action.slots[0])
    first, last = (int(round(v)) for v in action.frame_range)
    scene.frame_start, scene.frame_end = first, last
    scene.render.fps = int(round(lib_props.fps)) or int(LIBRARY_FPS)
    scene.frame_set(first)
    lib_props.active_index = index
    return ref


def statistics(scene) -> dict:
    """Clip counts per terminal, total frames and seconds, sources, thin terminals."""
    lib_props = props(scene)
    counts: dict[str, int] = {}
    frames = 0
    for clip in lib_props.clips:
        counts[clip.terminal] = counts.get(clip.terminal, 0) + 1
        frames += clip.length
    fps = lib_props.fps or LIBRARY_FPS
    return {"clips": len(lib_props.clips), "terminals": dict(sorted(counts.items())),
            "frames": frames, "seconds": frames / fps, "sources": len(lib_props.sources),
            "source_takes": len({c.source for c in lib_props.clips}),
            "thin": {t: n for t, n in counts.items() if n < _thin_count()}}


def _thin_count() -> int:
    from ..motion_grammar_addon.library.terminals import THIN_CLIP_COUNT

    return int(THIN_CLIP_COUNT)
