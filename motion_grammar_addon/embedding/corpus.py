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
from typing import Callable

import numpy as np

from ..errors import LibraryError
from ..library.labels import read_lab
from ..library.terminals import terminal_for
from ..motion import Motion, read_bvh
from ..motion.bvh import drop_converter_tpose, has_converter_tpose
from ..motion.resample import resample
from .frames import pose_features, skeleton_signature

log = logging.getLogger(__name__)
FPS = 30.0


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


def prepare_motion(motion: Motion) -> Motion:
    """The motion as the networks see it: no converter T-pose, at the corpus rate."""
    if has_converter_tpose(motion):
        motion = drop_converter_tpose(motion)
    if abs(motion.fps - FPS) > 1e-3:
        motion = resample(motion, FPS)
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


def load_corpus(sources: list[Path], terminals: list[str] | None = None,
                progress: Callable[[str, float], None] | None = None,
                ) -> tuple[list[Take], list[str]]:
    """Read every take under ``sources``; returns (takes, terminal names of the labels)."""
    files: list[tuple[Path, Path]] = []
    for source in sources:
        source = Path(source)
        if not source.is_dir():
            raise LibraryError("not a folder", where=str(source),
                               hint="give folders of BVH files (SNU layout or plain)")
        files += [(source, f) for f in _bvh_files(source)]
    if not files:
        raise LibraryError("no BVH files found", where=", ".join(map(str, sources)))
    labelled = {str(src): _segments_by_file(src) for src in {s for s, _ in files}}
    names: list[str] = list(terminals or [])
    takes: list[Take] = []
    signature = None
    first_file = None
    for k, (source, path) in enumerate(files):
        motion = prepare_motion(read_bvh(path))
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
        for seg in labelled[str(source)].get(path.name, []):
            terminal = terminal_for(seg.label)
            if terminal is None or seg.end is None:
                continue
            if terminals is not None and terminal not in names:
                continue
            if terminal not in names:
                names.append(terminal)
            start, end = max(0, seg.start), min(n - 1, seg.end)
            if end <= start:
                continue
            labels[start:end + 1] = names.index(terminal)
            i = np.arange(end - start + 1)
            phase[start:end + 1] = np.sin(np.pi * i / (end - start)).astype(np.float32)
            clips.append((start, end, terminal))
        takes.append(Take(path.stem, take_group(path.stem), motion, pose_features(motion),
                          labels, phase, sorted(clips)))
        if progress:
            progress(f"read {path.name}", (k + 1) / len(files))
    return takes, names


def split_takes(takes: list[Take], holdout: float = 0.15, seed: int = 0,
                ) -> tuple[list[Take], list[Take]]:
    """Hold out about ``holdout`` of the labelled takes, whole takes with all their players."""
    groups = sorted({t.group for t in takes if (t.labels >= 0).any()})
    rng = np.random.default_rng(seed)
    count = max(1, int(round(holdout * len(groups)))) if len(groups) > 1 else 0
    held = set(rng.choice(groups, size=count, replace=False).tolist()) if count else set()
    return [t for t in takes if t.group not in held], [t for t in takes if t.group in held]
