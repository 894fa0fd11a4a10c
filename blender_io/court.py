"""The "New court": a FIBA half court in the diagram's coordinate frame, with two cameras.

Everything lives in the collection ``Court``: the floor, the painted key, the lines (thin mesh
strips a few millimetres above the floor, so they never z-fight and read from any angle), the
backboard, the rim (a torus at 3.05 m), its bracket, the support pole and arm, a top-view
orthographic camera for sketching (basket at the top of the frame, as on a coach's board) and a
broadcast camera for renders, plus a sun so EEVEE/Cycles renders are lit.

Frame: origin on the floor under the rim centre, +y toward half court, metres, z up (the
frame of ``../shared/specs/diagram-format.md``). The nominal FIBA measurements of the spec are
the *outer* edges of the lines (radius 6.75 m, straight parts at x = +-6.6 m, ...), as in the
FIBA rules; each strip lies inside its measurement.

Rebuilding is idempotent: ``build_court`` replaces the previous contents of ``Court``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Vector

from ..motion_grammar_addon.tactics import court as court_spec
from . import compat

log = logging.getLogger(__name__)

COLLECTION_NAME = "Court"
TOP_CAMERA_NAME = "Top Camera"
BROADCAST_CAMERA_NAME = "Broadcast Camera"
#: Custom property naming what each court object is (tests and other parts look it up).
PART_PROP = "mg_court_part"

LINE_WIDTH = court_spec.LINE_WIDTH   # FIBA: all lines 5 cm wide
LINE_Z = 0.004           # lines just above the paint and floor
PAINT_Z = 0.002
RIM_TUBE_RADIUS = court_spec.RIM_TUBE_RADIUS
BOARD_WIDTH = court_spec.BACKBOARD_WIDTH
BOARD_HEIGHT = court_spec.BACKBOARD_HEIGHT
BOARD_THICKNESS = court_spec.BACKBOARD_THICKNESS
BOARD_BOTTOM = court_spec.BACKBOARD_BOTTOM_Z   # lower edge of the backboard above the floor
BOARD_FACE_Y = court_spec.BACKBOARD_Y          # front face: 1.20 m in from the baseline
POLE_RADIUS = 0.12
POLE_Y = court_spec.BASKET_SUPPORT_Y - POLE_RADIUS - 0.05   # support behind the baseline


@dataclass(frozen=True)
class CourtDimensions:
    """The numbers the geometry is built from (metres, court frame)."""

    baseline_y: float
    halfcourt_y: float
    sideline_x: float
    rim_height: float
    rim_radius: float
    free_throw_y: float
    three_point_radius: float
    three_point_side_x: float
    restricted_radius: float
    key_half_width: float
    circle_radius: float


def court_dimensions() -> CourtDimensions:
    """The engine's FIBA constants (``tactics.court``), so Blender and validation agree."""
    c = court_spec
    return CourtDimensions(
        baseline_y=c.BASELINE_Y,
        halfcourt_y=c.HALF_COURT_Y,
        sideline_x=c.SIDELINE_X,
        rim_height=c.RIM_POSITION[2],
        rim_radius=c.RIM_INNER_RADIUS,
        free_throw_y=c.FREE_THROW_LINE_Y,
        three_point_radius=c.THREE_POINT_RADIUS,
        three_point_side_x=c.THREE_POINT_SIDE_X,
        restricted_radius=c.RESTRICTED_ARC_RADIUS,
        key_half_width=c.KEY_WIDTH / 2.0,
        circle_radius=c.FREE_THROW_CIRCLE_RADIUS,
    )


# --------------------------------------------------------------------------- line geometry

