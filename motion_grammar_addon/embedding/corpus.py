"""Training data for the embedding: takes with optional per-frame labels.

A source folder is either the SNU layout (``motion/*.bvh`` with ``annotation/*.lab``) or a
folder of BVH files without labels. Takes are resampled to one rate; the converter T-pose of
CMU files is dropped. All takes of one corpus must share one skeleton (one model per
skeleton): a mixed corpus is refused with the files named.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
import numpy as np

from ..errors import LibraryError
from ..library.build import LIBRARY_FPS
from ..library.labels import read_lab
from ..library.terminals import terminal_for
from ..motion import Motion, read_bvh
from ..cancel import CancelToken
from ..motion.bvh import drop_converter_tpose, has_converter_tpose
from ..motion.resample import resample
from ..progress import Progress, ProgressFn
from .frames import pose_features, root_features, skeleton_signature
from .model import Cancelled

log = logging.getLogger(__name__)


@dataclass
class Take:
    """One player's capture: features per frame, labels where known (-1 = unlabelled)."""

    name: str
    group: str                    # the take shared by all its players (hold-out unit)
    motion: Motion
    features: np.ndarray
    labels: np.ndarray            # (F,) terminal index or -1
    phase: np.ndarray             # (F,) sin(pi * i / N) inside labelled clips, nan outside
    clips: list[tuple[int, int, str]] = field(default_factory=list)  # inclusive spans
    root: np.ndarray | None = None  # (F, 9) frames.root_features


def prepare_motion(motion: Motion) -> Motion:
    """The motion as the networks see it: no converter T-pose, at the library's rate."""
    if has_converter_tpose(motion):
        motion = drop_converter_tpose(motion)
    if abs(motion.fps - LIBRARY_FPS) > 1e-3:
        motion = resample(motion, LIBRARY_FPS)
    return motion


def _bvh_files(folder: Path) -> list[Path]:
    motion = folder / "motion"
    base = motion if motion.is_dir() else folder
    return sorted(p for p in base.glob("*.bvh") if p.name.lower() != "t_pose.bvh")


