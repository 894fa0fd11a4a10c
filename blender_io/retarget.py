"""The user's own characters on a play: load a rig, copy it per player, key the retarget.

A *character source* is an armature in the scene or a ``.blend``, ``.fbx``, ``.glb``/``.gltf``
file (optionally naming the armature object). Sources are loaded once into the hidden
collection ``MG Characters`` (the templates); every player they are assigned to gets a copy of
the template (armature data and child meshes) named ``<player> <template>``, tagged like
the add-on's own mannequins, with one action ``<play>|<player>`` holding the retargeted
scene motion (``motion_grammar_addon.retarget``), written through slots, layers, strips
and channelbags (Blender 4.5 and 5.0). A rig that cannot be mapped is refused before anything
in the scene changes (an imported file is removed again).

Assignments live in ``scene["mg_characters"]`` (JSON: key -> {"file", "object", "map"};
keys are player ids, ``offense``/``defense`` or ``*`` for every player), so re-synthesis and
Update put the same characters on the new plan.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

from ..motion_grammar_addon.retarget import (RetargetError, RetargetOptions, TargetRig,
                                             load_map, map_bones, require)

__all__ = ["CharacterSource", "assignments", "set_assignments", "assign", "resolve",
           "load_template", "target_rig", "solve_rig", "prepare", "make_player",
           "drop_copies", "write_player_action", "apply_prepared", "keep_strips",
           "set_keep_strips", "assign_from_specs", "load_map", "map_bones", "require",
           "RetargetError"]
from ..motion_grammar_addon.retarget.play import PlayRetarget, retarget_play, scene_poses
from ..motion_grammar_addon.retarget.rigify import deform_rig, is_generated_rigify
from ..motion_grammar_addon.retarget.sources import parse_rig, parse_source
from . import characters
from .actions import write_channel_keys
from .rigify import Channels, drive_fk, repoint_rig
from .tracks import clear_tracks, track_name

log = logging.getLogger(__name__)

ASSIGN_PROP = "mg_characters"
SOURCE_PROP = "mg_character_source"     # on a player copy: the template object's name
RIGIFY_FK_PROP = "mg_rigify_fk"          # on a player copy: its Rigify FK controls are keyed
STRIPS_PROP = "mg_characters_nla"        # on the scene: keys as one NLA strip, not the action
TEMPLATES = "MG Characters"


@dataclass(frozen=True)
class CharacterSource:
    """Where a character comes from: ``file`` (None = the open scene) and ``object``."""

    file: str | None = None
    object: str | None = None
    map: str | None = None             # JSON bone map path
    controls: bool = True              # a generated Rigify rig: key its FK controls (False:
                                       # its deform bones, constraints muted)

    def label(self) -> str:
        if self.file:
            return f"{self.file}:{self.object}" if self.object else self.file
        return self.object or "?"

    def to_dict(self) -> dict:
        out = {k: v for k, v in (("file", self.file), ("object", self.object),
                                 ("map", self.map)) if v}
        if not self.controls:
            out["controls"] = False
        return out

    @classmethod
    def parse(cls, text: str, map_path: str | None = None) -> "CharacterSource":
        """``FILE[:OBJECT]`` or the name of an armature in the scene."""
        file, obj = parse_source(text)
        return cls(file=file, object=obj, map=map_path)


# ----------------------------------------------------------------------------- assignments
def assignments(scene) -> dict[str, CharacterSource]:
    """The scene's character assignments (key -> source)."""
    text = scene.get(ASSIGN_PROP)
    if not text:
        return {}
    return {k: CharacterSource(**v) for k, v in json.loads(text).items()}


def set_assignments(scene, table: dict[str, CharacterSource]) -> None:
    scene[ASSIGN_PROP] = json.dumps({k: v.to_dict() for k, v in table.items()})


def assign(scene, key: str, source: CharacterSource | None) -> None:
    """Give ``key`` (player id, ``offense``/``defense`` or ``*``) a character (None clears)."""
    table = assignments(scene)
    if source is None:
        table.pop(key, None)
    else:
        table[key] = source
    set_assignments(scene, table)


def keep_strips(scene) -> bool:
    """Whether the characters' keys go on an NLA strip (default: the active action)."""
    return bool(scene.get(STRIPS_PROP, False))


def set_keep_strips(scene, keep: bool) -> None:
    scene[STRIPS_PROP] = bool(keep)


