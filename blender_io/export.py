"""Bake and export a play: glTF (``.glb``) and FBX of the whole play or one file per player.

Each player's rig carries one action (the retargeted characters already do; the add-on's own
mannequins get theirs from ``nla.bake_play``), named ``<play>|<player>`` or ``<player>
baked``, so every exported animation has a unique name.

* glTF: the rigs' actions (``ACTIONS`` mode): one animation per player, named after its
  action; all players in one file animate together when a player engine plays them all.
* FBX: Blender's exporter writes either one take of the whole scene or one take per NLA
  strip (``bake_anim_use_nla_strips``; its "all actions" mode would give every rig every
  action of matching bone names, N x N takes for copies of one rig). So each rig's action is
  put on a temporary NLA strip named after the action: the file holds **one take per
  player, named ``<play>|<player>``**, in which that player moves and the others stand in
  their rest pose; takes start at time 0 (Blender's FBX importer puts them back at frame 1
  with its default animation offset). The strips are removed again after the export.
Rigify rigs export their deform bones only.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path

import bpy

from . import characters

log = logging.getLogger(__name__)

FORMATS = {"glb": ".glb", "fbx": ".fbx"}


def play_objects(play: str) -> dict[str, list]:
    """player -> [rig, its meshes] of a play collection."""
    coll = bpy.data.collections.get(f"Play: {play}")
    if coll is None:
        raise ValueError(f"no play named {play!r} in this file (collection 'Play: {play}')")
    out: dict[str, list] = {}
    for obj in coll.all_objects:
        pid = obj.get(characters.PLAYER_PROP)
        if pid is None or obj.get(characters.ROLE_PROP) not in ("rig", "body"):
            continue
        out.setdefault(pid, [])
        if obj.get(characters.ROLE_PROP) == "rig":
            out[pid].insert(0, obj)
        else:
            out[pid].append(obj)
    return out


def ensure_actions(play: str, scene) -> None:
    """Give every rig of the play one active action (bake the NLA of mannequins)."""
    from . import nla
    need = [objs[0] for objs in play_objects(play).values()
            if objs and (objs[0].animation_data is None or objs[0].animation_data.action is None)
            and any(t.strips for t in (objs[0].animation_data.nla_tracks
                                       if objs[0].animation_data else []))]
    if need:
        nla.bake_play(play, scene)


def _select(objs) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.hide_set(False)
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0]


def _deform_only(objs) -> bool:
    return any(o.type == 'ARMATURE' and any(b.name.startswith("DEF-") for b in o.data.bones)
               for o in objs)


TAKE_TRACK = "MG export take"


@contextmanager
def _takes_as_strips(rigs):
    """For the FBX exporter's per-strip takes: each rig's active action on one temporary
    NLA strip named after the action, the rig's other tracks muted; all undone after."""
    saved = []
    for rig in rigs:
        ad = rig.animation_data
        if ad is None or ad.action is None:
            continue
        mutes = [(t, t.mute) for t in ad.nla_tracks]
        for t, _ in mutes:
            t.mute = True
        action, slot = ad.action, ad.action_slot
        track = ad.nla_tracks.new()
        track.name = TAKE_TRACK
        start = int(round(action.frame_range[0]))
        strip = track.strips.new(action.name, start, action)
        strip.name = action.name
        if slot is not None:
            strip.action_slot = slot
        saved.append((rig, ad, action, slot, track, mutes))
    try:
        yield
    finally:
        for rig, ad, action, slot, track, mutes in saved:
            ad.nla_tracks.remove(track)
            for t, mute in mutes:
                t.mute = mute
            ad.action = action
            if slot is not None:
                ad.action_slot = slot


def write(path: Path, fmt: str, objs: list, scene) -> Path:
    """Export ``objs`` (rigs with their meshes) to ``path`` in ``fmt`` ("glb" or "fbx")."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _select(objs)
    deform = _deform_only(objs)
    if fmt == "glb":
        bpy.ops.export_scene.gltf(
            filepath=str(path), export_format='GLB', use_selection=True,
            export_animations=True, export_animation_mode='ACTIONS', export_def_bones=deform,
            export_frame_range=True, export_force_sampling=True, export_anim_single_armature=False,
            export_reset_pose_bones=True, export_apply=False)
    elif fmt == "fbx":
        with _takes_as_strips([o for o in objs if o.type == 'ARMATURE']):
            bpy.ops.export_scene.fbx(
                filepath=str(path), use_selection=True, object_types={'ARMATURE', 'MESH'},
                bake_anim=True, bake_anim_use_all_actions=False, bake_anim_use_nla_strips=True,
                bake_anim_force_startend_keying=True, bake_anim_simplify_factor=0.0,
                add_leaf_bones=False, use_armature_deform_only=deform)
    else:
        raise ValueError(f"unknown export format {fmt!r} (use glb or fbx)")
    log.info("exported %s (%d objects)", path, len(objs))
    return path


def export_play(play: str, path: Path, fmt: str, scene=None, *,
                per_player: bool = False) -> list[Path]:
    """Export the play's characters: one file (``path``) or one per player
    (``<stem>_<player><suffix>``); returns the files written."""
    scene = scene or bpy.context.scene
    ensure_actions(play, scene)
    groups = play_objects(play)
    path = Path(path)
    if not per_player:
        return [write(path, fmt, [o for objs in groups.values() for o in objs], scene)]
    return [write(path.with_name(f"{path.stem}_{pid}{path.suffix}"), fmt, objs, scene)
            for pid, objs in groups.items()]
