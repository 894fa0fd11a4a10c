"""Reciprocal clips within one take: pass <-> catch, screen <-> push, shot <-> block.

In the SNU takes all players share one clock and court frame, so the receiver of a pass is the
segment of the ``oppositePerson`` in the same take whose frames overlap the pass and whose
catch frame comes at or after the release. Matching is one-to-one, best pairs first.
"""

from __future__ import annotations

from .labels import Segment
from .terminals import PARTNER_LABELS


def _overlap(a: Segment, b: Segment) -> int:
    if a.end is None or b.end is None:
        return 0
    return min(a.end, b.end) - max(a.start, b.start) + 1


def _pair_score(active: Segment, other: Segment) -> float | None:
    """Lower is better; None when the two cannot be partners."""
    if other.label not in PARTNER_LABELS.get(active.label, ()):
        return None
    if other.file == active.file or _overlap(active, other) <= 0:
        return None
    if active.opposite_person and other.person is not None and other.person != active.opposite_person:
        return None
    if other.opposite_person and active.person is not None and other.opposite_person != active.person:
        return None
    explicit = bool(active.opposite_person or other.opposite_person)
    if active.event_frame is not None and other.event_frame is not None:
        gap = other.event_frame - active.event_frame
        if active.label.startswith("pass") and gap < 0:
            return None  # a catch cannot come before the release
        score = float(abs(gap))
    else:
        score = 1000.0 - _overlap(active, other)
    # Pairs the annotators named explicitly beat pairs inferred from timing alone.
    return score if explicit else score + 10000.0


def match_partners(segments: list[Segment]) -> dict[int, int]:
    """Symmetric map segment index -> partner segment index (same take only)."""
    by_take: dict[str, list[int]] = {}
    for index, segment in enumerate(segments):
        if segment.take is not None:
            by_take.setdefault(segment.take, []).append(index)
    candidates: list[tuple[float, int, int]] = []
    for members in by_take.values():
        for a in members:
            if segments[a].label not in PARTNER_LABELS:
                continue
            for b in members:
                score = _pair_score(segments[a], segments[b])
                if score is not None:
                    candidates.append((score, a, b))
    partner: dict[int, int] = {}
    for _score, a, b in sorted(candidates):
        if a in partner or b in partner:
            continue
        partner[a] = b
        partner[b] = a
    return partner