def resolve(plan: dict, table: dict[str, CharacterSource]) -> dict[str, CharacterSource]:
    """player -> source: a player's own entry, else its team's, else ``*``."""
    out = {}
    for p in plan.get("players", []):
        src = table.get(p["id"]) or table.get(p.get("team", "")) or table.get("*")
        if src is not None:
            out[p["id"]] = src
    unknown = sorted(set(table) - {p["id"] for p in plan.get("players", [])}
                     - {"offense", "defense", "*"})
    if unknown:
        raise RetargetError(f"characters assigned to players not in the play: {', '.join(unknown)}",
                            where="--rig", hint="players are " + ", ".join(
                                p["id"] for p in plan.get("players", [])))
    return out


# ----------------------------------------------------------------------------- templates
def _templates(scene):
    """The hidden collection holding the loaded character files' rigs."""
    coll = characters.scene_collection(TEMPLATES, scene)
    coll.hide_render = True
    coll.hide_viewport = True
    return coll


def _armatures(objs) -> list:
    return [o for o in objs if o.type == 'ARMATURE']


def _import(path: Path, scene) -> list:
    """Objects a file brings in (already linked to the scene)."""
    before = set(bpy.data.objects)
    suffix = path.suffix.lower()
    if suffix == ".blend":
        with bpy.data.libraries.load(str(path), link=False) as (src, dst):
            dst.objects = list(src.objects)
        new = [o for o in dst.objects if o is not None]
        for o in new:
            scene.collection.objects.link(o)
    elif suffix == ".fbx":
        bpy.ops.import_scene.fbx(filepath=str(path))
    elif suffix in (".glb", ".gltf"):
        bpy.ops.import_scene.gltf(filepath=str(path))
    else:
        raise RetargetError(f"cannot read characters from {path.suffix} files", where=str(path),
                            hint="use a .blend, .fbx, .glb or .gltf file")
    return [o for o in bpy.data.objects if o not in before]


def _remove(objs) -> None:
    for o in objs:
        if o.name in bpy.data.objects:
            bpy.data.objects.remove(o, do_unlink=True)


def load_template(source: CharacterSource, scene) -> bpy.types.Object:
    """The armature a source names, loaded into ``MG Characters`` once (found again later)."""
    if source.file is None:
        obj = bpy.data.objects.get(source.object or "")
        if obj is None or obj.type != 'ARMATURE':
            names = ", ".join(o.name for o in _armatures(scene.objects)) or "none"
            raise RetargetError(f"no armature named {source.object!r} in the scene",
                                where=f"character {source.label()}",
                                hint=f"armatures in the scene: {names}")
        return obj
    path = Path(bpy.path.abspath(source.file)).resolve()
    loaded = [o for o in bpy.data.objects if o.type == 'ARMATURE'
              and o.get("mg_template_file") == str(path)
              and (source.object is None or o.get("mg_template_object") == source.object)]
    if len(loaded) == 1:
        return loaded[0]
    if not path.is_file():
        raise RetargetError(f"character file {path} does not exist", where=f"--rig {source.label()}",
                            hint="give the path of a .blend, .fbx or .glb file with an armature")
    new = _import(path, scene)
    arms = _armatures(new)
    pick = [o for o in arms if source.object is None or o.name == source.object
            or o.name.split(".")[0] == source.object]
    if source.object is not None and len(pick) > 1:
        pick = [o for o in pick if o.name == source.object] or pick[:1]
    if len(pick) != 1:
        names = ", ".join(o.name for o in arms) or "none"
        _remove(new)
        if source.object is None and len(arms) > 1:
            raise RetargetError(f"{path.name} has several armatures ({names})",
                                where=f"--rig {source.label()}",
                                hint=f"name one: {source.file}:<object>")
        raise RetargetError(
            f"{path.name} has no armature named {source.object!r}" if source.object else
            f"{path.name} has no armature", where=f"--rig {source.label()}",
            hint=f"armatures in the file: {names}")
    template = pick[0]
    keep = {template} | set(template.children_recursive)
    _remove([o for o in new if o not in keep])
    coll = _templates(scene)
    for o in keep:
        for c in list(o.users_collection):
            c.objects.unlink(o)
        coll.objects.link(o)
        _clear_motion(o)          # the file's own animation goes; its rig drivers stay
    template["mg_template_file"] = str(path)
    template["mg_template_object"] = template.name
    return template


# ----------------------------------------------------------------------------- rig records
def _bone_order(arm) -> list:
    """Bones parents first (depth, then file order)."""
    def depth(b):
        d = 0
        while b.parent is not None:
            b, d = b.parent, d + 1
        return d
    bones = list(arm.bones)
    return sorted(bones, key=lambda b: (depth(b), bones.index(b)))


