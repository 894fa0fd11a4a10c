"""A scene plan on rigged characters: one NLA track per player, one strip per clip instance.

The engine evaluates the plan once (``scene.evaluate.evaluate_plan`` -> ``SceneMotion``); this
module only writes that record. Each clip instance becomes its own Action (the bulk writer
``actions.write_action``) holding that stretch of the player's stitched motion: the clip placed at
the instance's root position and heading, its root aligned to the plan's ``root_path``, and
the thesis Stitch/Warp applied across every seam. The warp is baked into the instance
actions, so consecutive strips on one track meet without a jump and Blender evaluates exactly
the engine's motion. (NLA blend in/out on a single track would fade toward the rest pose, not
toward the neighbouring strip, so strips carry blend in/out 0 and seams are smoothed by the
warp; both are set explicitly, as are blend type and extrapolation.)

Strips are named ``<terminal>|<source>:<start>-<end>`` so the action string reads in the NLA
editor; ``add_clip_strip`` makes every strip of a clip (plans here, the grammar panel's
Append) and ``strip_clip`` reads one back (terminal, clip id). Tracks made here are named
``MG <player>``; applying a plan again replaces them (and the actions they used) instead of
stacking new ones.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..motion_grammar_addon.motion.fk import pose_kinematics
from ..motion_grammar_addon.scene.evaluate import SceneMotion, evaluate_plan
from ..motion_grammar_addon.scene.poses import PlayerMotion
from . import actions as actions_mod
from . import armature as armature_mod
from . import ball as ball_mod
from . import characters
from . import retarget as retarget_mod
from .tracks import TRACK_PREFIX, clear_tracks, track_name

log = logging.getLogger(__name__)

FRAME_OFFSET = 1           # Blender frame of scene frame 0
PLAN_PROP = "mg_plan"      # JSON of the last applied plan (scene and play collection)


@dataclass
class PlayResult:
    """What ``apply_plan`` built, for callers and tests (names, not bpy references)."""

    play: str
    collection: str
    rigs: dict[str, str] = field(default_factory=dict)            # player -> rig object name
    strips: dict[str, list[str]] = field(default_factory=dict)    # player -> strip names
    ball: str | None = None
    frame_start: int = FRAME_OFFSET
    frame_end: int = FRAME_OFFSET


def play_name(plan: dict) -> str:
    diagram = plan.get("diagram") or {}
    return str(diagram.get("name") or plan.get("name") or "Play")


CLIP_ID_PROP = "mg_clip_id"   # on every clip Action: the library clip it holds


def strip_name(terminal: str, clip_id: str) -> str:
    """``dribble|s_003_1_1:170-189``: terminal, then the clip's source range."""
    parts = clip_id.split(":")
    core = ":".join(parts[:2]) if len(parts) >= 2 else clip_id
    return f"{terminal}|{core}"


def strip_clip(strip) -> tuple[str, str | None]:
    """(terminal, library clip id) of a strip made by :func:`add_clip_strip` (the clip id
    from its Action; None for a strip of some other Action)."""
    terminal = strip.name.split("|", 1)[0].strip()
    action = strip.action
    clip_id = action.get(CLIP_ID_PROP) if action is not None else None
    return terminal, (str(clip_id) if clip_id is not None else None)


def add_clip_strip(track, terminal: str, clip_id: str, frame: int, action, slot, *,
                   extrapolation: str = 'HOLD_FORWARD'):
    """A strip of clip ``clip_id`` at ``frame`` on ``track``: named by :func:`strip_name`,
    slot set, replacing what is below, no blend in/out (seams are smoothed by the engine's
    warp, an NLA blend would fade toward the rest pose). Call ``view_layer.update()`` on a
    new rig first (the slot needs its pose)."""
    name = strip_name(terminal, clip_id)
    strip = track.strips.new(name, frame, action)
    strip.action_slot = slot
    strip.name = name
    strip.blend_type = 'REPLACE'
    strip.extrapolation = extrapolation
    strip.use_auto_blend = False
    strip.blend_in = 0.0
    strip.blend_out = 0.0
    strip.use_sync_length = False
    return strip


def _reference_frame(skeleton, motion: PlayerMotion):
    positions, world = pose_kinematics(skeleton, motion.root_positions[:1],
                                         motion.rotations[:1], with_rotations=True)
    return positions[0], world[0]


