"""What one source folder holds: labelled segments, ball spans, unlabelled takes, label files.

A folder with ``annotation/*.lab`` is read in the SNU layout (``motion/``, ``ballAnnotation/``,
``transition/``); any other folder is labelled by its files' name prefixes (``walk_01.bvh``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import LibraryError
from .labels import (Segment, read_ball_annotation, read_lab, read_prefix_labels,
                     read_transition_spans)


@dataclass
class SourceScan:
    """Segments found in one source folder plus what it needs for provenance."""

    folder: Path
    segments: list[Segment]
    ball_spans: dict[str, list[tuple[int, int, str]]] = field(default_factory=dict)
    label_files: dict[Path, set[Path]] = field(default_factory=dict)   # label file -> takes
    skipped: list[str] = field(default_factory=list)
    unlabelled: dict[Path, tuple[int, int] | None] = field(default_factory=dict)


def scan_source(folder: Path, use_prefix: bool) -> SourceScan:
    """Read a source folder's labels (SNU layout, else file-name prefixes when ``use_prefix``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise LibraryError("source folder not found", where=str(folder),
                           hint="pass a folder with BVH files (SNU layout: motion/, annotation/)")
    annotation = folder / "annotation"
    lab_files = sorted(annotation.glob("*.lab")) if annotation.is_dir() else []
    if lab_files:
        motion_dir = folder / "motion" if (folder / "motion").is_dir() else folder
        source = SourceScan(folder, [])
        for lab in lab_files:
            segments, skipped = read_lab(lab, motion_dir)
            source.segments.extend(segments)
            source.skipped.extend(skipped)
            source.label_files[lab] = {(motion_dir / s.file.name).resolve() for s in segments}
        labelled = {segment.file.name for segment in source.segments}
        transition = folder / "transition"
        spans: dict[str, tuple[int, int]] = {}
        for lab in sorted(transition.glob("*.lab")) if transition.is_dir() else []:
            found = read_transition_spans(lab)
            spans.update(found)
            source.label_files[lab] = {(motion_dir / name).resolve() for name in found
                                       if name not in labelled}
        source.unlabelled = {bvh: spans.get(bvh.name) for bvh in sorted(motion_dir.glob("*.bvh"))
                             if bvh.name not in labelled and bvh.name in spans}
        balls = folder / "ballAnnotation"
        for lab in sorted(balls.glob("*.lab")) if balls.is_dir() else []:
            found_balls = read_ball_annotation(lab)
            for name, hand_spans in found_balls.items():
                source.ball_spans.setdefault(name, []).extend(hand_spans)
            source.label_files[lab] = {(motion_dir / name).resolve() for name in found_balls}
        return source
    if not use_prefix:
        return SourceScan(folder, [])
    segments, skipped = [], []
    for sub in (folder, folder / "motion"):
        if sub.is_dir():
            found, missed = read_prefix_labels(sub)
            segments.extend(found)
            skipped.extend(missed)
    return SourceScan(folder, segments, skipped=skipped)
