"""One rigged, readable character per player: armature + skinned body + team colour + number.

The armature comes from ``armature.build_armature`` (rest pose = the skeleton's zero
pose, bone names = joint names). The body is one mesh of simple parts built in numpy in that
rest pose: tapered tubes for limbs and neck, a flattened torso and pelvis, a head sphere, boxes
for feet, balls for hands. Every vertex is rigidly weighted to the bone its part follows, so an
Armature modifier deforms it exactly with the rig (no weight painting, no bone heat).
Jersey and shorts take the team colour (red offense, blue defense); the player's number sits on
the chest and the back, parented to the upper spine bone.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix

from . import armature as armature_mod
from . import compat

log = logging.getLogger(__name__)

PLAY_PROP = "mg_play"          # on collections/objects/actions made for a play
PLAYER_PROP = "mg_player"      # on a character's objects: the player id
ROLE_PROP = "mg_role"          # "rig" | "body" | "number" | "ball"

TEAM_COLOURS = {"offense": (0.80, 0.08, 0.06, 1.0), "defense": (0.06, 0.22, 0.80, 1.0)}
SKIN = (0.78, 0.57, 0.42, 1.0)
SHOES = (0.05, 0.05, 0.05, 1.0)
WHITE = (0.95, 0.95, 0.95, 1.0)


@dataclass(frozen=True)
class Part:
    """A body part: tube from joint ``a`` toward ``b`` (or a blob at ``a``), skinned to ``bone``."""

    bone: str
    a: str
    b: str | None
    radius: tuple[float, float]     # radius at a and at b (or sphere radii)
    material: int                   # 0 jersey, 1 skin, 2 shoes, 3 shorts (team colour too)
    kind: str = "tube"              # tube | sphere | box | torso


def _find(names: list[str], *candidates: str) -> str | None:
    lowered = {n.lower(): n for n in names}
    for c in candidates:
        if c.lower() in lowered:
            return lowered[c.lower()]
    return None


def body_parts(names: list[str]) -> list[Part]:
    """Parts for a humanoid with SNU/Mixamo-like joint names; unknown joints get thin tubes."""
    parts: list[Part] = []
    f = lambda *c: _find(names, *c)   # noqa: E731
    hips, spine, spine1, spine2 = f("Hips"), f("Spine"), f("Spine1"), f("Spine2")
    neck, head = f("Neck"), f("Head")
    if hips and spine:
        parts.append(Part(hips, "LeftUpLeg", "RightUpLeg", (0.13, 0.13), 3, "torso"))
    for lo, hi, r in ((spine, spine1, (0.135, 0.14)), (spine1, spine2, (0.14, 0.15)),
                      (spine2, neck, (0.15, 0.13))):
        if lo and hi:
            parts.append(Part(lo, lo, hi, r, 0, "chest"))
    if neck and head:
        parts.append(Part(neck, neck, head, (0.05, 0.05), 1))
    if head:
        parts.append(Part(head, head, None, (0.105, 0.12), 1, "sphere"))
    for side in ("Left", "Right"):
        sh, arm, fore, hand = (f(f"{side}Shoulder"), f(f"{side}Arm"), f(f"{side}ForeArm"),
                               f(f"{side}Hand"))
        up, leg, foot, toe = (f(f"{side}UpLeg"), f(f"{side}Leg"), f(f"{side}Foot"),
                              f(f"{side}Toe", f"{side}ToeBase"))
        if sh and arm:
            parts.append(Part(sh, sh, arm, (0.06, 0.06), 0))
        if arm and fore:
            parts.append(Part(arm, arm, fore, (0.055, 0.045), 1))
        if fore and hand:
            parts.append(Part(fore, fore, hand, (0.043, 0.035), 1))
        if hand:
            parts.append(Part(hand, hand, None, (0.045, 0.045), 1, "sphere"))
        if up and leg:
            parts.append(Part(up, up, leg, (0.085, 0.065), 3))
        if leg and foot:
            parts.append(Part(leg, leg, foot, (0.06, 0.045), 1))
        if foot and toe:
            parts.append(Part(foot, foot, toe, (0.05, 0.04), 2, "box"))
        if toe:
            parts.append(Part(toe, toe, None, (0.04, 0.04), 2, "sphere"))
    return parts


def _frame(axis: np.ndarray, side_hint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to ``axis`` (the first near ``side_hint`` if given)."""
    ref = side_hint if side_hint is not None else np.array([0.0, 0.0, 1.0])
    if abs(float(np.dot(ref, axis))) > 0.95 * np.linalg.norm(ref):
        ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - np.dot(ref, axis) * axis
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _tube(a: np.ndarray, b: np.ndarray, ra: float, rb: float, su: float = 1.0,
          side: np.ndarray | None = None, segments: int = 12, rings: int = 4):
    """Capped tapered tube from a to b; ``su`` squashes it along the ``side`` direction."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    axis = axis / max(length, 1e-9)
    u, v = _frame(axis, side)
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    verts = []
    for k in range(rings + 1):
        t = k / rings
        r = ra * (1 - t) + rb * t
        centre = a + axis * (length * t)
        ring = centre + r * (np.cos(ang)[:, None] * u * su + np.sin(ang)[:, None] * v)
        verts.append(ring)
    verts = np.concatenate(verts)
    faces = []
    for k in range(rings):
        for s in range(segments):
            i0, i1 = k * segments + s, k * segments + (s + 1) % segments
            faces.append((i0, i1, i1 + segments, i0 + segments))
    cap0 = len(verts)
    verts = np.vstack([verts, a - axis * ra * 0.6, b + axis * rb * 0.6])
    for s in range(segments):
        faces.append((cap0, (s + 1) % segments, s))
        base = rings * segments
        faces.append((cap0 + 1, base + s, base + (s + 1) % segments))
    return verts, faces


def _sphere(c: np.ndarray, r: float, rz: float, up: np.ndarray, segments: int = 12, rings: int = 8):
    u, v = _frame(up)
    verts = [c - up * rz]
    for k in range(1, rings):
        phi = np.pi * k / rings
        ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
        ring = c - up * rz * math.cos(phi) + r * math.sin(phi) * (
            np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
        verts.extend(ring)
    verts.append(c + up * rz)
    verts = np.array(verts)
    faces = [(0, 1 + (s + 1) % segments, 1 + s) for s in range(segments)]
    for k in range(rings - 2):
        for s in range(segments):
            i0 = 1 + k * segments + s
            i1 = 1 + k * segments + (s + 1) % segments
            faces.append((i0, i1, i1 + segments, i0 + segments))
    top = len(verts) - 1
    base = 1 + (rings - 2) * segments
    faces += [(top, base + s, base + (s + 1) % segments) for s in range(segments)]
    return verts, faces


def _box(a: np.ndarray, b: np.ndarray, w: float, h: float, up: np.ndarray):
    """Box from a to b, ``w`` wide, ``h`` tall around the a-b line; ``up`` = its top direction."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    axis = axis / max(length, 1e-9)
    side = np.cross(up, axis)
    side /= max(np.linalg.norm(side), 1e-9)
    top = np.cross(axis, side)
    start = a - axis * 0.06
    end = b + axis * 0.02
    corners = []
    for p in (start, end):
        for sx in (-1, 1):
            for sz in (-1, 1):
                corners.append(p + side * sx * w * 0.5 + top * (sz * h * 0.5 - h * 0.25))
    verts = np.array(corners)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return verts, faces


