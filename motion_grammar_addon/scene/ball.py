"""Where the ball is at every scene frame: held, dribbled, passed, shot, loose.

The holder carries it in the hand the library clip's ``ball_hand`` names (from the capture's
``ballAnnotation`` labels; both hands when it is None). During dribble clips it bounces
between that hand and the floor, touching the hand at the hand's highest points and back in
the hand where the dribble ends. A pass flies ballistically from the passer's hand at the
release to the receiver's hand at the catch of the same pass element, in exactly the frames
between them (so its speed is the plan's: ``synthesis.check`` holds it to the tolerance band;
a handoff moves hand to hand over those frames). A shot flies to the rim and on from there
under gravity with rim, net, backboard and floor contacts (:func:`loose_ball`): it drops
through the net, bounces and rolls; a player who releases the ball later picks it up first.
Pure numpy: the plan writer, the Blender ball object and the tests read the same path; a plan
it cannot follow (a player without clips, a holder not in the plan) raises: it is a bug.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..errors import MotionGrammarError
from ..motion.rotations import quat_to_matrix
from ..motion.skeleton import find_joint
from ..tactics import court
from .poses import PlayerMotion, player_motion

log = logging.getLogger(__name__)

BALL_RADIUS = court.BALL_RADIUS
RIM = np.array(court.RIM_POSITION, dtype=np.float64)
GRAVITY = 9.81


def _hands(skeleton) -> dict[str, tuple[int, np.ndarray]]:
    """hand name -> (hand joint, offset from the hand joint to the palm centre in its frame)."""
    out = {}
    for side in ("left", "right"):
        j = find_joint(skeleton, f"{side.title()}Hand", f"{side}_hand", f"{side}hand")
        if j is None:
            raise ValueError(f"skeleton has no {side} hand joint")
        tip = skeleton.end_sites.get(j) if getattr(skeleton, "end_sites", None) else None
        palm = 0.5 * np.asarray(tip, dtype=np.float64) if tip is not None else np.zeros(3)
        out[side] = (j, palm)
    return out


def hand_chain(skeleton) -> list[int]:
    """The root, both hands and every joint between (parents before children): all a held
    ball reads of a pose."""
    needed: set[int] = set()
    for j, _ in _hands(skeleton).values():
        while j >= 0 and j not in needed:
            needed.add(j)
            j = int(skeleton.parents[j])
    return sorted(needed | {0})


def _palm_positions(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
                    joints: list[int] | None = None) -> dict[str, np.ndarray]:
    """World palm centres (F, 3) of both hands (hand joint plus half the hand bone) and root.
    ``rotations`` holds every joint, or only ``joints`` (:func:`hand_chain`, in that order).
    Forward kinematics walks the hands' chains with rotation matrices."""
    chain = hand_chain(skeleton)
    column = {j: k for k, j in enumerate(joints)} if joints is not None else None
    local = quat_to_matrix(rotations[:, [column[j] for j in chain]] if column is not None
                           else rotations[:, chain])
    where = {j: k for k, j in enumerate(chain)}
    world: list[np.ndarray] = [local[:, 0]]
    pos: list[np.ndarray] = [np.asarray(root_positions, dtype=np.float64)]
    for k, j in enumerate(chain[1:], start=1):
        p = where[int(skeleton.parents[j])]
        pos.append(pos[p] + world[p] @ skeleton.offsets[j])
        world.append(world[p] @ local[:, k])
    out = {side: pos[where[j]] + world[where[j]] @ palm
           for side, (j, palm) in _hands(skeleton).items()}
    out["root"] = pos[0]
    return out


def _active_instance(motion: PlayerMotion, frame_count: int) -> np.ndarray:
    """Index into ``motion.instances`` of the clip playing at each frame (held across gaps)."""
    active = np.zeros(frame_count, dtype=int)
    for k, inst in enumerate(motion.instances):   # instances are sorted by start frame
        active[max(inst.start, 0):] = k
    return active


def _frame_hands(library, motion: PlayerMotion) -> list[str | None]:
    """Ball hand per scene frame: the capture's per-frame label, else the clip's majority."""
    from ..library.clips import BALL_HAND_NAMES
    active = _active_instance(motion, len(motion.source_rows))
    clip_hand = [library.clips[i.clip_index].ball_hand for i in motion.instances]
    per_frame = getattr(library, "ball_hands", None)
    out = []
    for f, row in enumerate(motion.source_rows):
        hand = BALL_HAND_NAMES.get(int(per_frame[row])) if per_frame is not None else None
        out.append(hand or clip_hand[active[f]])
    return out