def target_rig(obj, matrix_world=None) -> TargetRig:
    """The engine's record of an armature object (rest in armature space, world matrix)."""
    bones = _bone_order(obj.data)
    index = {b.name: i for i, b in enumerate(bones)}
    return TargetRig(
        name=obj.name, bones=[b.name for b in bones],
        parents=np.array([index[b.parent.name] if b.parent else -1 for b in bones]),
        rest=np.array([np.array(b.matrix_local) for b in bones]),
        tails=np.array([np.array(b.tail_local) for b in bones]),
        matrix_world=np.array(matrix_world if matrix_world is not None else obj.matrix_world),
        deform=np.array([b.use_deform for b in bones]))


def solve_rig(obj) -> TargetRig:
    """The rig the engine solves for a player copy: a Rigify copy driven through its FK
    controls is solved on its deform hierarchy (the controls follow in ``rigify.drive_fk``)."""
    rig = target_rig(obj)
    return deform_rig(rig) if obj.get(RIGIFY_FK_PROP) else rig


@dataclass
class Prepared:
    """Characters checked and loaded for a plan; nothing in the play changed yet."""

    sources: dict[str, CharacterSource] = field(default_factory=dict)
    templates: dict[str, str] = field(default_factory=dict)     # player -> template name
    maps: dict[str, dict] = field(default_factory=dict)
    conventions: dict[str, str] = field(default_factory=dict)
    rigify_fk: dict[str, bool] = field(default_factory=dict)    # drive a Rigify rig's FK controls
    keep_strips: bool = False          # keys as one NLA strip per player (the scene's choice)


def prepare(plan: dict, scene, table: dict[str, CharacterSource] | None = None) -> Prepared:
    """Load and map every assigned character; raises ``RetargetError`` before any change
    to the play (imported files that fail are removed again)."""
    table = assignments(scene) if table is None else table
    out = Prepared(keep_strips=keep_strips(scene))
    for pid, source in resolve(plan, table).items():
        template = load_template(source, scene)
        override = load_map(source.map) if source.map else None
        report = require(map_bones(template.name, [b.name for b in _bone_order(template.data)],
                                   list(target_rig(template).parents), override,
                                   map_source=source.map or "bone map"))
        out.sources[pid], out.templates[pid] = source, template.name
        out.maps[pid] = override or {}
        out.conventions[pid] = report.convention
        out.rigify_fk[pid] = (report.convention == "rigify_deform" and source.controls
                              and is_generated_rigify([b.name for b in template.data.bones]))
    return out


# ----------------------------------------------------------------------------- player copies
def _rigify_deform_hierarchy(obj) -> None:
    """Rigify hangs deform bones from ORG bones driven by constraints: parent each to the
    matching DEF bone instead (``ORG-x`` -> ``DEF-x``) so the deform bones alone form the
    body, as game exports need, and let the keys drive them (constraints muted)."""
    arm = obj.data
    view_layer = bpy.context.view_layer
    active = view_layer.objects.active
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        ebs = arm.edit_bones
        for eb in ebs:
            if not eb.name.startswith("DEF-") or eb.parent is None:
                continue
            p = eb.parent
            while p is not None and not p.name.startswith("DEF-"):
                twin = ebs.get("DEF-" + p.name[4:]) if p.name.startswith("ORG-") else None
                if twin is not None and twin != eb:
                    p = twin
                    break
                p = p.parent
            if p is not None and p != eb.parent:
                eb.use_connect = False
                eb.parent = p
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
        view_layer.objects.active = active


def _clear_motion(obj) -> None:
    """No action and no NLA on ``obj``; drivers (a rig's switches) are kept."""
    ad = obj.animation_data
    if ad is not None:
        ad.action = None
        for track in list(ad.nla_tracks):
            ad.nla_tracks.remove(track)


def make_player(template, player: str, team: str, play: str, coll, convention: str, *,
                rigify_fk: bool = False):
    """A copy of ``template`` (armature data and child meshes) for ``player``. A generated
    Rigify rig keeps its constraints when its FK controls are driven (``rigify_fk``); any
    other rig has its constraints muted, so the keys alone move it."""
    obj = template.copy()
    obj.data = template.data.copy()
    if rigify_fk:
        _clear_motion(obj)
        repoint_rig(obj, template)
    else:
        obj.animation_data_clear()
    obj.parent = None
    obj.name = f"{player} {template.name}"
    obj.data.name = obj.name
    coll.objects.link(obj)
    obj.matrix_world = template.matrix_world.copy()
    obj.location = (0.0, 0.0, 0.0)
    for child in template.children:
        if child.type != 'MESH':
            continue
        c = child.copy()
        c.animation_data_clear()
        c.parent = obj
        c.matrix_parent_inverse = child.matrix_parent_inverse.copy()
        c.name = f"{player} {child.name}"
        for mod in c.modifiers:
            if mod.type == 'ARMATURE':
                mod.object = obj
        coll.objects.link(c)
        characters.tag(c, play, player, "body")
    characters.tag(obj, play, player, "rig")
    obj["mg_team"] = team
    obj[SOURCE_PROP] = template.name
    obj[RIGIFY_FK_PROP] = bool(rigify_fk)
    obj.hide_set(False)
    obj.hide_viewport = False
    bpy.context.view_layer.update()
    if convention == "rigify_deform" and not rigify_fk:
        _rigify_deform_hierarchy(obj)
    for pb in obj.pose.bones:
        if not rigify_fk:
            for con in pb.constraints:
                con.mute = True
            pb.rotation_mode = 'QUATERNION'
    n = len(obj.pose.bones)
    obj.pose.bones.foreach_set("location", np.zeros(3 * n))
    obj.pose.bones.foreach_set("rotation_quaternion", np.tile([1.0, 0, 0, 0], n))
    obj.pose.bones.foreach_set("scale", np.ones(3 * n))
    bpy.context.view_layer.update()
    return obj