def _instance_spans(motion: PlayerMotion, frame_count: int) -> list[tuple[int, int]]:
    """Scene frames each strip covers: from its clip's start to the next clip's start - 1."""
    starts = [min(max(i.start, 0), frame_count - 1) for i in motion.instances]
    spans = []
    for k, s in enumerate(starts):
        end = (starts[k + 1] - 1) if k + 1 < len(starts) else frame_count - 1
        spans.append((s, max(s, end)))
    return spans


def write_player_track(rig, skeleton, motion: PlayerMotion, play: str, frame_count: int,
                       rest=None) -> list[str]:
    """One NLA track with one strip per clip instance of ``motion``; returns the strip names."""
    rest = rest or armature_mod.rest_frames(skeleton)
    ad = rig.animation_data or rig.animation_data_create()
    clear_tracks(rig, motion.player)
    ad.action = None
    bpy.context.view_layer.update()         # rig.pose must exist before strip.action_slot
    track = ad.nla_tracks.new()
    track.name = track_name(motion.player)
    names = []
    spans = _instance_spans(motion, frame_count)
    for k, (inst, (s, e)) in enumerate(zip(motion.instances, spans)):
        action, slot = actions_mod.write_action(
            skeleton, motion.root_positions[s:e + 1], motion.rotations[s:e + 1],
            f"{motion.player}|{strip_name(inst.terminal, inst.clip_id)}", frame_start=1,
            slot_name=motion.player, frames=rest)
        action["mg_play"] = play
        action["mg_player"] = motion.player
        action[CLIP_ID_PROP] = inst.clip_id
        strip = add_clip_strip(track, inst.terminal, inst.clip_id, FRAME_OFFSET + s, action,
                               slot, extrapolation='HOLD' if k == 0 else 'HOLD_FORWARD')
        names.append(strip.name)
    return names


def apply_plan(plan: dict, library, *, scene=None, motions: dict[str, PlayerMotion] | None = None,
               with_ball: bool = True) -> PlayResult:
    """``apply_scene`` of ``plan`` evaluated on ``library`` (``motions``: players already
    evaluated by ``scene.poses.player_motions``)."""
    return apply_scene(evaluate_plan(plan, library, players=motions), library, scene=scene,
                       with_ball=with_ball)


def apply_scene(scene_motion: SceneMotion, library, *, scene=None,
                with_ball: bool = True) -> PlayResult:
    """Build or update the play of an evaluated plan: characters (the user's own rigs through
    ``retarget``), NLA tracks, ball, frame range. Writes the record only; evaluates nothing
    (``library``: the clips the record's poses come from, for retargeting)."""
    scene = scene or bpy.context.scene
    plan, motions = scene_motion.plan, scene_motion.players
    # the user's characters are loaded and mapped first: a rig that cannot be used stops
    # here, before the play changes
    prepared = retarget_mod.prepare(plan, scene) if retarget_mod.assignments(scene) else None
    own = prepared.templates if prepared else {}
    play = play_name(plan)
    frame_count = scene_motion.frame_count
    coll = characters.play_collection(play, scene)
    retarget_mod.drop_copies(coll, own)
    skeleton = scene_motion.skeleton
    rest = armature_mod.rest_frames(skeleton)
    result = PlayResult(play=play, collection=coll.name)
    wanted = set(motions)
    for obj in list(coll.all_objects):      # players no longer in the plan
        pid = obj.get(characters.PLAYER_PROP)
        if pid is not None and pid not in wanted and obj.get(characters.ROLE_PROP) != "ball":
            characters.remove_character(coll, pid)
    for index, (pid, motion) in enumerate(motions.items()):
        if pid in own:
            continue
        rig = characters.build_character(skeleton, pid, motion.team, play, index=index,
                                         reference=_reference_frame(skeleton, motion),
                                         scene=scene)
        result.rigs[pid] = rig.name
        result.strips[pid] = write_player_track(rig, skeleton, motion, play, frame_count, rest)
    ball = scene_motion.ball
    if own:
        done = retarget_mod.apply_prepared(prepared, scene_motion, coll, play,
                                           frame_start=FRAME_OFFSET)
        result.rigs.update({pid: r.rig.name for pid, r in done.results.items()})
        ball = done.ball
    if with_ball:
        result.ball = ball_mod.animate_ball(coll, ball, play).name
    fps = scene_motion.fps
    scene.render.fps = int(round(fps))
    scene.render.fps_base = round(fps) / fps if fps else 1.0
    scene.frame_start = FRAME_OFFSET
    scene.frame_end = FRAME_OFFSET + frame_count - 1
    result.frame_start, result.frame_end = scene.frame_start, scene.frame_end
    text = json.dumps(plan)
    scene[PLAN_PROP] = text
    coll[PLAN_PROP] = text
    scene.frame_set(scene.frame_start)
    return result