def _right_share(hands: list[str | None]) -> np.ndarray:
    """1 for the right hand, 0 for the left, 0.5 for both (unlabelled) per frame."""
    return np.array([{"right": 1.0, "left": 0.0}.get(h, 0.5) for h in hands])


def _in_hands(palms: dict[str, np.ndarray], share: np.ndarray) -> np.ndarray:
    """Ball centre (F, 3) held with the right-hand ``share`` per frame: in the palm of one
    hand (pushed out from the body and down by part of its radius), between both palms at
    share 0.5, blended in between."""
    side = {}
    for name in ("left", "right"):
        p = palms[name].copy()
        outward = p[:, :2] - palms["root"][:, :2]
        n = np.linalg.norm(outward, axis=1, keepdims=True)
        p[:, :2] += np.where(n > 1e-6, outward / np.maximum(n, 1e-6), 0.0) * 0.6 * BALL_RADIUS
        p[:, 2] -= 0.6 * BALL_RADIUS
        side[name] = p
    both = 0.5 * (palms["left"] + palms["right"])
    one = np.where(share[:, None] >= 0.5, side["right"], side["left"])
    grip = 2.0 * np.abs(share - 0.5)[:, None]
    return grip * one + (1 - grip) * both


def hold_path(library, motion: PlayerMotion, frame_count: int,
              frames: np.ndarray | None = None) -> np.ndarray:
    """Ball centre if this player held it all scene long (dribbling during dribble clips);
    with ``frames``, at those frames only (the same values; hands are posed at those frames
    alone unless one of them dribbles). What frame f holds depends on the clips around f
    only (the Stitch window, the hand ease): :func:`held_ball` evaluates it on a few clips."""
    active = _active_instance(motion, frame_count)
    hands = _frame_hands(library, motion)
    terminals = [i.terminal for i in motion.instances]
    is_dribble = np.array([terminals[active[f]] == "dribble" for f in range(frame_count)])
    # the ball in the labelled hand (both hands between them when unlabelled); the hand
    # share is eased over HAND_SWITCH_FRAMES so a change of hand moves the ball across
    # instead of teleporting it
    share = _ease(_right_share(hands[:frame_count]), HAND_SWITCH_FRAMES)
    joints = motion.joints
    if frames is not None and not is_dribble[frames].any():
        palms = _palm_positions(library.skeleton, motion.root_positions[frames],
                                motion.rotations[frames], joints)
        return _in_hands(palms, share[frames])
    palms = _palm_positions(library.skeleton, motion.root_positions[:frame_count],
                            motion.rotations[:frame_count], joints)
    out = _in_hands(palms, share)
    # dribbles: bounce between hand and floor over each run of dribble frames
    f = 0
    while f < frame_count:
        if not is_dribble[f]:
            f += 1
            continue
        g = f
        while g + 1 < frame_count and is_dribble[g + 1]:
            g += 1
        run = [h for h in hands[f:g + 1] if h in ("left", "right")]
        hand = max(set(run), key=run.count) if run else "right"
        _bounce(out, palms[hand], f, g)
        f = g + 1
    return out if frames is None else out[frames]


HAND_SWITCH_FRAMES = 9   # frames over which the ball goes from one hand to the other


def held_ball(library, player: dict, frame_count: int, frames,
              lookup: dict[str, int] | None = None, headings: dict | None = None
              ) -> np.ndarray:
    """``(len(frames), 3)``: the ball in the hands of the plan entry ``player`` (clips and
    root path, as plan@1 writes them) at ``frames``, exactly as :func:`ball_path` holds it
    there (the same stitched motion, hand ease and floor clamp). Given only the clips
    around those frames (shifted to start at 0), it is the same number: the sampler times
    a pass with the ball points the finished plan will show (``synthesis.plan``)."""
    motion = player_motion(player, library, frame_count, lookup, lock_feet_at_seams=False,
                           headings=headings, raw=False,
                           joints=hand_chain(library.skeleton))
    out = hold_path(library, motion, frame_count, np.asarray(frames, dtype=np.int64))
    out[:, 2] = np.maximum(out[:, 2], BALL_RADIUS)
    return out