def _strip(points: np.ndarray, width: float, closed: bool = False):
    """Quad strip of constant width centred on a 2-D polyline, mitred at the corners."""
    p = np.asarray(points, dtype=float)
    n = len(p)
    seg = np.diff(np.vstack([p, p[:1]]) if closed else p, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    seg_normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    if closed:
        prev_n, next_n = np.roll(seg_normal, 1, axis=0), seg_normal
    else:
        prev_n = np.vstack([seg_normal[:1], seg_normal])
        next_n = np.vstack([seg_normal, seg_normal[-1:]])
    miter = prev_n + next_n
    miter /= np.linalg.norm(miter, axis=1, keepdims=True)
    cos_half = np.clip(np.sum(miter * next_n, axis=1), 0.2, 1.0)
    offset = miter * (0.5 * width / cos_half)[:, None]
    left, right = p + offset, p - offset
    verts = np.empty((2 * n, 3))
    verts[0::2, :2], verts[1::2, :2] = left, right
    verts[:, 2] = 0.0
    count = n if closed else n - 1
    faces = [(2 * i, 2 * i + 1, (2 * i + 3) % (2 * n), (2 * i + 2) % (2 * n)) for i in range(count)]
    return verts, faces


def _merge(parts):
    """Concatenate several (verts, faces) meshes into one."""
    verts, faces, base = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.extend(tuple(i + base for i in face) for face in f)
        base += len(v)
    return np.vstack(verts), faces


# --------------------------------------------------------------------------- solids

def _box(cx, cy, cz, sx, sy, sz):
    """Axis-aligned box centred at (cx, cy, cz) with full sizes (sx, sy, sz)."""
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float)
    verts = corners * [sx / 2, sy / 2, sz / 2] + [cx, cy, cz]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return verts, faces


def _torus(major: float, minor: float, n_major: int = 48, n_minor: int = 12):
    """Torus around the z axis at the origin."""
    u = np.linspace(0, 2 * math.pi, n_major, endpoint=False)
    v = np.linspace(0, 2 * math.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    verts = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], axis=-1).reshape(-1, 3)
    faces = []
    for i in range(n_major):
        for j in range(n_minor):
            i2, j2 = (i + 1) % n_major, (j + 1) % n_minor
            faces.append((i * n_minor + j, i2 * n_minor + j, i2 * n_minor + j2, i * n_minor + j2))
    return verts, faces


def _cylinder(cx, cy, z0, z1, r, n=24):
    """Closed vertical cylinder."""
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    ring = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)
    verts = np.vstack([np.column_stack([ring, np.full(n, z0)]), np.column_stack([ring, np.full(n, z1)])])
    faces = [(i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    faces.append(tuple(range(n - 1, -1, -1)))
    faces.append(tuple(range(n, 2 * n)))
    return verts, faces


# --------------------------------------------------------------------------- Blender data

def _court_materials() -> dict[str, bpy.types.Material]:
    return {
        "floor": compat.surface_material("MG Court Floor", (0.80, 0.58, 0.36, 1.0), 0.35),
        "surround": compat.surface_material("MG Court Surround", (0.20, 0.28, 0.42, 1.0), 0.6),
        "paint": compat.surface_material("MG Court Paint", (0.62, 0.22, 0.15, 1.0), 0.4),
        "line": compat.surface_material("MG Court Line", (0.97, 0.97, 0.97, 1.0), 0.5),
        "board": compat.surface_material("MG Backboard", (0.92, 0.95, 1.0, 1.0), 0.1),
        "board_mark": compat.surface_material("MG Backboard Mark", (0.05, 0.05, 0.05, 1.0), 0.5),
        "rim": compat.surface_material("MG Rim", (0.95, 0.35, 0.05, 1.0), 0.3, 0.8),
        "pole": compat.surface_material("MG Pole", (0.15, 0.15, 0.17, 1.0), 0.5, 0.3),
    }


def _mesh_object(collection, name: str, part: str, verts, faces, material, z: float = 0.0):
    mesh = bpy.data.meshes.new(name)
    v = np.asarray(verts, dtype=float).copy()
    v[:, 2] += z
    mesh.from_pydata(v.tolist(), [], [tuple(f) for f in faces])
    mesh.validate()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj[PART_PROP] = part
    obj.hide_select = True          # clicks while sketching go to the board, not the floor
    collection.objects.link(obj)
    return obj


def _look_at(obj, target) -> None:
    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat('-Z', 'Y').to_euler()


def _clear_collection(coll) -> None:
    for obj in list(coll.objects):
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and data.users == 0:
            if isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)
            elif isinstance(data, bpy.types.Camera):
                bpy.data.cameras.remove(data)
            elif isinstance(data, bpy.types.Light):
                bpy.data.lights.remove(data)


def top_camera_ortho_scale(d: CourtDimensions, res_x: int, res_y: int, margin: float = 0.6) -> float:
    """Orthographic scale that shows the whole half court for the given render aspect."""
    width = 2.0 * (d.sideline_x + margin)               # court x runs across the image
    height = (d.halfcourt_y - d.baseline_y) + 2 * margin  # court y runs up the image
    aspect = res_x / max(res_y, 1)
    if aspect >= 1.0:                                     # AUTO fit: scale spans the width
        return max(width, height * aspect)
    return max(height, width / aspect)


def build_court(scene: bpy.types.Scene | None = None) -> bpy.types.Collection:
    """Create (or rebuild) the ``Court`` collection in ``scene``; returns the collection.
    Its parts in outliner order: floor, lines, basket, cameras and light."""
    scene = scene or bpy.context.scene
    d = court_dimensions()
    coll = bpy.data.collections.get(COLLECTION_NAME)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION_NAME)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    _clear_collection(coll)
    mats = _court_materials()
    _build_floor(coll, d, mats)
    _build_lines(coll, mats)
    _build_backboard(coll, d, mats)
    _build_basket_support(coll, d, mats)
    top = _build_cameras_and_sun(coll, d, scene)
    if scene.camera is None:
        scene.camera = top
    if scene.world is None:
        world = bpy.data.worlds.get("MG Court World") or bpy.data.worlds.new("MG Court World")
        world.color = (0.05, 0.05, 0.06)
        scene.world = world
    log.info("court built in collection %r", coll.name)
    return coll