def body_geometry(skeleton, pose_root: np.ndarray | None = None):
    """Vertices (rest pose, armature space), faces, per-face material and per-vertex bone.

    The rest pose of some rigs is not upright (SNU bones lie along X), so directions such as
    "up" and "left" are read from the rest joint positions, not assumed.
    """
    names = list(skeleton.names)
    heads = armature_mod.rest_heads(skeleton)
    idx = {n: i for i, n in enumerate(names)}
    pos = lambda n: heads[idx[n]]   # noqa: E731
    f = lambda *c: _find(names, *c)   # noqa: E731
    # body axes at rest: up = hips -> neck, left = right hip -> left hip
    up = pos(f("Neck") or names[-1]) - pos(names[0])
    up /= np.linalg.norm(up)
    l_hip, r_hip = f("LeftUpLeg"), f("RightUpLeg")
    left = pos(l_hip) - pos(r_hip) if l_hip and r_hip else np.array([0.0, 1.0, 0.0])
    left = left - np.dot(left, up) * up
    left /= np.linalg.norm(left)
    forward = np.cross(left, up)
    verts_all, faces_all, mats, bones = [], [], [], []
    count = 0
    head = f("Head")
    if head:   # a nose, so the facing reads even from the top camera
        v, fc = _sphere(pos(head) + up * 0.08 + forward * 0.105, 0.028, 0.028, up, 8, 6)
        verts_all.append(v)
        faces_all.extend(fc)
        mats.extend([1] * len(fc))
        bones.extend([head] * len(v))
        count += len(v)
    for part in body_parts(names):
        if part.kind == "torso":         # pelvis: a squat tube across the hips
            a, b = pos(f(part.a)), pos(f(part.b))
            centre = 0.5 * (a + b) + up * 0.03
            half = left * (np.linalg.norm(a - b) * 0.5 + 0.05)
            v, fc = _tube(centre - half, centre + half, 0.12, 0.12, 1.0, side=up)
        elif part.kind == "chest":
            a, b = pos(part.a), pos(part.b)
            v, fc = _tube(a, b, part.radius[0], part.radius[1], 0.65, side=np.cross(up, left))
            # widen across the shoulders (side = front/back squashed, width along left)
        elif part.kind == "sphere":
            c = pos(part.a)
            if part.bone == f("Head"):
                c = c + up * 0.09
            v, fc = _sphere(c, part.radius[0], part.radius[1], up)
        elif part.kind == "box":
            v, fc = _box(pos(part.a), pos(part.b), 0.10, 0.09, up)
        else:
            v, fc = _tube(pos(part.a), pos(part.b), part.radius[0], part.radius[1])
        verts_all.append(v)
        faces_all.extend(tuple(i + count for i in face) for face in fc)
        mats.extend([part.material] * len(fc))
        bones.extend([part.bone] * len(v))
        count += len(v)
    return np.concatenate(verts_all), faces_all, mats, bones


