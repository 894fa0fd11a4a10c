"""Full-body motion of a scene plan: library clips placed, root-aligned and stitched.

The plan (``motion-grammar/plan@1``) says which clip each player performs when and where its
root starts. This module turns that into one continuous local-rotation motion per player:

1. every clip instance is cut from the library, time-scaled to its scene frames if needed, and
   rigidly placed so its first root sample is at ``(x, y)`` facing ``heading_deg``;
2. the root is aligned to the plan's ``root_path`` (position and heading per frame), so what is
   rendered is what the synthesiser scored;
3. consecutive clips are joined with the thesis's Stitch (sec. 2.1): the boundary discontinuity
   ``D`` is split between both sides and faded out with ``w(t) = cos(pi/2 * |t - s| / Delta)``,
   for the root translation and for every joint rotation;
4. feet planted in the capture near a seam are pinned with two-bone IK (``footlock``), so the
   stitch does not make them slide.

Blender (``blender_io/nla.py``) writes exactly these arrays into actions, so the engine and the
evaluated rig agree frame by frame.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionGrammarError
from ..motion.facing import heading_angles, hip_joints
from ..motion.fk import forward_kinematics, pose_kinematics, rest_positions
from ..motion.motion import Motion
from ..motion.rotations import quat_about_z, quat_mul, quat_nlerp
from .footlock import lock_feet
from .stitch import STITCH_FRAMES, stitch_rotations, stitch_vectors

log = logging.getLogger(__name__)



@dataclass
class ClipInstance:
    """One clip of a player's action string, where it sits in the scene."""

    index: int            # position in the player's clip list
    clip_index: int       # row in ``library.clips``
    clip_id: str
    terminal: str
    start: int            # scene frames, inclusive
    end: int
    x: float
    y: float
    heading: float        # radians


@dataclass
class PlayerMotion:
    """A player's stitched motion over the whole scene (court frame, metres)."""

    player: str
    team: str
    root_positions: np.ndarray            # (F, 3)
    rotations: np.ndarray                 # (F, J, 4) local quats (w, x, y, z)
    instances: list[ClipInstance]
    target_root: np.ndarray | None        # (F, 3) plan root_path [x, y, heading rad]
    raw_positions: np.ndarray | None      # (F, J, 3) placed clips before stitching (for
    #                                       metrics; None when not asked for)
    source_rows: np.ndarray               # (F,) library frame row shown at each scene frame
    seams: list[int] = field(default_factory=list)  # first scene frame of every clip after the first
    joints: list[int] | None = None       # the joints ``rotations`` holds (None: all)


def _clip_lookup(library) -> dict[str, int]:
    return {c.clip_id: i for i, c in enumerate(library.clips)}


def _instances(player: dict, library, lookup: dict[str, int]) -> list[ClipInstance]:
    out: list[ClipInstance] = []
    pid = player.get("id", "?")
    for k, c in enumerate(player.get("clips", [])):
        cid = c.get("clip_id")
        if cid not in lookup:
            raise MotionGrammarError(
                f"clip {cid!r} is not in the action library",
                where=f"plan player {pid} clip {k}",
                hint="render the plan with the library it was synthesised from")
        out.append(ClipInstance(
            index=k, clip_index=lookup[cid], clip_id=cid,
            terminal=c.get("terminal", library.clips[lookup[cid]].terminal),
            start=int(c["start_frame"]), end=int(c["end_frame"]),
            x=float(c["x"]), y=float(c["y"]), heading=math.radians(float(c["heading_deg"]))))
    out.sort(key=lambda i: i.start)
    return out