def _build_floor(coll, d: CourtDimensions, mats) -> None:
    """Run-off area, playing surface, painted key."""
    by, hy, sx = d.baseline_y, d.halfcourt_y, d.sideline_x
    _mesh_object(coll, "Court Surround", "surround",
                 *_box(0.0, (by + hy) / 2 - 0.5, -0.03, 2 * sx + 4.0, hy - by + 5.0, 0.02), mats["surround"])
    _mesh_object(coll, "Court Floor", "floor",
                 *_box(0.0, (by + hy) / 2, -0.01, 2 * sx + 1.0, hy - by + 1.0, 0.02), mats["floor"])
    kx, fty = d.key_half_width, d.free_throw_y
    paint = np.array([[-kx, by, 0], [kx, by, 0], [kx, fty, 0], [-kx, fty, 0]], float)
    _mesh_object(coll, "Court Key Paint", "paint", paint, [(0, 1, 2, 3)], mats["paint"], PAINT_Z)


def _build_lines(coll, mats) -> None:
    """One mesh of strips per line group of ``tactics.court.line_centrelines``."""
    for part, polylines in court_spec.line_centrelines().items():
        verts, faces = _merge([_strip(p, LINE_WIDTH) for p in polylines])
        title = part.replace("_", " ").title()
        _mesh_object(coll, f"Court {title}", part, verts, faces, mats["line"], LINE_Z)


def _build_backboard(coll, d: CourtDimensions, mats) -> None:
    """The backboard and its painted marks (border and shooter's square)."""
    board_cy = BOARD_FACE_Y - BOARD_THICKNESS / 2
    board_cz = BOARD_BOTTOM + BOARD_HEIGHT / 2
    _mesh_object(coll, "Backboard", "backboard",
                 *_box(0.0, board_cy, board_cz, BOARD_WIDTH, BOARD_THICKNESS, BOARD_HEIGHT), mats["board"])
    mark_y = BOARD_FACE_Y + 0.003
    frame_outer = np.array([[-0.9, BOARD_BOTTOM], [0.9, BOARD_BOTTOM],
                            [0.9, BOARD_BOTTOM + BOARD_HEIGHT], [-0.9, BOARD_BOTTOM + BOARD_HEIGHT]])
    frame_outer = frame_outer + np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * LINE_WIDTH / 2
    target = np.array([[-0.295, d.rim_height], [0.295, d.rim_height],
                       [0.295, d.rim_height + 0.45], [-0.295, d.rim_height + 0.45]])
    target = target + np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * LINE_WIDTH / 2
    mark_parts = []
    for rect in (frame_outer, target):
        v, f = _strip(rect, LINE_WIDTH, closed=True)
        v = np.column_stack([v[:, 0], np.full(len(v), mark_y), v[:, 1]])   # xz plane on the face
        mark_parts.append((v, f))
    _mesh_object(coll, "Backboard Marks", "backboard_marks", *_merge(mark_parts), mats["board_mark"])