def _ease(values: np.ndarray, width: int) -> np.ndarray:
    """A moving average of ``width`` frames (ends held): steps become ramps."""
    if len(values) < 2 or width < 2:
        return values
    pad = width // 2
    padded = np.concatenate([np.full(pad, values[0]), values, np.full(pad, values[-1])])
    return np.convolve(padded, np.ones(width) / width, mode="valid")[:len(values)]


def _bounce(out: np.ndarray, palm: np.ndarray, first: int, last: int) -> None:
    """Dribble in place: the ball meets the hand at its local height maxima, the floor between."""
    z = palm[first:last + 1, 2]
    contacts = [0]
    for t in range(1, len(z) - 1):
        if z[t] >= z[t - 1] and z[t] > z[t + 1] and t - contacts[-1] >= 8:
            contacts.append(t)
    if len(z) - 1 - contacts[-1] >= 8 or len(contacts) == 1:
        contacts.append(len(z) - 1)
    else:
        contacts[-1] = len(z) - 1
    held = out[first:last + 1].copy()
    for c0, c1 in zip(contacts[:-1], contacts[1:]):
        u = (np.arange(c0, c1 + 1) - c0) / max(c1 - c0, 1)
        top = held[c0] * (1 - u[:, None]) + held[c1] * u[:, None]
        seg = top.copy()
        seg[:, 2] = BALL_RADIUS + (top[:, 2] - BALL_RADIUS) * np.abs(np.cos(np.pi * u))
        out[first + c0:first + c1 + 1] = seg


def _flight(p0: np.ndarray, p1: np.ndarray, frames: int, fps: float) -> np.ndarray:
    """Ballistic flight (gravity only) of ``frames`` + 1 samples from p0 to p1."""
    t = (np.arange(frames + 1) / fps)[:, None]
    total = frames / fps
    v0 = (p1 - p0) / total + np.array([0.0, 0.0, 0.5 * GRAVITY * total])
    return p0 + v0 * t + np.array([0.0, 0.0, -0.5 * GRAVITY]) * t ** 2


# contacts of the loose ball (coefficients of restitution of a basketball)
RIM_TUBE = court.RIM_TUBE_RADIUS
RIM_RESTITUTION = 0.5
BOARD_RESTITUTION = 0.6
FLOOR_RESTITUTION = 0.75
NET_BOTTOM = RIM[2] - 0.45
NET_DRAG = 10.0          # 1/s on the horizontal speed inside the net
NET_EXIT_SPEED = 3.0     # m/s: the net lets the ball drop no faster than this
ROLL_DRAG = 0.5          # 1/s rolling resistance on the floor
SUBSTEPS = 8


def _contacts(p: np.ndarray, v: np.ndarray, dt: float) -> None:
    """Rim, net, backboard and floor contacts of the ball at ``p`` moving at ``v`` (in place)."""
    rel = p - RIM
    r_xy = math.hypot(rel[0], rel[1])
    # rim: the nearest point of the ring (radius RIM_INNER_RADIUS + tube) to the ball centre
    ring_r = court.RIM_INNER_RADIUS + RIM_TUBE
    radial = rel[:2] / r_xy if r_xy > 1e-9 else np.array([0.0, 1.0])
    q = RIM + np.array([radial[0] * ring_r, radial[1] * ring_r, 0.0])
    gap = p - q
    dist = float(np.linalg.norm(gap))
    if dist < BALL_RADIUS + RIM_TUBE and dist > 1e-9:
        n = gap / dist
        p += n * (BALL_RADIUS + RIM_TUBE - dist)
        vn = float(v @ n)
        if vn < 0:
            v -= (1 + RIM_RESTITUTION) * vn * n
    # net: inside the ring below the rim the ball is slowed and straightened
    if r_xy < court.RIM_INNER_RADIUS and NET_BOTTOM < p[2] < RIM[2]:
        v[:2] *= math.exp(-NET_DRAG * dt)
        v[2] = max(v[2], -NET_EXIT_SPEED)
    # backboard: the front face plane, within its rectangle
    half = 0.5 * court.BACKBOARD_WIDTH
    if (abs(p[0]) <= half + BALL_RADIUS
            and court.BACKBOARD_BOTTOM_Z - BALL_RADIUS <= p[2]
            <= court.BACKBOARD_BOTTOM_Z + court.BACKBOARD_HEIGHT + BALL_RADIUS
            and court.BACKBOARD_Y - court.BACKBOARD_THICKNESS < p[1] - BALL_RADIUS
            < court.BACKBOARD_Y):
        p[1] = court.BACKBOARD_Y + BALL_RADIUS
        if v[1] < 0:
            v[1] = -BOARD_RESTITUTION * v[1]
    # floor
    if p[2] < BALL_RADIUS:
        p[2] = BALL_RADIUS
        if v[2] < 0:
            v[2] = -FLOOR_RESTITUTION * v[2]
            v[:2] *= 0.9                       # friction at the bounce
        if v[2] < 0.3:                         # too slow to bounce: it rolls
            v[2] = 0.0
    if p[2] <= BALL_RADIUS + 1e-6 and v[2] == 0.0:
        v[:2] *= math.exp(-ROLL_DRAG * dt)