def team_materials(team: str) -> list:
    colour = TEAM_COLOURS.get(team, TEAM_COLOURS["offense"])
    return [compat.surface_material(f"MG Jersey {team}", colour, 0.6),
            compat.surface_material("MG Skin", SKIN, 0.6),
            compat.surface_material("MG Shoes", SHOES, 0.4),
            compat.surface_material(f"MG Shorts {team}",
                                    tuple(c * 0.7 for c in colour[:3]) + (1.0,), 0.6)]


def scene_collection(name: str, scene=None) -> bpy.types.Collection:
    """The collection ``name`` linked under the scene collection (created on demand)."""
    scene = scene or bpy.context.scene
    coll = bpy.data.collections.get(name) or bpy.data.collections.new(name)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def play_collection(play: str, scene=None) -> bpy.types.Collection:
    """The collection ``Play: <play>`` under the scene collection (created on demand)."""
    scene = scene or bpy.context.scene
    name = f"Play: {play}"
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
        coll[PLAY_PROP] = play
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def tag(obj, play: str, player: str, role: str) -> None:
    """Mark ``obj`` as part ``role`` (rig, body, number, ball) of ``player`` in ``play``."""
    obj[PLAY_PROP] = play
    obj[PLAYER_PROP] = player
    obj[ROLE_PROP] = role


def find_character(coll: bpy.types.Collection, player: str):
    """The rig of ``player`` in a play collection, or None."""
    for obj in coll.all_objects:
        if obj.get(PLAYER_PROP) == player and obj.get(ROLE_PROP) == "rig":
            return obj
    return None


def number_of(player: str, index: int) -> str:
    """Jersey number: the digits in the player id (A1 -> 1), else the player's position."""
    digits = "".join(ch for ch in player if ch.isdigit())
    return digits or str(index + 1)