def _build_basket_support(coll, d: CourtDimensions, mats) -> None:
    """Rim, its bracket, the support pole, its base and arm."""
    major = d.rim_radius + RIM_TUBE_RADIUS
    rim_v, rim_f = _torus(major, RIM_TUBE_RADIUS)
    rim = _mesh_object(coll, "Rim", "rim", rim_v, rim_f, mats["rim"])
    rim.location = (0.0, 0.0, d.rim_height)
    bracket_len = -major - BOARD_FACE_Y
    _mesh_object(coll, "Rim Bracket", "rim_bracket",
                 *_box(0.0, BOARD_FACE_Y + bracket_len / 2, d.rim_height - 0.01, 0.12, bracket_len, 0.03),
                 mats["rim"])
    _mesh_object(coll, "Pole", "pole", *_cylinder(0.0, POLE_Y, 0.0, 3.55, POLE_RADIUS), mats["pole"])
    _mesh_object(coll, "Pole Base", "pole_base", *_box(0.0, POLE_Y - 0.25, 0.3, 0.8, 0.9, 0.6), mats["pole"])
    arm_len = BOARD_FACE_Y - BOARD_THICKNESS - POLE_Y
    _mesh_object(coll, "Pole Arm", "pole_arm",
                 *_box(0.0, POLE_Y + arm_len / 2, 3.45, 0.16, arm_len, 0.16), mats["pole"])


def _build_cameras_and_sun(coll, d: CourtDimensions, scene):
    """The top camera for sketching, the broadcast camera for renders and a sun; returns the
    top camera."""
    by, hy = d.baseline_y, d.halfcourt_y
    res_x, res_y = scene.render.resolution_x, scene.render.resolution_y
    top_data = bpy.data.cameras.new(TOP_CAMERA_NAME)
    top_data.type = 'ORTHO'
    top_data.ortho_scale = top_camera_ortho_scale(d, res_x, res_y)
    top_data.clip_end = 100.0
    top = bpy.data.objects.new(TOP_CAMERA_NAME, top_data)
    top.location = (0.0, (by + hy) / 2, 30.0)
    top.rotation_euler = (0.0, 0.0, math.pi)   # basket at the top of the frame, +x to the left
    top[PART_PROP] = "top_camera"
    coll.objects.link(top)

    bc_data = bpy.data.cameras.new(BROADCAST_CAMERA_NAME)
    bc_data.lens = 30.0
    bc_data.clip_end = 200.0
    bc = bpy.data.objects.new(BROADCAST_CAMERA_NAME, bc_data)
    bc.location = (12.5, 10.0, 7.0)      # high on the sideline, toward half court
    _look_at(bc, (0.0, 2.6, 1.0))
    bc[PART_PROP] = "broadcast_camera"
    coll.objects.link(bc)

    sun_data = bpy.data.lights.new("Court Sun", 'SUN')
    sun_data.energy = 2.2
    sun = bpy.data.objects.new("Court Sun", sun_data)
    sun.location = (4.0, 2.0, 12.0)
    sun.rotation_euler = (math.radians(12), math.radians(6), math.radians(30))   # short shadows
    sun[PART_PROP] = "sun"
    coll.objects.link(sun)
    return top


def court_object(part: str, scene: bpy.types.Scene | None = None):
    """The court object with ``mg_court_part == part`` (None when there is no court)."""
    coll = bpy.data.collections.get(COLLECTION_NAME)
    if coll is None:
        return None
    return next((o for o in coll.objects if o.get(PART_PROP) == part), None)