def loose_ball(p0: np.ndarray, v0: np.ndarray, frames: int, fps: float) -> np.ndarray:
    """(frames, 3) positions of a free ball after ``p0`` at ``v0``, one per scene frame:
    gravity with rim, net, backboard and floor contacts, bouncing then rolling."""
    out = np.empty((frames, 3))
    p, v = p0.astype(np.float64).copy(), v0.astype(np.float64).copy()
    dt = 1.0 / (fps * SUBSTEPS)
    for k in range(frames):
        for _ in range(SUBSTEPS):
            v[2] -= GRAVITY * dt
            p += v * dt
            _contacts(p, v, dt)
        out[k] = p
    return out


def shot_flight_frames(p0: np.ndarray, fps: float) -> int:
    """Frames a shot takes from the release to the rim: a 45-degree-ish arc, longer from afar."""
    dist = float(np.hypot(*(RIM[:2] - p0[:2])))
    return max(8, int(round(fps * (0.8 + 0.05 * dist))))


def shot_path(p0: np.ndarray, frames: int, fps: float) -> np.ndarray:
    """(frames, 3): the shot from p0 (release, frame 0) to the rim centre, through the net
    and on as a loose ball."""
    n = shot_flight_frames(p0, fps)
    arc = _flight(p0, RIM, n, fps)
    total = n / fps
    v0 = (RIM - p0) / total + np.array([0.0, 0.0, 0.5 * GRAVITY * total])
    v_rim = v0 + np.array([0.0, 0.0, -GRAVITY * total])
    out = np.empty((frames, 3))
    m = min(frames, n + 1)
    out[:m] = arc[:m]
    if frames > m:
        out[m:] = loose_ball(RIM, v_rim, frames - m, fps)
    return out


PICKUP_FRAMES = 10       # frames over which a player takes a loose ball into the hand
PICKUP_SPEED = 0.4       # m per frame, at most, while it does
MIN_FLIGHT = 3           # frames: what a catch the plan puts too early is moved to
UNCAUGHT_PASS_SPEED = 8.0   # m/s: a pass whose catch the plan lacks


def _blend_into(out: np.ndarray, target: np.ndarray, first: int, frames: int) -> None:
    """Frames ``first..first+frames`` go smoothly from ``out`` (the loose ball) to ``target``
    (the hand); ``target`` from there on."""
    n = min(frames, len(out) - first)
    if n <= 0:
        return
    u = (np.arange(1, n + 1) / frames)[:, None]
    w = 0.5 - 0.5 * np.cos(np.pi * u)
    out[first:first + n] = out[first:first + n] * (1 - w) + target[first:first + n] * w
    out[first + n:] = target[first + n:]


def _first_holder(plan: dict, events: list[dict]) -> str | None:
    if plan.get("ball_holder"):
        return plan["ball_holder"]
    for e in events:
        if e.get("type") in ("release", "shot"):
            return e.get("from", e.get("player"))
        if e.get("type") == "catch":
            return e.get("from")
    return None


def _catch_of(release: dict, events: list[dict]) -> dict | None:
    for e in events:
        if (e.get("type") == "catch" and e.get("element") == release.get("element")
                and e.get("to", e.get("player")) == release.get("to")):
            return e
    return None


