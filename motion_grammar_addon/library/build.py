"""Build an action library from BVH takes and their labels.

Sources are folders (see ``sources``), one labels CSV and/or labelled spans given directly
(``labels.Segment``: what the Blender import and the embedding's discovered clips hold, so
nothing is rewritten as a temporary CSV or folder first). Every take is read once,
converted to the court frame (metres, Z up) at the library fps, and its labelled spans cut
into clips; then features, transition costs, partners' placement and provenance are added.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LabelError, LibraryError
from ..motion.bvh import (BVHData, channel_layout, has_converter_tpose, is_converter_tpose,
                          read_bvh_data)
from ..motion.facing import heading_angles, hip_joints, hip_pairs
from ..motion.fk import forward_kinematics
from ..motion.motion import Motion
from ..motion.resample import resample
from ..motion.skeleton import Skeleton
from ..motion.rotations import quat_mul
from ..motion.units import (UNIT_SCALE, court_positions, court_quaternion_planes, guess_unit,
                           skeleton_to_court_frame, to_court_frame)
from .autolabel import forward_locomotion_windows
from .clips import BALL_HAND_CODES, BALL_HAND_NAMES, BALL_NONE, ActionLibrary, Clip
from .features import compute_features, rotate_xy, wrap_angle
from .labels import Segment, read_labels_csv
from .mirror import clips_to_mirror, mirror_frames, mirror_joint_map, mirrored_clip
from .partners import match_partners
from .provenance import ProvenanceRecorder
from .sources import scan_source
from .terminals import BASKETBALL_TERMINALS, THIN_CLIP_COUNT, event_for, terminal_for
from .transitions import lee_joint_weights, transition_costs

log = logging.getLogger(__name__)

LIBRARY_FPS = 30.0
BONE_TOLERANCE_M = 0.005   # bone offsets of "the same skeleton" may differ by rounding only


@dataclass
class _Take:
    """One source take in the court frame at the library fps, and how its frames map back."""

    motion: Motion
    source_fps: float
    source_frames: int
    converter_tpose: bool
    #: what :func:`_take_headings` needs of the fast conversion (court frame): the hip
    #: chain's local quaternion planes ``(4, F)`` by joint, and the chain in parent order
    chain: tuple[dict[int, np.ndarray], list[int]] | None = None
    #: ``facing.hip_pairs`` of the skeleton (found once per skeleton)
    pairs: list[tuple[int, int]] | None = None

    @property
    def ratio(self) -> float:
        """Library frames per source frame."""
        return self.motion.fps / self.source_fps

    def to_library(self, frame: int) -> int:
        return min(int(round(frame * self.ratio)), self.motion.num_frames - 1)

    def to_source(self, frame: int) -> int:
        return min(int(round(frame / self.ratio)), self.source_frames - 1)

    def all_to_source(self) -> np.ndarray:
        """:meth:`to_source` of every library frame at once (``rint`` rounds half to even
        like ``round``)."""
        library_frames = np.arange(self.motion.num_frames)
        return np.minimum(np.rint(library_frames / self.ratio).astype(np.int64),
                          self.source_frames - 1)


class _Skeletons:
    """What a build works out once per file skeleton (the takes of one capture session
    share one): hierarchies parsed once per text, and per skeleton its unit, court-frame
    skeleton, channel layout, hip candidates and their ancestor chain."""

    def __init__(self) -> None:
        self.by_text: dict[str, Skeleton] = {}
        self._info: dict[tuple[int, str], tuple] = {}

    def info(self, skeleton: Skeleton, units: str):
        """``(unit, court skeleton, channel layout, hip pairs, hip chain)``; raises
        ``LibraryError`` for an unknown unit (as each take did)."""
        key = (id(skeleton), units)
        found = self._info.get(key)
        if found is None:
            unit = guess_unit(skeleton) if units == "auto" else units
            if unit not in UNIT_SCALE:
                raise LibraryError(f"unknown units {unit!r}",
                                   hint=f"use one of {sorted(UNIT_SCALE)} or auto")
            court = skeleton_to_court_frame(skeleton, UNIT_SCALE[unit])
            pairs = hip_pairs(court)
            chain: set[int] = set()
            for j in {j for pair in pairs for j in pair}:
                while j >= 0 and j not in chain:
                    chain.add(j)
                    j = int(court.parents[j])
            # the entry holds the skeleton, so its id stays valid while the cache lives
            found = (unit, court, channel_layout(skeleton), pairs, sorted(chain), skeleton)
            self._info[key] = found
        return found[:5]


def _whole_frame_step(source_fps: float, fps: float) -> int:
    """``k`` when resampling ``source_fps -> fps`` only picks every k-th frame (120 -> 30: 4;
    an exactly whole ratio, so ``resample`` lands on whole frames all along), else 0."""
    ratio = source_fps / fps
    return int(ratio) if ratio > 1.0 and ratio == round(ratio) else 0


def _picked_frames(data: BVHData, step: int, fps: float) -> Motion:
    """``resample(data.motion(), fps)`` for a whole-frame ``step``, converting only the kept
    frames' Euler angles (per frame, so the same values). Positions are formed as
    ``resample`` forms them (``p[i] + 0 * (p[i + 1] - p[i])``), down to the sign of a zero."""
    rows = np.arange(0, data.num_frames, step)
    motion = data.motion(rows, fps=fps)
    root_next, translations_next = data.positions(np.minimum(rows + 1, data.num_frames - 1))
    motion.root_positions = motion.root_positions + 0.0 * (root_next - motion.root_positions)
    if motion.joint_translations is not None:
        motion.joint_translations = motion.joint_translations + 0.0 * (
            translations_next - motion.joint_translations)
    return motion


def _fast_take(data: BVHData, step: int, fps: float, unit: str, court: Skeleton, layout,
               chain: list[int]) -> _Take:
    """:func:`_load_take` for a file without position channels below the root, in one pass
    on component planes: Euler angles -> quaternions -> court frame
    (``units.court_quaternion_planes``: ``to_court_frame``'s values bit for bit), only the
    kept frames when ``step`` picks every step-th one (positions as :func:`_picked_frames`
    forms them)."""
    rows = np.arange(0, data.num_frames, step) if step else None
    planes, root, _translations = data.planes(rows, layout)
    tpose = False
    if data.num_frames >= 2 and data.skeleton.num_joints >= 2:
        first_roots = root[:2] if rows is None else data.positions(slice(0, 2))[0]
        tpose = is_converter_tpose(planes[:, :, 0].T, first_roots)
    if rows is not None:
        root_next = data.positions(np.minimum(rows + 1, data.num_frames - 1))[0]
        root = root + 0.0 * (root_next - root)
    planes = court_quaternion_planes(planes)
    # the rotations stay a (F, J, 4) view of the planes: the library copies the rows it cuts
    motion = Motion(court, court_positions(root, UNIT_SCALE[unit]), planes.transpose(2, 1, 0),
                    fps if rows is not None else data.fps, None, name=data.name)
    return _Take(motion, data.fps, data.num_frames, tpose,
                 chain=({j: planes[:, j] for j in chain}, chain))


def _load_take(path: Path, units: str, fps: float,
               skeletons: _Skeletons | None = None) -> _Take:
    skeletons = skeletons or _Skeletons()
    data = read_bvh_data(path, skeletons=skeletons.by_text)
    unit, court_skeleton, layout, pairs, chain = skeletons.info(data.skeleton, units)
    step = _whole_frame_step(data.fps, fps) if abs(data.fps - fps) > 1e-6 else 0
    if step:
        log.info("%s: resampling %g -> %g fps", path.name, data.fps, fps)
    if (step or abs(data.fps - fps) <= 1e-6) and not any(j > 0 for j in layout[1]):
        take = _fast_take(data, step, fps, unit, court_skeleton, layout, chain)
        take.pairs = pairs
        return take
    if step:
        # picking frames commutes with the per-frame change of units and axes: pick first,
        # so the conversions run on the kept frames only
        court = to_court_frame(_picked_frames(data, step, fps), UNIT_SCALE[unit])
        tpose = has_converter_tpose(data.motion(slice(0, 2)))
    else:
        motion = data.motion()
        tpose = has_converter_tpose(motion)
        court = to_court_frame(motion, UNIT_SCALE[unit])
        if abs(court.fps - fps) > 1e-6:
            log.info("%s: resampling %g -> %g fps", path.name, court.fps, fps)
            court = resample(court, fps)
    return _Take(court, data.fps, data.num_frames, tpose, pairs=pairs)


def _chain_positions(take: _Take, joints: set[int]) -> dict[int, np.ndarray]:
    """World positions ``(3, F)`` of ``joints`` (in the take's chain) from its planes: the
    values of ``forward_kinematics(motion, joints=...)`` (its operations, per component)."""
    motion = take.motion
    quats, chain = take.chain
    sk = motion.skeleton
    frames = motion.num_frames
    parents = {int(sk.parents[j]) for j in chain}          # joints with a child in the chain
    positions: dict[int, np.ndarray] = {}
    world_q: dict[int, np.ndarray] = {}
    for j in chain:                                      # parents come before their children
        p = int(sk.parents[j])
        if p < 0:
            positions[j] = (motion.root_positions.T.copy() if j == 0 else
                            np.repeat(sk.offsets[j][:, None], frames, axis=1))
            world_q[j] = quats[j]
            continue
        # quat_rotate(world_q[p], offset) = v + w t + u x t with t = 2 u x v, each cross
        # product component as np.cross forms it (a1 b2 - a2 b1, ...), on (3, F) blocks
        v = sk.offsets[j][:, None]
        q = world_q[p]
        u = q[1:]
        t = 2.0 * (u[_NEXT] * v[_NEXT2] - u[_NEXT2] * v[_NEXT])
        positions[j] = positions[p] + ((v + q[0] * t) + (u[_NEXT] * t[_NEXT2] - u[_NEXT2] * t[_NEXT]))
        if j in parents:
            world_q[j] = quat_mul(world_q[p].T, quats[j].T).T
    return {j: positions[j] for j in joints}


_NEXT, _NEXT2 = [1, 2, 0], [2, 0, 1]       # cross product index rotations


def _take_headings(take: Motion | _Take, pairs: list[tuple[int, int]] | None = None) -> np.ndarray:
    """:func:`heading_angles` of a take, with FK run only for the hip joints it may pick.

    The full FK of every joint of every take was a large share of the build; the heading
    reads only the hip candidates (by name), so those are filled and the rest left zero.
    A take of the fast conversion runs that FK on its component planes (same values).
    ``pairs``: ``facing.hip_pairs`` of the take's skeleton.
    """
    loaded = take if isinstance(take, _Take) else None
    motion = loaded.motion if loaded is not None else take
    if pairs is None:
        pairs = loaded.pairs if loaded is not None and loaded.pairs is not None else \
            hip_pairs(motion.skeleton)
    hips = sorted({j for pair in pairs for j in pair})
    if loaded is None or loaded.chain is None:
        world = np.zeros((motion.num_frames, motion.skeleton.num_joints, 3))
        if hips:
            world[:, hips] = forward_kinematics(motion, joints=hips)
        return heading_angles(motion.skeleton, world, pairs)
    positions = _chain_positions(loaded, set(hips))
    rest = None
    if motion.num_frames:
        rest = np.zeros((motion.skeleton.num_joints, 3))
        for j in hips:
            rest[j] = positions[j][:, 0]
    lj, rj = hip_joints(motion.skeleton, rest, pairs)     # heading_angles, on planes
    across_x = positions[lj][0] - positions[rj][0]
    across_y = positions[lj][1] - positions[rj][1]
    return np.arctan2(-across_x, across_y)


@dataclass
class _Cut:
    """Where one segment's clip went: library rows, source frames and event offset."""

    offset: int
    length: int
    source: str
    ball: np.ndarray
    start: int
    end: int
    event: int | None
    source_fps: float | None


def _same_skeleton(a: Skeleton, b: Skeleton) -> tuple[str | None, float]:
    """(why two metre skeletons are not one skeleton or None, largest offset difference in m).

    Joints and hierarchy must match and bone lengths agree within ``BONE_TOLERANCE_M``; offset
    directions may differ a little (a retarget to the same rig, e.g. CMU 69 on the SNU rig).
    """
    if a is b:                     # takes of one session share their parsed skeleton
        return None, 0.0
    if a.names != b.names:
        return f"joints differ ({a.num_joints} vs {b.num_joints} joints)", 0.0
    if not np.array_equal(a.parents, b.parents):
        return "joint hierarchy differs", 0.0
    if a.num_joints < 2:
        return None, 0.0
    length_diff = float(np.abs(a.bone_lengths()[1:] - b.bone_lengths()[1:]).max())
    if length_diff > BONE_TOLERANCE_M:
        return f"bone lengths differ by up to {length_diff * 100:.1f} cm", length_diff
    return None, float(np.abs(a.offsets[1:] - b.offsets[1:]).max())


def _ball_codes(spans: list[tuple[int, int, str]], num_frames: int) -> np.ndarray:
    codes = np.full(num_frames, BALL_NONE, dtype=np.int8)
    for start, end, hand in spans:
        codes[max(start, 0):min(end, num_frames - 1) + 1] = BALL_HAND_CODES[hand]
    return codes


def _majority_hand(codes: np.ndarray) -> str | None:
    counts = np.bincount(codes.astype(np.int64), minlength=3)
    if counts[1] == 0 and counts[2] == 0:
        return None
    return BALL_HAND_NAMES[1 if counts[1] >= counts[2] else 2]


def _partner_placement(clips: list[Clip], root: np.ndarray,
                       headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Partner start pose in each clip's start frame, and the partner's start lag in frames."""
    index = {clip.clip_id: i for i, clip in enumerate(clips)}
    pose = np.full((len(clips), 3), np.nan, dtype=np.float32)
    lag = np.zeros(len(clips), dtype=np.int32)
    for i, clip in enumerate(clips):
        j = index.get(clip.partner) if clip.partner else None
        if j is None:
            continue
        other = clips[j]
        h0 = float(headings[clip.offset])
        delta = root[other.offset, :2].astype(np.float64) - root[clip.offset, :2]
        pose[i, :2] = rotate_xy(delta, -h0)
        pose[i, 2] = wrap_angle(float(headings[other.offset]) - h0)
        lag[i] = other.start - clip.start
    return pose, lag


def _add_mirrored(clips: list[Clip], skeleton: Skeleton, mode: str, notes: list[str],
                  root: np.ndarray, rot: np.ndarray, head: np.ndarray,
                  ball: np.ndarray) -> tuple[np.ndarray, ...]:
    """Append mirrored copies of the chosen clips (records and frame rows), in place for clips."""
    chosen = clips_to_mirror(clips, mode, THIN_CLIP_COUNT)
    perm = mirror_joint_map(skeleton) if chosen else None
    if perm is None:
        if chosen:
            notes.append("mirroring skipped: the skeleton is not left-right symmetric")
            log.warning(notes[-1])
        return root, rot, head, ball
    rows = np.concatenate([np.arange(clips[i].offset, clips[i].offset + clips[i].length)
                           for i in chosen])
    m_root, m_rot, m_head, m_ball = mirror_frames(root[rows], rot[rows], head[rows], ball[rows],
                                                  perm)
    ids = {clips[i].clip_id for i in chosen}
    offset = root.shape[0]
    for i in chosen:
        clips.append(mirrored_clip(clips[i], offset, ids))
        offset += clips[i].length
    notes.append(f"added {len(chosen)} mirrored clip(s) ({mode})")
    return (np.concatenate([root, m_root]), np.concatenate([rot, m_rot]),
            np.concatenate([head, m_head]), np.concatenate([ball, m_ball]))


@dataclass
class _Labels:
    """Every labelled span of a build, and what the folders said besides the spans."""

    segments: list[Segment]
    ball_spans: dict[Path, list[tuple[int, int, str]]]
    skipped: list[str]
    label_files: dict[Path, set[Path]]
    auto_spans: dict[Path, tuple[int, int] | None]
    where: str                      # the sources, for messages


def _gather_labels(sources: list[Path], labels_csv: Path | None,
                   given: list[Segment] | None, auto_locomotion: list[Path] | None) -> _Labels:
    """Read the folders' labels (SNU or file-name prefixes), the CSV's rows and the given
    spans; spans whose label serves no terminal are skipped (and reported)."""
    auto_folders = {Path(a).resolve() for a in auto_locomotion or []}
    sources += [Path(a) for a in auto_locomotion or []
                if Path(a).resolve() not in {s.resolve() for s in sources}]
    listed = labels_csv is not None or bool(given)
    if not sources and not listed:
        raise LibraryError("no sources given", hint="pass --source DIR (and/or --labels CSV)")
    scanned = [scan_source(folder, use_prefix=not listed) for folder in sources]
    for src in scanned:
        if not src.segments and not listed and not (
                src.folder.resolve() in auto_folders and src.unlabelled):
            raise LibraryError("source folder has no labelled clips", where=str(src.folder),
                               hint="SNU layout needs annotation/*.lab; otherwise give --labels "
                                    "CSV or name files <label>_*.bvh (e.g. walk_01.bvh)")
    segments: list[Segment] = [s for src in scanned for s in src.segments]
    ball_spans: dict[Path, list[tuple[int, int, str]]] = {}
    for src in scanned:
        motion_dir = src.folder / "motion" if (src.folder / "motion").is_dir() else src.folder
        for name, spans in src.ball_spans.items():
            ball_spans.setdefault((motion_dir / name).resolve(), []).extend(spans)
    skipped: list[str] = [s for src in scanned for s in src.skipped]
    label_files = {p: t for src in scanned for p, t in src.label_files.items()}
    if labels_csv is not None:
        segments.extend(read_labels_csv(Path(labels_csv), sources))
    segments.extend(given or [])
    unmapped = Counter(s.label for s in segments if terminal_for(s.label) is None)
    for label, count in sorted(unmapped.items()):
        skipped.append(f"label {label!r}: {count} segment(s) serve no terminal")
        log.warning("skipping %d segment(s) labelled %r: no terminal", count, label)
    segments = [s for s in segments if terminal_for(s.label) is not None]
    auto_spans: dict[Path, tuple[int, int] | None] = {}
    for src in scanned:
        if src.folder.resolve() in auto_folders:
            auto_spans.update({path.resolve(): span for path, span in src.unlabelled.items()})
    where = ", ".join(str(s) for s in sources) or str(labels_csv or "the given segments")
    if not segments and not auto_spans:
        raise LibraryError("no labelled clips found", where=where,
                           hint="SNU layout needs annotation/*.lab; otherwise give --labels CSV "
                                "or name files <label>_*.bvh")
    return _Labels(segments, ball_spans, skipped, label_files, auto_spans, where)


@dataclass
class _Rows:
    """The library's frame rows, piece by piece as the clips were cut, and where each went."""

    skeleton: Skeleton | None = None
    root: list[np.ndarray] = field(default_factory=list)
    rotations: list[np.ndarray] = field(default_factory=list)
    headings: list[np.ndarray] = field(default_factory=list)
    ball: list[np.ndarray] = field(default_factory=list)
    cuts: dict[int, _Cut] = field(default_factory=dict)
    offset: int = 0


def _check_skeleton(rows: _Rows, skeleton: Skeleton, first: Path, path: Path,
                    skipped: list[str]) -> None:
    why, offset_diff = _same_skeleton(rows.skeleton, skeleton)
    if why:
        raise LibraryError(f"one library holds one skeleton, but {why}",
                           where=f"{first} vs {path}",
                           hint="build a separate library per skeleton (or retarget first)")
    if offset_diff > BONE_TOLERANCE_M:
        note = (f"{path.name}: same rig as {first.name} but joint offsets differ by up to "
                f"{offset_diff * 100:.1f} cm; played on the library skeleton")
        log.warning(note)
        skipped.append(note)


def _cut_take(rows: _Rows, labels: _Labels, indices: list[int], path: Path, loaded: _Take,
              headings: np.ndarray, ball: np.ndarray, source_name: str) -> None:
    """Cut the take's labelled spans (``indices`` into ``labels.segments``) into rows."""
    take = loaded.motion
    segments = labels.segments
    for index in sorted(indices, key=lambda i: (segments[i].start, i)):
        segment = segments[index]
        start = segment.start
        if segment.end is None and start == 0 and loaded.converter_tpose:
            start = 1                              # the converter's T-pose is no motion
        end = loaded.source_frames - 1 if segment.end is None else segment.end
        if end >= loaded.source_frames:
            raise LabelError(f"frame range [{segment.start}, {end}] runs past the last "
                             f"frame {loaded.source_frames - 1} of {path.name}",
                             where=segment.where, hint="frames are 0-based and inclusive")
        first, last = loaded.to_library(start), loaded.to_library(end)
        if last - first + 1 < 2:
            labels.skipped.append(f"{segment.where}: clip shorter than 2 frames")
            continue
        span = slice(first, last + 1)
        rows.root.append(take.root_positions[span])
        rows.rotations.append(take.rotations[span])
        rows.headings.append(headings[span])
        rows.ball.append(ball[span])
        event = None
        if segment.event_frame is not None:
            if start <= segment.event_frame <= end:
                event = loaded.to_library(segment.event_frame) - first
            else:
                labels.skipped.append(f"{segment.where}: event frame {segment.event_frame} "
                                      f"outside the clip; event dropped")
        rows.cuts[index] = _Cut(offset=rows.offset, length=last - first + 1,
                                source=source_name, ball=ball[span], start=start, end=end,
                                event=event,
                                source_fps=None if loaded.ratio == 1.0 else loaded.source_fps)
        rows.offset += last - first + 1


def _read_takes(labels: _Labels, by_file: dict[Path, list[int]], units: str, fps: float,
                provenance: ProvenanceRecorder) -> _Rows:
    """Every take once, in path order: one skeleton, headings, ball hands, auto-locomotion
    spans (appended to the segments), then its clips' rows."""
    rows = _Rows()
    first_file: Path | None = None
    skeletons = _Skeletons()
    for path in sorted(by_file):
        loaded = _load_take(path, units, fps, skeletons)
        take = loaded.motion
        if rows.skeleton is None:
            rows.skeleton, first_file = take.skeleton, path
        else:
            _check_skeleton(rows, take.skeleton, first_file, path, labels.skipped)
        if take.joint_translations is not None:
            log.warning("%s: joint position channels are not kept in the library", path)
        try:
            headings = _take_headings(loaded)
        except ValueError as exc:
            raise LibraryError(str(exc), where=str(path),
                               hint="the library needs a skeleton with left/right hip joints") from None
        ball_source = _ball_codes(labels.ball_spans.get(path, []), loaded.source_frames)
        ball = ball_source[loaded.all_to_source()]
        source_name = provenance.name(path)
        if path in labels.auto_spans:
            first, last = labels.auto_spans[path] or (0, loaded.source_frames - 1)
            for start, end, label in forward_locomotion_windows(
                    take.root_positions, headings, take.fps, loaded.to_library(first),
                    loaded.to_library(last), exclude=ball > 0):
                by_file[path].append(len(labels.segments))
                labels.segments.append(Segment(file=path, label=label,
                                               start=loaded.to_source(start),
                                               end=loaded.to_source(end), where=f"{path}:auto",
                                               label_source="auto"))
        _cut_take(rows, labels, by_file[path], path, loaded, headings, ball, source_name)
    if rows.skeleton is None or not rows.cuts:
        raise LibraryError("no clip of at least 2 frames could be cut", where=labels.where,
                           hint="check the labels' frame ranges")
    return rows


def clip_id_of(file: Path | str, start: int, end: int, label: str) -> str:
    """A clip's id, ``<file stem>:<start>-<end>:<label>`` (inclusive source frames; a second
    clip of the same span and label gets ``#2``)."""
    return f"{Path(file).stem}:{start}-{end}:{label}"


def _clip_table(segments: list[Segment], cuts: dict[int, _Cut],
                partners: dict[int, int]) -> list[Clip]:
    """Clip records in row order: ids first (partners refer to them), then the records."""
    ids: dict[int, str] = {}
    seen: Counter = Counter()
    order = sorted(cuts, key=lambda i: cuts[i].offset)      # row order
    for index in order:
        cut = cuts[index]
        base = clip_id_of(segments[index].file, cut.start, cut.end, segments[index].label)
        seen[base] += 1
        ids[index] = base if seen[base] == 1 else f"{base}#{seen[base]}"
    clips: list[Clip] = []
    for index in order:
        segment, cut = segments[index], cuts[index]
        event_name = event_for(segment.label)
        events = {event_name: cut.event} if event_name and cut.event is not None else {}
        partner = partners.get(index)
        clips.append(Clip(
            clip_id=ids[index], terminal=terminal_for(segment.label) or "", label=segment.label,
            source=cut.source, start=cut.start, end=cut.end, events=events,
            partner=ids.get(partner) if partner is not None else None,
            ball_hand=_majority_hand(cut.ball), offset=cut.offset, length=cut.length,
            take=segment.take, person=segment.person, label_source=segment.label_source,
            source_fps=cut.source_fps))
    return clips


def build_library(sources: list[Path], labels_csv: Path | None = None, *,
                  segments: list[Segment] | None = None,
                  units: str = "auto", fps: float = LIBRARY_FPS,
                  auto_locomotion: list[Path] | None = None,
                  mirror: str = "none") -> ActionLibrary:
    """Build an ``ActionLibrary`` from source folders (see module docstring).

    ``segments`` are labelled spans of BVH files given directly (``labels.Segment``, e.g.
    the Blender import's CSV rows and labelled files); like a labels CSV, they turn off
    file-name prefix labels in ``sources``. ``auto_locomotion`` names SNU-layout folders
    (added to ``sources`` when missing) whose unlabelled takes with a ``transition/`` span
    also give forward walk/run clips (``label_source="auto"``), e.g. ``snu_cmu69_retarget``;
    frames with the ball in hand are never used. ``mirror`` (``none``/``thin``/``all``)
    adds left-right mirrored copies (``label_source="mirror"``) of all clips or of those
    whose mirrored terminal is thin.

    Raises ``LibraryError`` when nothing usable is found or skeletons are mixed, and
    ``LabelError``/``BVHError`` (file:line) for malformed input.
    """
    labels = _gather_labels([Path(s) for s in sources], labels_csv, segments, auto_locomotion)
    partners = match_partners(labels.segments)
    provenance = ProvenanceRecorder()
    by_file: dict[Path, list[int]] = {}
    for index, segment in enumerate(labels.segments):
        by_file.setdefault(segment.file.resolve(), []).append(index)
    for path in labels.auto_spans:
        by_file.setdefault(path, [])
    rows = _read_takes(labels, by_file, units, fps, provenance)
    clips = _clip_table(labels.segments, rows.cuts, partners)
    used_takes = {path for path, indices in by_file.items()
                  if any(index in rows.cuts for index in indices)}
    for take_path in sorted(used_takes):
        provenance.add(take_path)
    for lab in sorted(labels.label_files):
        if labels.label_files[lab] & used_takes:
            provenance.add(lab)
    return _assemble(rows, clips, float(fps), mirror, labels.skipped, provenance)


def _assemble(rows: _Rows, clips: list[Clip], fps: float, mirror: str, skipped: list[str],
              provenance: ProvenanceRecorder) -> ActionLibrary:
    """The library of the cut rows: mirrored copies, features, transition costs, partners'
    placement, thin and missing terminals."""
    skeleton = rows.skeleton
    pieces_rot = rows.rotations
    root64, head64 = np.concatenate(rows.root), np.concatenate(rows.headings)
    ball = np.concatenate(rows.ball)
    boundary = None
    num_rows = sum(len(piece) for piece in pieces_rot)
    rot_shape = (num_rows,) + pieces_rot[0].shape[1:]
    if mirror != "none":
        # (C order: the pieces may be views of a take's component planes)
        rot64 = np.concatenate(pieces_rot, out=np.empty(rot_shape))
        root64, rot64, head64, ball = _add_mirrored(clips, skeleton, mirror, skipped,
                                                    root64, rot64, head64, ball)
        rotations = rot64.astype(np.float32)
    else:
        # the library's float32 rows straight from the takes (no float64 copy of all of
        # them); features read only each clip's two first and two last rows
        rot64 = None
        rotations = np.concatenate(pieces_rot, out=np.empty(rot_shape, dtype=np.float32),
                                   casting="same_kind")
        boundary = np.stack([piece[[0, 1, -2, -1]] for piece in pieces_rot])
    root = root64.astype(np.float32)
    headings = head64.astype(np.float32)
    offsets = np.array([c.offset for c in clips])
    lengths = np.array([c.length for c in clips])
    features = compute_features(root64, rot64, head64, offsets, lengths,
                                boundary_rotations=boundary)
    weights = lee_joint_weights(skeleton)
    cost = transition_costs(features.boundary_pose, features.boundary_velocity,
                            features.boundary_root, weights)
    partner_pose, partner_lag = _partner_placement(clips, root, headings)
    counts = Counter(c.terminal for c in clips)
    thin = {t: int(n) for t, n in sorted(counts.items()) if n < THIN_CLIP_COUNT}
    grammar_like = any(t in BASKETBALL_TERMINALS for t in counts)
    missing = [t for t in BASKETBALL_TERMINALS if t not in counts] if grammar_like else []
    for terminal, n in thin.items():
        log.warning("thin terminal %s: only %d clip(s)", terminal, n)
    if missing:
        log.warning("terminals with no clips: %s", ", ".join(missing))
    return ActionLibrary(
        skeleton=skeleton, fps=fps, clips=clips, root_positions=root,
        rotations=rotations, headings=headings, ball_hands=ball,
        local_path_rows=features.local_path_rows, displacement=features.displacement,
        heading_change=features.heading_change, boundary_pose=features.boundary_pose,
        boundary_velocity=features.boundary_velocity, boundary_root=features.boundary_root,
        transition_cost=cost,
        provenance=[provenance.rows[name] for name in sorted(provenance.rows)], thin_terminals=thin,
        missing_terminals=missing, skipped=skipped, joint_weights=weights,
        partner_pose=partner_pose, partner_lag=partner_lag)