def _segments_by_file(folder: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    annotation = folder / "annotation"
    if not annotation.is_dir():
        return out
    for lab in sorted(annotation.glob("*.lab")):
        segments, _ = read_lab(lab, folder / "motion")
        for seg in segments:
            out.setdefault(seg.file.name, []).append(seg)
    return out


def take_group(name: str) -> str:
    """``s_003_1_2`` (session 003, take 1, player 2) -> ``s_003_1``; CMU ``06_01`` stays."""
    parts = name.split("_")
    return "_".join(parts[:3]) if name.startswith("s_") and len(parts) >= 4 else name


def session_of(take: "Take | str") -> str:
    """The capture session, the unit of cross-validation: ``s_003_1_2`` -> ``s_003``; a CMU
    take ``69_01`` -> ``69`` (its subject's session)."""
    name = take if isinstance(take, str) else take.name
    parts = name.split("_")
    if name.startswith("s_") and len(parts) >= 2:
        return "_".join(parts[:2])
    return parts[0]


def _files_and_segments(sources: list[Path], segments) -> dict[Path, list]:
    """Every BVH file to read, with its labelled segments: the folders' files (SNU ``.lab``
    labels where there are) and the files of ``segments`` (library labels), each span once."""
    files: dict[Path, list] = {}
    for source in sources:
        source = Path(source)
        if not source.is_dir():
            raise LibraryError("not a folder", where=str(source),
                               hint="give folders of BVH files (SNU layout or plain)")
        by_name = _segments_by_file(source)
        for f in _bvh_files(source):
            files.setdefault(f.resolve(), []).extend(by_name.get(f.name, []))
    for seg in segments:
        files.setdefault(Path(seg.file).resolve(), []).append(seg)
    for path, segs in files.items():
        seen: set = set()
        files[path] = [g for g in segs if (key := (g.start, g.end, g.label)) not in seen
                       and not seen.add(key)]
    return files


def _prepared_frame(frame: int, raw: Motion, prepared: Motion) -> int:
    """A source BVH frame in the frames of ``prepare_motion(raw)``."""
    offset = int(has_converter_tpose(raw))
    return int(round((frame - offset) * prepared.fps / raw.fps))


def load_corpus(sources: list[Path], terminals: list[str] | None = None,
                progress: ProgressFn | None = None, segments=(),
                cancel: CancelToken | None = None) -> tuple[list[Take], list[str]]:
    """Read every take of ``sources`` (folders) and of ``segments`` (library segments,
    ``library.labels.Segment``, frames of their BVH files); returns (takes, terminal names of
    the labels). ``terminals`` fixes the names (labels of other terminals are ignored)."""
    files = _files_and_segments(list(sources), list(segments))
    if not files:
        raise LibraryError("no BVH files found", where=", ".join(map(str, sources)) or
                           "the library's sources")
    names: list[str] = list(terminals or [])
    takes: list[Take] = []
    signature = None
    first_file = None
    for k, (path, segs) in enumerate(sorted(files.items())):
        if cancel is not None and cancel.cancelled:
            raise Cancelled("reading takes")
        raw = read_bvh(path)
        motion = prepare_motion(raw)
        sig = skeleton_signature(motion.skeleton)
        if signature is None:
            signature, first_file = sig, path
        elif sig != signature:
            raise LibraryError(
                f"skeleton differs from {first_file.name}'s", where=str(path),
                hint="train one model per skeleton: pass only sources that share a skeleton")
        n = motion.num_frames
        labels = np.full(n, -1, dtype=np.int64)
        phase = np.full(n, np.nan, dtype=np.float32)
        clips = []
        for seg in segs:
            terminal = terminal_for(seg.label)
            if terminal is None:
                continue
            if terminals is not None and terminal not in names:
                continue
            end_raw = raw.num_frames - 1 if seg.end is None else seg.end
            start = max(0, _prepared_frame(seg.start, raw, motion))
            end = min(n - 1, _prepared_frame(end_raw, raw, motion))
            if end <= start:
                continue
            if terminal not in names:
                names.append(terminal)
            labels[start:end + 1] = names.index(terminal)
            i = np.arange(end - start + 1)
            phase[start:end + 1] = np.sin(np.pi * i / (end - start)).astype(np.float32)
            clips.append((start, end, terminal))
        takes.append(Take(path.stem, take_group(path.stem), motion, pose_features(motion),
                          labels, phase, sorted(clips), root_features(motion)))
        if progress:
            progress(Progress(f"read {path.name}", (k + 1) / len(files), "reading"))
    return takes, names


def load_retargeted(sources: list[Path], skeleton, progress: ProgressFn | None = None,
                    cancel: CancelToken | None = None) -> list[Take]:
    """Unlabelled takes of other skeletons (plain folders of BVH files, e.g. the CMU
    takes) carried onto ``skeleton`` by the engine's retargeting
    (``retarget.onto_skeleton``): more frames for the autoencoder, which learns from every
    frame labelled or not, while one model still serves one skeleton. Takes already of
    ``skeleton`` are read as they are."""
    from ..retarget.onto_skeleton import retarget_motion
    files = [f for source in sources for f in _bvh_files(Path(source))]
    signature = skeleton_signature(skeleton)
    takes = []
    for k, path in enumerate(files):
        if cancel is not None and cancel.cancelled:
            raise Cancelled("retargeting takes")
        motion = prepare_motion(read_bvh(path))
        if skeleton_signature(motion.skeleton) != signature:
            motion = retarget_motion(motion, skeleton)
        n = motion.num_frames
        takes.append(Take(path.stem, take_group(path.stem), motion, pose_features(motion),
                          np.full(n, -1, dtype=np.int64), np.full(n, np.nan, dtype=np.float32),
                          [], root_features(motion)))
        if progress:
            progress(Progress(f"retargeted {path.name}", (k + 1) / len(files), "retargeting"))
    return takes


def split_takes(takes: list[Take], holdout: float = 0.15, seed: int = 0,
                ) -> tuple[list[Take], list[Take]]:
    """Hold out about ``holdout`` of the labelled takes, whole takes with all their players."""
    groups = sorted({t.group for t in takes if (t.labels >= 0).any()})
    rng = np.random.default_rng(seed)
    count = max(1, int(round(holdout * len(groups)))) if len(groups) > 1 else 0
    held = set(rng.choice(groups, size=count, replace=False).tolist()) if count else set()
    return [t for t in takes if t.group not in held], [t for t in takes if t.group in held]