def _number_objects(rig, skeleton, coll, play: str, player: str, number: str, reference):
    """Chest and back numbers parented to the upper spine bone.

    ``reference`` = (world positions (J,3), world quats (J,4)) of one upright frame; the number's
    placement relative to the bone is computed there, so it works for any rest pose.
    """
    from ..motion_grammar_addon.motion.rotations import quat_to_matrix
    names = list(skeleton.names)
    bone = _find(names, "Spine2", "Spine1", "Spine") or names[0]
    j = names.index(bone)
    positions, world_q = reference
    frames = armature_mod.rest_frames(skeleton)
    rest_len = float(np.linalg.norm(frames.tails[j] - frames.heads[j]))
    bone_world = quat_to_matrix(world_q[j]) @ frames.rotations[j]       # W_j C_j
    tail = positions[j] + bone_world @ np.array([0.0, rest_len, 0.0])
    l_hip, r_hip = names.index(_find(names, "LeftUpLeg")), names.index(_find(names, "RightUpLeg"))
    left = positions[l_hip] - positions[r_hip]
    left[2] = 0.0
    left /= np.linalg.norm(left)
    forward = np.array([left[1], -left[0], 0.0])
    chest = positions[j] + np.array([0.0, 0.0, 0.02])
    parent = np.eye(4)
    parent[:3, :3] = bone_world
    parent[:3, 3] = tail
    made = []
    mat = compat.surface_material("MG Number", WHITE, 0.8)
    for label, direction in (("front", forward), ("back", -forward)):
        curve = bpy.data.curves.new(f"{player} number {label}", type='FONT')
        curve.body = number
        curve.size = 0.22
        curve.extrude = 0.004
        curve.align_x = 'CENTER'
        curve.align_y = 'CENTER'
        curve.materials.append(mat)
        obj = bpy.data.objects.new(f"{player}.number.{label}", curve)
        coll.objects.link(obj)
        # a text reads along local +x and faces local +z: z -> outward, y -> up, x = y cross z
        up = np.array([0.0, 0.0, 1.0])
        world = np.eye(4)
        world[:3, 0] = np.cross(up, direction)
        world[:3, 1] = up
        world[:3, 2] = direction
        world[:3, 3] = chest + direction * 0.14
        obj.parent = rig
        obj.parent_type = 'BONE'
        obj.parent_bone = bone
        obj.matrix_parent_inverse = Matrix.Identity(4)
        obj.matrix_basis = Matrix((np.linalg.inv(parent) @ world).tolist())
        tag(obj, play, player, "number")
        made.append(obj)
    return made


def build_character(skeleton, player: str, team: str, play: str, *, index: int = 0,
                    reference=None, scene=None) -> bpy.types.Object:
    """Create (or return the existing) rig + body + numbers of ``player`` in the play's collection.

    ``reference`` is one upright frame (world positions, world quats) used to place the numbers.
    """
    scene = scene or bpy.context.scene
    coll = play_collection(play, scene)
    existing = find_character(coll, player)
    if existing is not None:
        return existing
    rig = armature_mod.build_armature(skeleton, player, collection=coll)
    rig.name = player
    rig.data.name = f"{player} rig"
    rig.data.display_type = 'STICK'
    rig.show_in_front = False
    tag(rig, play, player, "rig")
    rig["mg_team"] = team

    verts, faces, mats, bones = body_geometry(skeleton)
    mesh = bpy.data.meshes.new(f"{player} body")
    mesh.from_pydata(verts.tolist(), [], faces)
    for m in team_materials(team):
        mesh.materials.append(m)
    mesh.polygons.foreach_set("material_index", np.asarray(mats, dtype=np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(faces), dtype=bool))
    mesh.update()
    body = bpy.data.objects.new(f"{player}.body", mesh)
    coll.objects.link(body)
    body.parent = rig
    groups = {}
    bones_arr = np.asarray(bones)
    for name in dict.fromkeys(bones):
        vg = body.vertex_groups.new(name=name)
        vg.add(np.flatnonzero(bones_arr == name).tolist(), 1.0, 'REPLACE')
        groups[name] = vg
    mod = body.modifiers.new("Armature", 'ARMATURE')
    mod.object = rig
    mod.use_vertex_groups = True
    tag(body, play, player, "body")
    if reference is not None:
        _number_objects(rig, skeleton, coll, play, player, number_of(player, index), reference)
    rig.hide_render = True   # bones never render; the body does
    return rig


def character_objects(coll: bpy.types.Collection, player: str) -> list:
    return [o for o in coll.all_objects if o.get(PLAYER_PROP) == player]


def remove_character(coll: bpy.types.Collection, player: str) -> None:
    """Delete a player's rig, body and numbers (and their now unused data)."""
    for obj in character_objects(coll, player):
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and data.users == 0:
            for coll_name in ("meshes", "armatures", "curves"):
                collection = getattr(bpy.data, coll_name)
                if data.name in collection and collection[data.name] == data:
                    collection.remove(data)
                    break