def _clip_samples(library, clip_index: int, frames: int, joints: list[int] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The clip's root positions, rotations (of ``joints`` only, when given) and nearest
    library rows, resampled to ``frames``."""
    clip = library.clips[clip_index]
    rows = slice(clip.offset, clip.offset + clip.length)
    root = np.asarray(library.root_positions[rows], dtype=np.float64)
    rot = np.asarray(library.rotations[rows] if joints is None
                     else library.rotations[rows][:, joints], dtype=np.float64)
    rot = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
    if frames == clip.length:
        return root, rot, np.arange(clip.offset, clip.offset + clip.length)
    u = np.linspace(0.0, clip.length - 1, frames)
    lo = np.floor(u).astype(int)
    hi = np.minimum(lo + 1, clip.length - 1)
    t = (u - lo)[:, None]
    root = root[lo] * (1 - t) + root[hi] * t
    rot = quat_nlerp(rot[lo], rot[hi], t[:, :, None])
    return root, rot, clip.offset + np.rint(u).astype(int)


def clip_headings(skeleton, root: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Per-frame hip heading (radians) of clip samples as cut from the library (forward
    kinematics of the hips' chains only: the values a full run gives them)."""
    hips = forward_kinematics(Motion(skeleton, root, rot, 30.0),
                              joints=list(hip_joints(skeleton, rest_positions(skeleton))))
    return heading_angles(skeleton, hips, pairs=[(0, 1)])


def library_headings(library) -> dict[int, np.ndarray]:
    """{clip index: :func:`clip_headings` of the clip at its own length} for every clip, in
    one forward-kinematics pass over the library rows (the same values, row for row, as
    clip by clip: every step is per frame): the cache :func:`player_motion` takes."""
    root = np.asarray(library.root_positions, dtype=np.float64)
    rot = np.asarray(library.rotations, dtype=np.float64)
    every = clip_headings(library.skeleton, root,
                          rot / np.linalg.norm(rot, axis=-1, keepdims=True))
    return {i: every[c.offset:c.offset + c.length] for i, c in enumerate(library.clips)}


def place_clip(skeleton, root: np.ndarray, rot: np.ndarray, x: float, y: float,
               heading: float, headings: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rigidly move a clip so its first root sample is at (x, y) with hip heading ``heading``;
    ``headings``: the samples' own :func:`clip_headings`, when the caller keeps them.

    Returns placed root positions, rotations and the per-frame heading (radians).
    """
    if headings is None:
        headings = clip_headings(skeleton, root, rot)
    turn = heading - headings[0]
    c, s = math.cos(turn), math.sin(turn)
    rel = root[:, :2] - root[0, :2]
    placed_root = np.column_stack([c * rel[:, 0] - s * rel[:, 1] + x,
                                   s * rel[:, 0] + c * rel[:, 1] + y, root[:, 2]])
    placed_rot = rot.copy()
    placed_rot[:, 0] = quat_mul(quat_about_z(turn), rot[:, 0])
    return placed_root, placed_rot, headings + turn


def _stitch(root: np.ndarray, rot: np.ndarray, seam: int, lo: int, hi: int,
            delta: int = STITCH_FRAMES) -> None:
    """Stitch in place at ``seam`` (first frame of the later clip); [lo, hi) bound both clips.

    The discontinuity ``D`` between the later clip's first frame and a one-step extrapolation of
    the earlier clip is split: the earlier side is warped by +D/2, the later by -D/2, each faded
    with the thesis window, so the seam frames become consecutive samples of one motion.
    """
    stitch_vectors(root, seam, lo, hi, delta)
    stitch_rotations(rot, seam, lo, hi, delta)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _follow_root_path(player: dict, frame_count: int, root: np.ndarray, rot: np.ndarray,
                      heading: np.ndarray) -> np.ndarray | None:
    """Move the placed clips' root onto the plan's ``root_path`` (x, y and heading; in
    place), which the plan states; returns it (heading in radians), None without one."""
    if player.get("root_path") is None:
        return None
    pid = player.get("id", "?")
    target = np.asarray(player["root_path"], dtype=np.float64)
    if target.shape != (frame_count, 3):
        raise MotionGrammarError(
            f"root_path has shape {target.shape}, expected ({frame_count}, 3)",
            where=f"plan player {pid}", hint="root_path needs one [x, y, heading_deg] per frame")
    target = target.copy()
    target[:, 2] = np.radians(target[:, 2])
    residual = np.linalg.norm(target[:, :2] - root[:, :2], axis=1)
    if residual.max() > 0.05:
        log.info("player %s: plan root_path differs from the placed clips by up to %.3f m; "
                 "following root_path", pid, residual.max())
    turn = _wrap(target[:, 2] - heading)
    root[:, :2] = target[:, :2]
    rot[:, 0] = quat_mul(quat_about_z(turn), rot[:, 0])
    return target


def player_motion(player: dict, library, frame_count: int,
                  lookup: dict[str, int] | None = None, stitch: bool = True,
                  lock_feet_at_seams: bool = True, headings: dict | None = None,
                  raw: bool = True, joints: list[int] | None = None) -> PlayerMotion:
    """Build one player's continuous motion from the plan entry ``player``. ``headings``:
    a cache {clip index: :func:`clip_headings`} the caller keeps across calls (the
    sampler's ball timing); ``raw=False`` leaves ``raw_positions`` None (only metrics read
    them); ``joints`` (the root first, parents before children) keeps only those joints'
    rotations, with the values a full run gives them (every step is per joint; no foot
    lock, which needs the legs)."""
    if joints is not None and (joints[0] != 0 or lock_feet_at_seams or raw):
        raise ValueError("a joint subset starts at the root, without foot lock or raw poses")
    skeleton = library.skeleton
    lookup = lookup if lookup is not None else _clip_lookup(library)
    instances = _instances(player, library, lookup)
    pid = player.get("id", "?")
    if not instances:
        raise MotionGrammarError("player has no clips", where=f"plan player {pid}",
                                 hint="re-run synthesis; every player needs an action string")
    root = np.zeros((frame_count, 3))
    rot = np.zeros((frame_count, len(skeleton.names) if joints is None else len(joints), 4))
    heading = np.zeros(frame_count)
    source = np.zeros(frame_count, dtype=np.int64)
    filled = np.zeros(frame_count, dtype=bool)
    for inst in instances:
        n = inst.end - inst.start + 1
        if n <= 0:
            raise MotionGrammarError(f"clip {inst.clip_id} ends before it starts",
                                     where=f"plan player {pid} clip {inst.index}")
        keep = headings is not None and n == library.clips[inst.clip_index].length
        own = headings.get(inst.clip_index) if keep else None
        if own is None and joints is not None:       # a subset without the hips' chains
            own = clip_headings(skeleton, *_clip_samples(library, inst.clip_index, n)[:2])
        r, q, rows = _clip_samples(library, inst.clip_index, n, joints)
        if own is None and keep:
            own = clip_headings(skeleton, r, q)
        if keep:
            headings[inst.clip_index] = own
        pr, pq, ph = place_clip(skeleton, r, q, inst.x, inst.y, inst.heading, own)
        frames = np.arange(inst.start, inst.end + 1)
        keep = (frames >= 0) & (frames < frame_count)
        root[frames[keep]], rot[frames[keep]], heading[frames[keep]] = pr[keep], pq[keep], ph[keep]
        source[frames[keep]] = rows[keep]
        filled[frames[keep]] = True
    if not filled.any():
        raise MotionGrammarError("no clip lies inside the scene's frames",
                                 where=f"plan player {pid}", hint="check frame_count")
    # hold poses across gaps (before the first clip, between clips, after the last)
    idx = np.where(filled, np.arange(frame_count), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(filled))
    idx[idx < 0] = first
    root, rot, heading, source = root[idx], rot[idx], heading[idx], source[idx]

    target = _follow_root_path(player, frame_count, root, rot, heading)
    raw_positions = pose_kinematics(skeleton, root, rot) if raw else None
    seams = [i.start for i in instances[1:] if 0 < i.start < frame_count]
    if stitch:
        raw_root, raw_rot = root.copy(), rot.copy()
        starts = [0] + [min(max(i.start, 0), frame_count) for i in instances[1:]] + [frame_count]
        for k in range(1, len(instances)):
            _stitch(root, rot, starts[k], starts[k - 1], starts[k + 1])
        if lock_feet_at_seams:
            rot = lock_feet(skeleton, root, rot / np.linalg.norm(rot, axis=-1, keepdims=True),
                            raw_root, raw_rot, starts, STITCH_FRAMES)
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    return PlayerMotion(player=pid, team=player.get("team", "offense"), root_positions=root,
                        rotations=rot, instances=instances, target_root=target,
                        raw_positions=raw_positions, source_rows=source, seams=seams,
                        joints=joints)


def player_motions(plan: dict, library, stitch: bool = True,
                   lock_feet_at_seams: bool = True, headings: dict | None = None
                   ) -> dict[str, PlayerMotion]:
    """Every player's stitched (and foot-locked) motion, keyed by player id, in plan order;
    ``headings``: the clips' hip headings when the caller keeps them (:func:`library_headings`)."""
    frame_count = int(plan["frame_count"])
    lookup = _clip_lookup(library)
    return {p["id"]: player_motion(p, library, frame_count, lookup, stitch,
                                   stitch and lock_feet_at_seams, headings=headings)
            for p in plan.get("players", [])}


def world_poses(plan: dict, library) -> dict[str, np.ndarray]:
    """Stitched full-body world joint positions (F, J, 3) per player."""
    out = {}
    for pid, m in player_motions(plan, library).items():
        out[pid] = pose_kinematics(library.skeleton, m.root_positions, m.rotations)
    return out