def _catch_frame(release: dict, events: list[dict], held, p0: np.ndarray, fps: float,
                 frame_count: int) -> tuple[str, int]:
    """(receiver, frame the ball reaches its hands) of a pass released at ``p0``: the plan's
    catch, or for an infeasible sample (which the plan check reports) one the ball can
    still fly to: no catch at all, a plain pass speed; a catch too early, MIN_FLIGHT."""
    fr = int(release["frame"])
    thrower = release.get("from", release.get("player"))
    catch = _catch_of(release, events)
    receiver = release.get("to") if catch is None else catch.get("to", catch.get("player"))
    if catch is None:
        dist = float(np.linalg.norm(held(receiver)[fr, :2] - p0[:2]))
        fc = fr + max(MIN_FLIGHT, int(round(fps * dist / UNCAUGHT_PASS_SPEED)))
        log.warning("pass %s->%s at frame %d has no catch in the plan", thrower, receiver, fr)
    else:
        fc = int(catch["frame"])
    if fc < fr + MIN_FLIGHT:
        log.info("pass %s->%s: catch %d before release %d + %d", thrower, receiver, fc, fr,
                 MIN_FLIGHT)
        fc = fr + MIN_FLIGHT
    return receiver, min(fc, frame_count - 1)


def ball_path(plan: dict, library, motions: dict[str, PlayerMotion] | None = None,
              headings: dict | None = None) -> np.ndarray:
    """Ball centre (F, 3) for every scene frame of ``plan`` (court frame, metres). Without
    ``motions`` only the ball holders are evaluated, their hands only; ``headings``: the
    clips' hip headings when the caller keeps them (``poses.library_headings``)."""
    frame_count = int(plan["frame_count"])
    fps = float(plan.get("fps", library.fps))
    events = sorted(plan.get("events", []), key=lambda e: int(e.get("frame", 0)))
    holds: dict[str, np.ndarray] = {}
    entries = {p["id"]: p for p in plan.get("players", [])}
    lookup = {c.clip_id: i for i, c in enumerate(library.clips)} if motions is None else None

    def held(pid: str) -> np.ndarray:
        if pid not in holds:
            if motions is not None and pid in motions:
                motion = motions[pid]
            elif pid in entries:
                # only the ball's holders are needed, and their hands only: the foot lock
                # (hips, knees, ankles) leaves them alone
                motion = player_motion(entries[pid], library, frame_count, lookup,
                                       lock_feet_at_seams=False, raw=False, headings=headings)
            else:
                raise MotionGrammarError(f"the ball is with {pid!r}, who is not in the plan",
                                         where="plan events", hint="re-run synthesis")
            holds[pid] = hold_path(library, motion, frame_count)
        return holds[pid]

    holder = _first_holder(plan, events)
    if holder is None:     # nobody ever has the ball: it lies still at the free-throw line
        return np.tile([0.0, court.FREE_THROW_LINE_Y, BALL_RADIUS], (frame_count, 1))
    out = np.empty((frame_count, 3))
    t = 0                  # the holder has it from frame t (None: loose from t on)
    for e in events:
        if e.get("type") not in ("release", "shot"):
            continue
        fr = int(e["frame"])
        if not t <= fr < frame_count:
            log.info("ball: %s at frame %d outside %d..%d ignored", e["type"], fr, t,
                     frame_count - 1)
            continue
        thrower = e.get("from", e.get("player"))
        if holder is not None:
            out[t:fr + 1] = held(holder)[t:fr + 1]
        if holder != thrower:
            # a loose ball (after a shot) is picked up by the next thrower; a thrower who
            # never got the ball (an infeasible sample's events out of order, which the
            # plan check reports) takes it the same way, so the path stays continuous
            if holder is not None:
                log.info("ball: %s throws at frame %d while %s has it", thrower, fr, holder)
            probe = max(t, fr - PICKUP_FRAMES)
            gap = float(np.linalg.norm(held(thrower)[probe] - out[probe]))
            frames = max(PICKUP_FRAMES, int(math.ceil(gap / PICKUP_SPEED)))
            _blend_into(out, held(thrower), max(t, fr - frames), frames)
            holder = thrower
        p0 = out[fr].copy()
        if e["type"] == "shot":
            out[fr:] = shot_path(p0, frame_count - fr, fps)
            holder, t = None, fr + 1
            continue
        receiver, fc = _catch_frame(e, events, held, p0, fps, frame_count)
        if fc > fr:
            out[fr:fc + 1] = _flight(p0, held(receiver)[fc], fc - fr, fps)
        holder, t = receiver, fc + 1
        if t >= frame_count:
            break
    if holder is not None and t < frame_count:
        out[t:] = held(holder)[t:]
    out[:, 2] = np.maximum(out[:, 2], BALL_RADIUS)
    return out
