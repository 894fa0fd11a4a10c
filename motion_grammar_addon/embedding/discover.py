"""Candidate clips of a long take: the one discovery path of the CLI and Blender.

``discover_take`` prepares a take (30 fps, no converter T-pose), runs the model in numpy,
decodes the clips with the grammar (``decode.py``) and maps them back to the take's own
frames. Each clip carries its confidence (mean probability of its terminal over the clip) and
the runner-up terminal with its mean probability, for the review list (``segments.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from ..motion import Motion, read_bvh
from ..motion.bvh import has_converter_tpose
from .bundle import load_model
from .corpus import prepare_motion
from .events import EventEstimator
from .segments import ProposedClip


def to_source_frames(clips: list[ProposedClip], source, prepared) -> list[ProposedClip]:
    """Clips found on the prepared take (30 fps, no converter T-pose) in the source's frames."""
    offset = int(has_converter_tpose(source))          # the dropped frame 0
    scale = source.fps / prepared.fps
    last = source.num_frames - 1
    return [replace(c, start=min(last, offset + round(c.start * scale)),
                    end=min(last, offset + round(c.end * scale))) for c in clips]


def discover_take(model, raw: Motion, where: str = "",
                  grammar: bool = True) -> tuple[list[ProposedClip], Motion]:
    """Proposed clips of a take in its own frames, and the prepared motion the model saw.

    Refuses (``LibraryError``) a take of another skeleton than the model's."""
    model.check_skeleton(raw.skeleton, where)
    motion = prepare_motion(raw)
    boundary, probs = model.predict_motion(motion, where)
    return to_source_frames(model.decode(boundary, probs, grammar=grammar), raw, motion), motion


@dataclass
class TakeProposals:
    """The model's proposed clips of one BVH take, in the file's own frames."""

    path: Path
    source_frames: int
    source_fps: float
    clips: list[ProposedClip] = field(default_factory=list)
    model_path: str = ""


def propose_clips(path: Path, model_path: str | Path | None = None,
                  grammar: bool = True) -> TakeProposals:
    """``embed discover`` and Blender's Discover clips: the model (the shipped one when
    ``model_path`` is empty) on a BVH file, in numpy. Raises ``LibraryError`` for a model of
    another skeleton or a bad model file, ``BVHError`` for a bad take."""
    model = load_model(model_path or None)
    raw = read_bvh(path)
    clips, _ = discover_take(model, raw, where=str(path), grammar=grammar)
    return TakeProposals(Path(path), raw.num_frames, raw.fps, clips, str(model_path or ""))


def clip_events(path: Path, clips: list[tuple[int, int, str]]) -> list[tuple[str, int] | None]:
    """Event (name, absolute source frame) of each clip ``(start, end, terminal)`` of a BVH
    take, estimated from the motion (``events.EventEstimator``); None where a terminal has
    no event."""
    estimator = EventEstimator(read_bvh(path))
    return [estimator.event(terminal, start, end) for start, end, terminal in clips]