def drop_copies(coll, keep: dict[str, str]) -> None:
    """Remove player copies whose player is not (or no longer) assigned that template."""
    for obj in list(coll.all_objects):
        src = obj.get(SOURCE_PROP)
        if src is not None and keep.get(obj.get(characters.PLAYER_PROP)) != src:
            characters.remove_character(coll, obj[characters.PLAYER_PROP])


def channels_of(result) -> Channels:
    """The pose-bone channels a ``Retargeted`` keys."""
    return Channels([result.rig.bones[b] for b in result.keyed], result.quaternions,
                    result.locations, result.moving)


def write_player_action(obj, play: str, player: str, channels: Channels, frame_start: int, *,
                        nla: bool = False):
    """One action ``<play>|<player>`` with the channels' keys, active (or as one strip)."""
    clear_tracks(obj, player)
    name = f"{play}|{player}"
    old = bpy.data.actions.get(name)
    if old is not None and old.users == 0:
        bpy.data.actions.remove(old)
    action = bpy.data.actions.new(name)
    action["mg_play"] = play
    action["mg_player"] = player
    slot = action.slots.new(id_type='OBJECT', name=player)
    frames = frame_start + np.arange(channels.quaternions.shape[0], dtype=np.float64)
    write_channel_keys(action, slot, channels.names, frames, channels.quaternions,
                       channels.locations, channels.moving)
    ad = obj.animation_data or obj.animation_data_create()
    bpy.context.view_layer.update()
    if nla:
        ad.action = None
        track = ad.nla_tracks.new()
        track.name = track_name(player)
        strip = track.strips.new(name, int(frame_start), action)
        strip.action_slot = slot
        strip.extrapolation = 'HOLD'
    else:
        ad.action = action
        ad.action_slot = slot
    return action


def apply_prepared(prepared: Prepared, scene_motion, coll, play: str, *,
                   options: RetargetOptions | None = None, frame_start: int = 1,
                   nla: bool | None = None, progress=None) -> PlayRetarget:
    """Copy, retarget and key every prepared player of the evaluated plan (``SceneMotion``:
    read, never evaluated again); moves its ball onto their hands. ``nla``: keys as one NLA
    strip per player (None: the scene's choice, ``keep_strips``)."""
    nla = prepared.keep_strips if nla is None else nla
    plan = scene_motion.plan
    poses = scene_poses(scene_motion)
    ball = scene_motion.ball
    teams = {p["id"]: p.get("team", "offense") for p in plan.get("players", [])}
    rigs, objs = {}, {}
    for pid, tname in prepared.templates.items():
        template = bpy.data.objects[tname]
        characters.remove_character(coll, pid)
        fk = prepared.rigify_fk.get(pid, False)
        obj = make_player(template, pid, teams.get(pid, "offense"), play, coll,
                          prepared.conventions[pid], rigify_fk=fk)
        objs[pid] = obj
        rigs[pid] = solve_rig(obj)
    out = retarget_play(poses, rigs, ball=ball, options=options, overrides=prepared.maps)
    fk = drive_fk({pid: (objs[pid], res) for pid, res in out.results.items()
                   if prepared.rigify_fk.get(pid)}, progress=progress)
    for pid, res in out.results.items():
        write_player_action(objs[pid], play, pid, fk.get(pid) or channels_of(res), frame_start,
                            nla=nla)
    return out


def assign_from_specs(scene, specs: list[str], map_path: str | None = None) -> None:
    """``--rig`` values: ``FILE[:OBJECT]`` (every player) or ``ID=FILE[:OBJECT]``."""
    table = {}
    for text in specs:
        spec = parse_rig(text)
        table[spec.key] = CharacterSource(file=spec.file, object=spec.object, map=map_path)
    set_assignments(scene, table)