def stored_plan(scene=None) -> dict | None:
    """The last plan applied in ``scene`` (for Update), or None."""
    scene = scene or bpy.context.scene
    text = scene.get(PLAN_PROP)
    return json.loads(text) if text else None


# ----------------------------------------------------------------------------- bake
def bake_play(play: str, scene=None) -> dict[str, str]:
    """Evaluate every character's NLA stack frame by frame into one action per character.

    The baked action becomes the rig's active action (slot set) and the play's tracks are
    muted, not deleted, so exporters (FBX, glTF) see one clip and the NLA edit stays
    recoverable. Returns player -> baked action name.
    """
    scene = scene or bpy.context.scene
    coll = bpy.data.collections.get(f"Play: {play}")
    if coll is None:
        raise ValueError(f"no play named {play!r} in this file (collection 'Play: {play}')")
    rigs = [o for o in coll.all_objects if o.get(characters.ROLE_PROP) == "rig"]
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    data = {}
    for rig in rigs:
        if rig.animation_data is not None and rig.animation_data.action is not None \
                and rig.animation_data.action.get("mg_baked"):
            old = rig.animation_data.action
            rig.animation_data.action = None
            if old.users == 0:
                bpy.data.actions.remove(old)
        for t in (rig.animation_data.nla_tracks if rig.animation_data else []):
            t.mute = False
        nb = len(rig.pose.bones)
        data[rig.name] = (np.empty((len(frames), nb, 4)), np.empty((len(frames), nb, 3)))
    current = scene.frame_current
    qbuf = None
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        for rig in rigs:
            bones = rig.pose.bones
            q, l = data[rig.name]
            qbuf = np.empty(len(bones) * 4)
            lbuf = np.empty(len(bones) * 3)
            bones.foreach_get("rotation_quaternion", qbuf)
            bones.foreach_get("location", lbuf)
            q[i] = qbuf.reshape(-1, 4)
            l[i] = lbuf.reshape(-1, 3)
    out = {}
    for rig in rigs:
        q, l = data[rig.name]
        names = [b.name for b in rig.pose.bones]
        keyed = np.abs(l).max(axis=(0, 2)) > 1e-9
        pid = rig.get(characters.PLAYER_PROP, rig.name)
        action = bpy.data.actions.new(f"{pid} baked")
        slot = action.slots.new(id_type='OBJECT', name=pid)
        actions_mod.write_channel_keys(action, slot, names, frames.astype(np.float64), q, l,
                                       keyed)
        action["mg_baked"] = True
        action["mg_play"] = play
        ad = rig.animation_data or rig.animation_data_create()
        for t in ad.nla_tracks:
            if t.name.startswith(TRACK_PREFIX):
                t.mute = True
        ad.action = action
        ad.action_slot = slot
        out[pid] = action.name
    scene.frame_set(current)
    return out


# ----------------------------------------------------------------------------- seam checks
def evaluated_joint_positions(scene, rigs: dict[str, str], joint_names: list[str],
                              frames) -> dict[str, np.ndarray]:
    """World positions ``(len(frames), J, 3)`` of the named pose bones' heads of each rig
    (player -> rig object name), as Blender's depsgraph evaluates the NLA at ``frames``."""
    frames = [int(f) for f in frames]
    out = {pid: np.empty((len(frames), len(joint_names), 3)) for pid in rigs}
    order = {}
    for pid, name in rigs.items():
        bones = bpy.data.objects[name].pose.bones
        index = {b.name: k for k, b in enumerate(bones)}
        order[pid] = (len(bones), np.array([index[n] for n in joint_names]))
    current = scene.frame_current
    for i, f in enumerate(frames):
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        for pid, name in rigs.items():
            ev = bpy.data.objects[name].evaluated_get(dg)
            n, pick = order[pid]
            heads = np.empty(n * 3)
            ev.pose.bones.foreach_get("head", heads)
            world = np.array(ev.matrix_world)
            out[pid][i] = heads.reshape(n, 3)[pick] @ world[:3, :3].T + world[:3, 3]
    scene.frame_set(current)
    return out
