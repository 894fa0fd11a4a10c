"""The "Tactics" Grease Pencil v3 board: strokes <-> the engine's diagram model.

A coach draws with the ordinary Grease Pencil tools; the *material* of a stroke says what it
is (offense circle, defense circle, move, pass, shoot, screen, feint) and the *layer* says the
phase ("Step 1", "Step 2", ...). ``read_diagram`` turns the strokes into a ``diagram@1`` dict
and then into the engine's ``Diagram`` through the engine's own validator, so a sketch and a
JSON file meet in one model and get the same messages. ``draw_diagram`` does the reverse.

Reading a sketch (freehand noise is expected):

* circles: least-squares circle fit (jitter, overshoot past the start and a closing gap are
  all fine); team from the material; ids from a label text object on the circle, else in
  reading order on the top-camera board (basket at the top: rows from the basket outward,
  then left to right in that view);
* paths (move, screen, feint): corners by Ramer-Douglas-Peucker, refined by line fits; a feint
  zigzag is first reduced to its centre line (midpoints of its legs);
* each stroke belongs to the player nearest its start *at that point of the play* (players
  are moved along the paths read so far); a pass goes to the player nearest its end; a shoot
  must point at the rim; a screen is set on the defender nearest its T end;
* short strokes near the end of the previous stroke of the same kind (a hand-drawn arrowhead
  or T bar) are decoration, as are strokes flagged ``mg_decor`` by ``draw_diagram``.

Strokes written by ``draw_diagram`` also flag their path corners (point attribute
``mg_vertex``), so JSON -> strokes -> JSON is exact even for nearly straight polylines; a
stroke without flags (hand drawn) is fitted.

Nothing here changes the scene while reading: problems come back as ``Problem`` objects that
point at the stroke (layer name + stroke index) so the panel can select it.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from typing import Any

import bpy
import numpy as np

from ..motion_grammar_addon.errors import DiagramError
from ..motion_grammar_addon.tactics import court as court_spec
from ..motion_grammar_addon.tactics.model import FORMAT, Diagram
from ..motion_grammar_addon.tactics.validate import load_diagram
from . import compat

log = logging.getLogger(__name__)

OBJECT_NAME = "Tactics"
COLLECTION_NAME = "Tactics"
KIND_PROP = "mg_kind"              # on each material: which element kind it draws
LABEL_PROP = "mg_label"            # on label text objects: marks them as player labels
MARKS_PROP = "mg_marks"            # on a label: the JSON 'marks' ("" = not given)
FACING_PROP = "mg_facing"          # on a label: the JSON 'facing' in degrees
NAME_PROP = "mg_diagram_name"      # on the Tactics object: the diagram name
STEPS_PROP = "mg_use_steps"        # on the Tactics object: write 'step' keys when reading
DECOR_ATTR = "mg_decor"            # curve attribute: arrowheads / T bars drawn by the importer
VERTEX_ATTR = "mg_vertex"          # point attribute: path corners written by the importer
NO_STEP_ATTR = "mg_no_step"        # curve attribute: the imported element had no 'step' key
STEP_LAYER_RE = re.compile(r"^\s*step\s*(\d+)\s*$", re.IGNORECASE)

PLAYER_KINDS = ("offense", "defense")
LINE_KINDS = ("move", "pass", "shoot", "screen", "feint")
KINDS = PLAYER_KINDS + LINE_KINDS

#: kind -> (material name, stroke RGBA, label shown in the UI)
MATERIAL_STYLE: dict[str, tuple[str, tuple[float, float, float, float], str]] = {
    "offense": ("MG Offense", (0.85, 0.08, 0.06, 1.0), "Offense circle"),
    "defense": ("MG Defense", (0.05, 0.25, 0.90, 1.0), "Defense circle"),
    "move": ("MG Move", (0.03, 0.03, 0.03, 1.0), "Move (solid)"),
    "pass": ("MG Pass", (0.03, 0.03, 0.03, 1.0), "Pass (dashed)"),
    "shoot": ("MG Shoot", (0.95, 0.45, 0.0, 1.0), "Shoot (arrow to rim)"),
    "screen": ("MG Screen", (0.35, 0.05, 0.55, 1.0), "Screen (T end)"),
    "feint": ("MG Feint", (0.0, 0.45, 0.15, 1.0), "Feint (zigzag)"),
}

PLAYER_RADIUS = 0.35           # circle drawn by the importer
STROKE_RADIUS = 0.045          # line half-thickness (metres, GP v3 point radius)
SAMPLE_SPACING = 0.08          # importer point spacing along lines
BOARD_Z = 0.012                # the Tactics object floats just above the court lines
PATH_TOLERANCE = 0.06          # RDP tolerance for hand-drawn paths
ZIGZAG_AMPLITUDE = 0.14
ZIGZAG_HALF_WAVE = 0.22
DECOR_MAX_SIZE = 0.8           # a stroke this small near a stroke end is an arrowhead / T bar
SHOOT_MAX_ANGLE = 35.0         # degrees between the shoot stroke and the line to the rim


# --------------------------------------------------------------------------- data classes

@dataclass(frozen=True)
class StrokeRef:
    """Where a stroke lives: the layer name and its index in that layer's current drawing."""

    layer: str
    index: int


@dataclass(frozen=True)
class Problem:
    """One reason a sketch cannot be read, with the stroke to select (if there is one)."""

    message: str
    stroke: StrokeRef | None = None


@dataclass
class RawStroke:
    """A stroke as read from Blender: world xy points plus what the reader needs to know."""

    ref: StrokeRef
    step: int
    kind: str | None
    points: np.ndarray                 # (N, 2) world xy
    cyclic: bool = False
    decor: bool = False
    vertices: np.ndarray | None = None  # (K, 2) flagged corners, or None
    no_step: bool = False               # imported from an element without 'step'


@dataclass
class ReadResult:
    """Outcome of reading the board: the diagram (or None) and every problem found."""

    data: dict[str, Any]
    diagram: Diagram | None
    problems: list[Problem] = field(default_factory=list)
    element_strokes: dict[int, StrokeRef] = field(default_factory=dict)
    player_strokes: dict[str, StrokeRef] = field(default_factory=dict)
    analysis: Any = None     # the engine's DiagramAnalysis when the play was checked

    @property
    def ok(self) -> bool:
        return self.diagram is not None and not self.problems


# --------------------------------------------------------------------------- geometry (numpy)

def polyline_length(points: np.ndarray) -> float:
    """Total length of an (N, 2) polyline."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along a polyline, keeping its corners."""
    return resample_with_corners(points, spacing)[0]


def resample_with_corners(points: np.ndarray, spacing: float) -> tuple[np.ndarray, list[int]]:
    """``resample`` plus the index of each original corner in the result."""
    out, corners = [points[0]], [0]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.extend(a + (b - a) * t)
        corners.append(len(out) - 1)
    return np.asarray(out), corners


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Least-squares (Kasa) circle: (centre, radius, rms residual, angular coverage in degrees)."""
    x, y = points[:, 0], points[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = np.array([-d / 2.0, -e / 2.0])
    radius = float(math.sqrt(max(centre @ centre - f, 0.0)))
    dist = np.linalg.norm(points - centre, axis=1)
    rms = float(np.sqrt(np.mean((dist - radius) ** 2)))
    ang = np.sort(np.arctan2(y - centre[1], x - centre[0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * math.pi]))
    coverage = float(np.degrees(2 * math.pi - gaps.max())) if len(ang) > 1 else 0.0
    return centre, radius, rms, coverage


def _rdp(points: np.ndarray, tol: float) -> list[int]:
    """Indices kept by Ramer-Douglas-Peucker (iterative, endpoints always kept)."""
    keep = {0, len(points) - 1}
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        norm = np.linalg.norm(ab)
        seg = points[i + 1:j] - a
        if norm < 1e-9:
            dist = np.linalg.norm(seg, axis=1)
        else:
            dist = np.abs(ab[0] * seg[:, 1] - ab[1] * seg[:, 0]) / norm
        k = int(np.argmax(dist))
        if dist[k] > tol:
            m = i + 1 + k
            keep.add(m)
            stack.extend([(i, m), (m, j)])
    return sorted(keep)


def _fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares line through points: (point on the line, unit direction)."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    return c, vt[0]


def _intersect(p1, d1, p2, d2) -> np.ndarray | None:
    m = np.column_stack([d1, -d2])
    if abs(np.linalg.det(m)) < 0.05:          # nearly straight (< 3 deg): keep the RDP corner
        return None
    t = np.linalg.solve(m, p2 - p1)
    return p1 + d1 * t[0]


def fit_path(points: np.ndarray, tol: float = PATH_TOLERANCE, trim: float = 0.35) -> np.ndarray:
    """Polyline corners of a hand-drawn path: RDP, then each corner moved to where the line
    fits of its two neighbouring runs meet (so jitter does not move corners)."""
    pts = _dedupe(points)
    if len(pts) < 2:
        return pts
    idx = _rdp(pts, tol)
    corners = pts[idx].copy()
    if len(idx) > 2:
        lines = []
        for i, j in zip(idx[:-1], idx[1:]):
            run = pts[i:j + 1]
            # fit the straight middle of the run: corners are rounded or cut by a hand
            away = np.minimum(np.linalg.norm(run - pts[i], axis=1), np.linalg.norm(run - pts[j], axis=1))
            core = run[away >= trim]
            if len(core) < 3:
                trim = len(run) // 5
                core = run[trim:len(run) - trim] if len(run) - 2 * trim >= 2 else run
            lines.append(_fit_line(core))
        for k in range(1, len(idx) - 1):
            hit = _intersect(*lines[k - 1], *lines[k])
            if hit is not None and np.linalg.norm(hit - corners[k]) < 0.35:
                corners[k] = hit
    return corners


def zigzag_centreline(points: np.ndarray) -> np.ndarray:
    """Centre line of a zigzag: the midpoints of its legs, between its first and last points."""
    pts = _dedupe(points)
    turns = pts[_rdp(pts, ZIGZAG_AMPLITUDE * 0.5)]
    if len(turns) < 5:
        return pts
    # (1/4, 1/2, 1/4) of three successive turns cancels the swing on a straight run
    mids = 0.25 * turns[1:-3] + 0.5 * turns[2:-2] + 0.25 * turns[3:-1]
    return np.vstack([pts[0], mids, pts[-1]])


def _dedupe(points: np.ndarray) -> np.ndarray:
    if len(points) < 2:
        return points
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-4])
    return points[keep]


def zigzag(path: np.ndarray, amplitude: float = ZIGZAG_AMPLITUDE,
           half_wave: float = ZIGZAG_HALF_WAVE) -> tuple[np.ndarray, list[int]]:
    """Zigzag along a polyline, crossing it at every corner; returns (points, corner indices)."""
    out, corners = [path[0]], [0]
    for a, b in zip(path[:-1], path[1:]):
        seg = b - a
        length = float(np.linalg.norm(seg))
        if length < 1e-9:
            continue
        n = max(2, 2 * int(round(length / (2 * half_wave))))
        normal = np.array([-seg[1], seg[0]]) / length
        for k in range(1, n):
            sign = 1.0 if k % 2 else -1.0
            out.append(a + seg * (k / n) + normal * amplitude * sign)
        out.append(b)
        corners.append(len(out) - 1)
    return np.asarray(out), corners


def _arrowhead(tip: np.ndarray, direction: np.ndarray, size: float = 0.32) -> np.ndarray:
    d = direction / max(np.linalg.norm(direction), 1e-9)
    n = np.array([-d[1], d[0]])
    back = tip - d * size
    return np.array([back + n * size * 0.55, tip, back - n * size * 0.55])


def _t_bar(end: np.ndarray, direction: np.ndarray, half: float = 0.32) -> np.ndarray:
    d = direction / max(np.linalg.norm(direction), 1e-9)
    n = np.array([-d[1], d[0]])
    return np.array([end + n * half, end - n * half])


# --------------------------------------------------------------------------- Blender objects

def _material(kind: str) -> bpy.types.Material:
    name, rgba, _ = MATERIAL_STYLE[kind]
    mat = bpy.data.materials.get(name)
    if mat is None or mat.grease_pencil is None:
        mat = bpy.data.materials.new(name)
        bpy.data.materials.create_gpencil_data(mat)
    gpm = mat.grease_pencil
    gpm.color = rgba
    gpm.show_stroke = True
    gpm.show_fill = kind in PLAYER_KINDS          # circles get a light team-coloured disc
    if gpm.show_fill:
        gpm.fill_color = (rgba[0], rgba[1], rgba[2], 0.3)
    mat.diffuse_color = rgba
    mat[KIND_PROP] = kind
    return mat


def material_kind(mat) -> str | None:
    """The element kind a material draws: its ``mg_kind`` property, else its name."""
    if mat is None:
        return None
    kind = mat.get(KIND_PROP)
    if kind in KINDS:
        return kind
    low = mat.name.lower()
    for k in KINDS:
        if k in low:
            return k
    return None


def tactics_object(scene: bpy.types.Scene | None = None):
    """The board's Grease Pencil object, or None."""
    obj = bpy.data.objects.get(OBJECT_NAME)
    return obj if obj is not None and obj.type == 'GREASEPENCIL' else None


def ensure_tactics_object(scene: bpy.types.Scene | None = None):
    """Create (or complete) the "Tactics" GP object: materials, "Step 1", pass dashes."""
    scene = scene or bpy.context.scene
    obj = tactics_object(scene)
    coll = bpy.data.collections.get(COLLECTION_NAME)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION_NAME)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    if obj is None:
        gp = compat.grease_pencils().new(OBJECT_NAME)
        obj = bpy.data.objects.new(OBJECT_NAME, gp)
        obj.location = (0.0, 0.0, BOARD_Z)
        coll.objects.link(obj)
    gp = obj.data
    for kind in KINDS:
        mat = _material(kind)
        if mat.name not in [m.name for m in gp.materials if m is not None]:
            gp.materials.append(mat)
    if not any(STEP_LAYER_RE.match(layer.name) for layer in gp.layers):
        ensure_step_layer(obj, 1)
    if not any(m.type == 'GREASE_PENCIL_DASH' for m in obj.modifiers):
        # dash lengths count points: resample passes first so a fast or slow hand (sparse or
        # dense points) gets the same 32 cm dashes and 24 cm gaps
        even = obj.modifiers.new("Pass spacing", 'GREASE_PENCIL_SIMPLIFY')
        even.mode = 'SAMPLE'
        even.length = SAMPLE_SPACING
        even.material_filter = _material("pass")
        dash = obj.modifiers.new("Pass dashes", 'GREASE_PENCIL_DASH')
        dash.material_filter = _material("pass")
        if len(dash.segments):
            dash.segments[0].dash = 4
            dash.segments[0].gap = 3
    return obj


def material_slot(obj, kind: str) -> int:
    """Index of the kind's material in the object's material slots."""
    for i, mat in enumerate(obj.data.materials):
        if material_kind(mat) == kind:
            return i
    obj.data.materials.append(_material(kind))
    return len(obj.data.materials) - 1


def ensure_step_layer(obj, step: int):
    """The layer "Step k" (created with a drawing at the scene's current frame)."""
    gp = obj.data
    for layer in gp.layers:
        m = STEP_LAYER_RE.match(layer.name)
        if m and int(m.group(1)) == step:
            return layer
    layer = gp.layers.new(f"Step {step}", set_active=False)
    frame_no = bpy.context.scene.frame_current if bpy.context.scene else 1
    layer.frames.new(frame_no)
    return layer


def step_layers(obj) -> list[tuple[int, Any]]:
    """(step number, layer) for every "Step k" layer, in step order."""
    out = []
    for layer in obj.data.layers:
        m = STEP_LAYER_RE.match(layer.name)
        if m:
            out.append((int(m.group(1)), layer))
    return sorted(out, key=lambda t: t[0])


def world_matrix(obj) -> np.ndarray:
    """The object's world matrix from its own transform chain (``matrix_world`` lags behind
    until the depsgraph updates, e.g. right after a script created or moved the object)."""
    m = np.array(obj.matrix_basis)
    if obj.parent is not None:
        m = world_matrix(obj.parent) @ np.array(obj.matrix_parent_inverse) @ m
    return m


def _drawing(layer):
    frame = layer.current_frame()
    if frame is None and len(layer.frames):
        frame = layer.frames[0]
    return frame.drawing if frame is not None else None


def _int_attr(drawing, name: str, domain: str):
    attr = drawing.attributes.get(name)
    if attr is None:
        return None
    if attr.domain != domain:
        return None
    vals = np.zeros(len(attr.data), dtype=np.int32)
    attr.data.foreach_get("value", vals)
    return vals


def read_strokes(obj) -> list[RawStroke]:
    """Every stroke on the "Step k" layers, in reading order (steps, then drawing order)."""
    strokes: list[RawStroke] = []
    mats = list(obj.data.materials)
    obj_matrix = world_matrix(obj)
    for step, layer in step_layers(obj):
        drawing = _drawing(layer)
        if drawing is None or len(drawing.strokes) == 0:
            continue
        matrix = obj_matrix @ np.array(layer.matrix_local)
        pos_attr = drawing.attributes["position"]
        pos = np.zeros(len(pos_attr.data) * 3, dtype=np.float64)
        pos_attr.data.foreach_get("vector", pos)
        pos = pos.reshape(-1, 3)
        world = pos @ matrix[:3, :3].T + matrix[:3, 3]
        offsets = np.zeros(len(drawing.curve_offsets), dtype=np.int64)
        drawing.curve_offsets.foreach_get("value", offsets)
        decor = _int_attr(drawing, DECOR_ATTR, 'CURVE')
        no_step = _int_attr(drawing, NO_STEP_ATTR, 'CURVE')
        vertex = _int_attr(drawing, VERTEX_ATTR, 'POINT')
        for i, stroke in enumerate(drawing.strokes):
            a, b = int(offsets[i]), int(offsets[i + 1])
            mi = stroke.material_index
            kind = material_kind(mats[mi]) if 0 <= mi < len(mats) else None
            flagged = None
            if vertex is not None:
                sel = np.nonzero(vertex[a:b])[0]
                if len(sel) >= 2 and sel[0] == 0 and sel[-1] == b - a - 1:
                    flagged = world[a:b][sel, :2].copy()
            strokes.append(RawStroke(
                ref=StrokeRef(layer.name, i), step=step, kind=kind,
                points=world[a:b, :2].copy(), cyclic=bool(stroke.cyclic),
                decor=bool(decor[i]) if decor is not None else False, vertices=flagged,
                no_step=bool(no_step[i]) if no_step is not None else False))
    return strokes


def _labels(scene: bpy.types.Scene | None = None) -> list[tuple[str, np.ndarray, Any]]:
    """(text, world xy, object) of every text object in the scene: a text lying on a circle
    names that player (``draw_diagram`` writes them; a coach may add them with Add > Text)."""
    scene = scene or bpy.context.scene
    out = []
    for obj in scene.objects:
        if obj.type != 'FONT':
            continue
        out.append((obj.data.body.strip(), world_matrix(obj)[:2, 3].copy(), obj))
    return out


# --------------------------------------------------------------------------- strokes -> diagram

def _reading_order_key(at: np.ndarray) -> tuple[float, float]:
    # top camera: basket at the top (small y first), +x on the left (large x first)
    return (round(float(at[1]) / 0.5), -float(at[0]))


def _nearest(positions: dict[str, np.ndarray], point: np.ndarray,
             among: list[str] | None = None, exclude: str | None = None) -> tuple[str | None, float]:
    best, best_d = None, math.inf
    for pid, at in positions.items():
        if pid == exclude or (among is not None and pid not in among):
            continue
        d = float(np.linalg.norm(at - point))
        if d < best_d:
            best, best_d = pid, d
    return best, best_d


def _round(p) -> list[float]:
    return [round(float(p[0]), 3), round(float(p[1]), 3)]


def _is_decoration(stroke: RawStroke, previous: dict[str, tuple[np.ndarray, np.ndarray]]) -> bool:
    """Is this small stroke the arrowhead or T bar of the previous stroke of its kind?

    It must be small and lie at that stroke's end, and either pass the end in its middle (a
    V arrowhead, a T bar) or run back from the end (one barb of a two-stroke arrowhead). A
    short stroke that *starts* at the end and goes on is a real continuation, not decoration.
    """
    if stroke.decor:
        return True
    last = previous.get(stroke.kind) if stroke.kind else None
    if last is None or len(stroke.points) < 2:
        return False
    end, direction = last
    pts = stroke.points
    if np.ptp(pts, axis=0).max() > DECOR_MAX_SIZE:
        return False
    dist = np.linalg.norm(pts - end, axis=1)
    if dist.max() > DECOR_MAX_SIZE or dist.min() > 0.25:
        return False
    k = int(np.argmin(dist))
    if 0.15 * (len(pts) - 1) < k < 0.85 * (len(pts) - 1):
        return True                                    # V or T centred on the end
    tail = pts[-1] - pts[0] if k == 0 or k <= 0.15 * (len(pts) - 1) else pts[0] - pts[-1]
    norm = np.linalg.norm(tail) * np.linalg.norm(direction)
    return bool(norm > 0 and float(tail @ direction) / norm < -0.35)   # runs back: a barb


def _end_direction(points: np.ndarray) -> np.ndarray:
    """Direction of a stroke's last ~30 cm."""
    back = points[-1] - points
    far = np.nonzero(np.linalg.norm(back, axis=1) > 0.3)[0]
    ref = points[far[-1]] if len(far) else points[0]
    return points[-1] - ref


def strokes_to_dict(strokes: list[RawStroke], labels, *, name: str = "",
                    use_steps: bool | None = None) -> tuple[dict, list[Problem], dict, dict]:
    """The ``diagram@1`` dict a set of strokes means, plus reader problems and stroke maps."""
    problems: list[Problem] = []
    circles: list[tuple[RawStroke, np.ndarray]] = []
    lines: list[RawStroke] = []
    for s in strokes:
        if s.kind is None:
            problems.append(Problem(f"{s.ref.layer}, stroke {s.ref.index}: its material is not "
                                    f"one of the tactics materials; fix: redraw it with a "
                                    f"Tactics button (or give the material an '{KIND_PROP}')", s.ref))
        elif s.kind in PLAYER_KINDS:
            if s.decor:
                continue
            if len(s.points) < 5:
                problems.append(Problem(f"{s.ref.layer}, stroke {s.ref.index}: a {s.kind} circle "
                                        f"needs more points; fix: draw the circle again", s.ref))
                continue
            centre, radius, rms, coverage = fit_circle(s.points)
            if not (0.1 <= radius <= 1.5) or rms > 0.35 * radius or coverage < 240.0:
                problems.append(Problem(
                    f"{s.ref.layer}, stroke {s.ref.index}: this {s.kind} stroke is not a player "
                    f"circle (radius {radius:.2f} m, covers {coverage:.0f} deg); fix: draw a "
                    f"closed circle of about 0.3-1 m radius", s.ref))
                continue
            circles.append((s, centre))
        else:
            lines.append(s)

    # ids: labels first, then reading order per team
    label_list = list(labels)
    taken: set[str] = set()
    ids: dict[int, str] = {}
    meta: dict[int, Any] = {}
    id_re = re.compile(r"^[A-Za-z0-9_-]{1,16}$")
    pairs = sorted((float(np.linalg.norm(centre - at)), k, j)
                   for j, (text, at, _) in enumerate(label_list) if id_re.match(text)
                   for k, (_, centre) in enumerate(circles))
    used_labels: set[int] = set()
    for dist, k, j in pairs:                  # closest label-circle pairs first
        text, _, label_obj = label_list[j]
        if dist > 1.2 or k in ids or j in used_labels or text in taken:
            continue
        ids[k], meta[k] = text, label_obj
        used_labels.add(j)
        taken.add(text)
    for team, prefix in (("offense", "A"), ("defense", "D")):
        rest = [k for k, (s, c) in enumerate(circles) if s.kind == team and k not in ids]
        rest.sort(key=lambda k: _reading_order_key(circles[k][1]))
        n = 1
        for k in rest:
            while f"{prefix}{n}" in taken:
                n += 1
            ids[k] = f"{prefix}{n}"
            taken.add(ids[k])
    player_strokes: dict[str, StrokeRef] = {}
    positions: dict[str, np.ndarray] = {}
    teams: dict[str, str] = {}
    players: list[dict] = []
    for k, (s, centre) in enumerate(circles):
        pid = ids[k]
        player_strokes[pid] = s.ref
        positions[pid] = centre
        teams[pid] = s.kind
        players.append({"id": pid, "team": s.kind, "at": _round(centre)})
    offense = [p for p, t in teams.items() if t == "offense"]
    defense = [p for p, t in teams.items() if t == "defense"]
    for k, entry in enumerate(players):
        label_obj = meta.get(k)
        if label_obj is not None and FACING_PROP in label_obj:
            entry["facing"] = float(label_obj[FACING_PROP])
        if entry["team"] != "defense":
            continue
        if label_obj is not None and MARKS_PROP in label_obj:
            if label_obj[MARKS_PROP]:
                entry["marks"] = str(label_obj[MARKS_PROP])
        else:
            near, _ = _nearest(positions, positions[entry["id"]], among=offense)
            if near is not None:
                entry["marks"] = near

    if use_steps is None:
        use_steps = len({s.step for s in lines}) > 1
    elements: list[dict] = []
    element_strokes: dict[int, StrokeRef] = {}
    last_end: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for s in lines:
        if _is_decoration(s, last_end):
            continue
        if len(s.points) < 2 or polyline_length(s.points) < 0.2:
            problems.append(Problem(f"{s.ref.layer}, stroke {s.ref.index}: this {s.kind} stroke "
                                    f"is too short to read; fix: draw it longer or delete it", s.ref))
            continue
        where = f"{s.ref.layer}, stroke {s.ref.index} ({s.kind})"
        start, end = s.points[0], s.points[-1]
        item: dict[str, Any] = {"type": s.kind}
        if not positions:
            problems.append(Problem(f"{where}: there are no player circles to attach it to; fix: "
                                    f"draw the players first", s.ref))
            continue
        if s.kind in ("move", "screen", "feint"):
            if s.vertices is not None:
                path = s.vertices
            else:
                if s.kind == "feint":     # the swing blurs ~2 half waves around a corner
                    path = fit_path(zigzag_centreline(s.points), tol=0.10, trim=2.5 * ZIGZAG_HALF_WAVE)
                else:
                    path = fit_path(s.points)
            pid, _ = _nearest(positions, path[0])
            item["player"] = pid
            item["path"] = [_round(p) for p in path]
            if s.kind == "screen":
                target, dist = _nearest(positions, path[-1], among=defense)
                if target is None:
                    problems.append(Problem(f"{where}: a screen needs a defender near its T end; "
                                            f"fix: draw the defender (blue circle) or end the "
                                            f"screen at one", s.ref))
                    continue
                item["on"] = target
            positions[pid] = np.asarray(path[-1], float)
            last_end[s.kind] = (s.points[-1], _end_direction(s.points))
        elif s.kind == "pass":
            passer, _ = _nearest(positions, start, among=offense or None)
            receiver, _ = _nearest(positions, end, among=offense or None, exclude=passer)
            if receiver is None:
                problems.append(Problem(f"{where}: nobody near the end of the pass; fix: end it "
                                        f"on the receiver's circle", s.ref))
                continue
            item = {"type": "pass", "from": passer, "to": receiver}
            last_end[s.kind] = (end, _end_direction(s.points))
        elif s.kind == "shoot":
            pid, _ = _nearest(positions, start)
            shooter, d_off = _nearest(positions, start, among=offense)
            if shooter is not None and d_off < 1.0:      # a guard standing close is not the shooter
                pid = shooter
            rim = np.array(court_spec.RIM_POSITION[:2])
            to_rim, drawn = rim - start, end - start
            cosang = float(to_rim @ drawn) / max(np.linalg.norm(to_rim) * np.linalg.norm(drawn), 1e-9)
            angle = math.degrees(math.acos(max(-1.0, min(1.0, cosang))))
            if angle > SHOOT_MAX_ANGLE and np.linalg.norm(to_rim) > 0.5:
                problems.append(Problem(f"{where}: a shoot arrow must point at the rim (it is "
                                        f"{angle:.0f} deg off); fix: draw it from the shooter "
                                        f"toward the basket", s.ref))
                continue
            item["player"] = pid
            last_end[s.kind] = (end, _end_direction(s.points))
        if use_steps and not s.no_step:
            item["step"] = s.step
        element_strokes[len(elements)] = s.ref
        elements.append(item)
    data = {"format": FORMAT, "name": name, "court": court_spec.COURT_ID,
            "players": players, "elements": elements}
    return data, problems, element_strokes, player_strokes


_ELEMENT_RE = re.compile(r"element (\d+)")
_PLAYER_RE = re.compile(r"player '([A-Za-z0-9_-]+)'")


def _stroke_for_message(message: str, element_strokes, player_strokes) -> StrokeRef | None:
    m = _ELEMENT_RE.search(message)
    if m and int(m.group(1)) in element_strokes:
        return element_strokes[int(m.group(1))]
    m = _PLAYER_RE.search(message)
    if m and m.group(1) in player_strokes:
        return player_strokes[m.group(1)]
    for pid, ref in player_strokes.items():
        if re.search(rf"\b{re.escape(pid)}\b", message):
            return ref
    return None


def check_play(diagram: Diagram, grammar: Any) -> tuple[Any, list[str]]:
    """(DiagramAnalysis or None, feasibility problems) from the engine: ball holder, time
    order, role patterns against the grammar."""
    from ..motion_grammar_addon.errors import MotionGrammarError
    from ..motion_grammar_addon.tactics import analyse

    try:
        return analyse(diagram, grammar), []
    except DiagramError as exc:
        return None, exc.problems or [str(exc)]
    except (MotionGrammarError, ImportError) as exc:   # grammar not loadable: check the rest
        log.warning("grammar %r unavailable (%s); checked without it", grammar, exc)
        try:
            return analyse(diagram, None), []
        except DiagramError as exc2:
            return None, exc2.problems or [str(exc2)]


def read_diagram(obj=None, *, grammar: Any = "basketball", check: bool = True,
                 scene: bpy.types.Scene | None = None) -> ReadResult:
    """Read the Tactics board into a validated ``Diagram``. Never changes the scene."""
    scene = scene or bpy.context.scene
    obj = obj or tactics_object(scene)
    if obj is None:
        return ReadResult({}, None, [Problem("there is no Tactics board; fix: press New court "
                                             "and draw, or Import diagram")])
    strokes = read_strokes(obj)
    data, problems, element_strokes, player_strokes = strokes_to_dict(
        strokes, _labels(scene), name=str(obj.get(NAME_PROP, "")),
        use_steps=True if obj.get(STEPS_PROP) else None)
    result = ReadResult(data, None, problems, element_strokes, player_strokes)
    if problems:
        return result
    try:
        diagram = load_diagram(data)
    except DiagramError as exc:
        for msg in exc.problems or [str(exc)]:
            result.problems.append(Problem(msg, _stroke_for_message(msg, element_strokes, player_strokes)))
        return result
    if check:
        result.analysis, messages = check_play(diagram, grammar)
        for msg in messages:
            result.problems.append(Problem(msg, _stroke_for_message(msg, element_strokes, player_strokes)))
        if result.problems:
            return result
    result.diagram = diagram
    return result


# --------------------------------------------------------------------------- diagram -> strokes

def _ensure_attr(drawing, name: str, domain: str):
    attr = drawing.attributes.get(name)
    if attr is None:
        attr = drawing.attributes.new(name, 'INT', domain)
    return attr


def _add_stroke(drawing, points: np.ndarray, material_index: int, *, cyclic: bool = False,
                decor: bool = False, corners: list[int] | None = None, z: float = 0.0,
                no_step: bool = False) -> None:
    drawing.add_strokes([len(points)])
    i = len(drawing.strokes) - 1
    stroke = drawing.strokes[i]
    stroke.material_index = material_index
    stroke.cyclic = cyclic
    for p, xy in zip(stroke.points, points):
        p.position = (float(xy[0]), float(xy[1]), z)
        p.radius = STROKE_RADIUS
        p.opacity = 1.0
    if decor:
        _ensure_attr(drawing, DECOR_ATTR, 'CURVE').data[i].value = 1
    if no_step:
        _ensure_attr(drawing, NO_STEP_ATTR, 'CURVE').data[i].value = 1
    if corners is not None:
        attr = _ensure_attr(drawing, VERTEX_ATTR, 'POINT')
        offsets = np.zeros(len(drawing.curve_offsets), dtype=np.int64)
        drawing.curve_offsets.foreach_get("value", offsets)
        base = int(offsets[i])
        for c in corners:
            attr.data[base + c].value = 1


def clear_board(obj) -> None:
    """Remove every stroke of the board's step layers and the player labels."""
    gp = obj.data
    for _, layer in step_layers(obj):
        gp.layers.remove(layer)
    for label_obj in [o for o in bpy.data.objects if o.type == 'FONT' and o.get(LABEL_PROP)]:
        data = label_obj.data
        bpy.data.objects.remove(label_obj, do_unlink=True)
        if data.users == 0:
            bpy.data.curves.remove(data)


def _label(coll, pid: str, at, marks: str | None, facing: float | None, has_marks: bool):
    """A text object on the player's circle: the id, plus 'marks'/'facing' as properties."""
    curve = bpy.data.curves.new(f"Label {pid}", 'FONT')
    curve.body = pid
    curve.align_x, curve.align_y = 'CENTER', 'CENTER'
    curve.size = 0.34
    mat = bpy.data.materials.get("MG Label") or bpy.data.materials.new("MG Label")
    mat.diffuse_color = (0.02, 0.02, 0.02, 1.0)
    curve.materials.append(mat)
    obj = bpy.data.objects.new(f"Label {pid}", curve)
    obj.location = (float(at[0]), float(at[1]), BOARD_Z + 0.002)
    obj.rotation_euler = (0.0, 0.0, math.pi)   # upright in the top camera (basket at the top)
    obj[LABEL_PROP] = True
    if has_marks:                 # "" keeps "not given" (the spec default) through a round trip
        obj[MARKS_PROP] = marks or ""
    if facing is not None:
        obj[FACING_PROP] = float(facing)
    coll.objects.link(obj)
    return obj


def draw_diagram(diagram: Diagram, scene: bpy.types.Scene | None = None):
    """Draw a validated diagram on the Tactics board (replacing what was drawn)."""
    scene = scene or bpy.context.scene
    obj = ensure_tactics_object(scene)
    clear_board(obj)
    coll = bpy.data.collections[COLLECTION_NAME]
    obj[NAME_PROP] = diagram.name
    steps = sorted({e.step for e in diagram.elements if e.step is not None})
    obj[STEPS_PROP] = bool(steps)
    inv = np.linalg.inv(world_matrix(obj))

    def local(points: np.ndarray) -> np.ndarray:
        p3 = np.column_stack([points, np.full(len(points), BOARD_Z)])
        return (p3 @ inv[:3, :3].T + inv[:3, 3])[:, :2]

    positions = {p.id: np.array(p.at, float) for p in diagram.players}
    layer1 = ensure_step_layer(obj, 1)
    d1 = _drawing(layer1)
    ang = np.linspace(0.0, 2 * math.pi, 40, endpoint=False)
    circle = np.column_stack([np.cos(ang), np.sin(ang)]) * PLAYER_RADIUS
    for p in diagram.players:
        _add_stroke(d1, local(circle + positions[p.id]), material_slot(obj, p.team), cyclic=True)
        _label(coll, p.id, p.at, p.marks, p.facing, has_marks=p.team == "defense")
    current_step = 1
    for e in diagram.elements:
        if e.step is not None:
            current_step = e.step
        layer = ensure_step_layer(obj, current_step)
        drawing = _drawing(layer)
        slot = material_slot(obj, e.type)
        mixed = bool(steps) and e.step is None     # keep "no step" in a stepped diagram
        if e.type in ("move", "screen", "feint"):
            path = np.asarray(e.path, float)
            if e.type == "feint":
                pts, corners = zigzag(path)
            else:
                pts, corners = resample_with_corners(path, SAMPLE_SPACING)
            _add_stroke(drawing, local(pts), slot, corners=corners, no_step=mixed)
            direction = path[-1] - path[-2]
            deco = _t_bar(path[-1], direction) if e.type == "screen" else _arrowhead(path[-1], direction)
            _add_stroke(drawing, local(deco), slot, decor=True)
            positions[e.player] = path[-1]
        elif e.type == "pass":
            a, b = positions[e.player], positions[e.to]
            d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            start, tip = a + d * PLAYER_RADIUS * 1.2, b - d * PLAYER_RADIUS * 1.2
            _add_stroke(drawing, local(resample(np.array([start, tip]), SAMPLE_SPACING)), slot,
                        no_step=mixed)
            _add_stroke(drawing, local(_arrowhead(tip, d)), slot, decor=True)
        elif e.type == "shoot":
            a = positions[e.player]
            rim = np.array(court_spec.RIM_POSITION[:2])
            d = (rim - a) / max(np.linalg.norm(rim - a), 1e-9)
            length = max(np.linalg.norm(rim - a) - 0.35, PLAYER_RADIUS * 1.2 + 0.3)
            start, tip = a + d * PLAYER_RADIUS * 1.2, a + d * length
            _add_stroke(drawing, local(resample(np.array([start, tip]), SAMPLE_SPACING)), slot,
                        no_step=mixed)
            _add_stroke(drawing, local(_arrowhead(tip, d)), slot, decor=True)
    for _, layer in step_layers(obj):
        obj.data.layers.active = layer
        break
    return obj


# --------------------------------------------------------------------------- selection / drawing

def _find_stroke(obj, ref: StrokeRef):
    layer = next((layer for layer in obj.data.layers if layer.name == ref.layer), None)
    if layer is None:
        return None, None
    drawing = _drawing(layer)
    if drawing is None or not (0 <= ref.index < len(drawing.strokes)):
        return layer, None
    return layer, drawing.strokes[ref.index]


def select_stroke(obj, ref: StrokeRef) -> bool:
    """Select only the referenced stroke and make its layer active; False if it is gone."""
    layer, stroke = _find_stroke(obj, ref)
    if stroke is None:
        return False
    for _, other in step_layers(obj):
        drawing = _drawing(other)
        if drawing is None:
            continue
        for s in drawing.strokes:
            s.select = False
    stroke.select = True
    obj.data.layers.active = layer
    return True


def selected_strokes(obj) -> list[StrokeRef]:
    out = []
    for _, layer in step_layers(obj):
        drawing = _drawing(layer)
        if drawing is None:
            continue
        out.extend(StrokeRef(layer.name, i) for i, s in enumerate(drawing.strokes) if s.select)
    return out


def prepare_drawing(context, kind: str, step: int) -> Any:
    """Make ``kind``'s material and layer "Step k" active, ready for the GP draw tool.

    Returns the Tactics object. The caller (operator) switches to Draw mode when there is a
    user interface; in background mode this only sets the state.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown tactics kind {kind!r}; use one of {', '.join(KINDS)}")
    scene = context.scene
    obj = ensure_tactics_object(scene)
    layer = ensure_step_layer(obj, max(1, int(step)))
    obj.data.layers.active = layer
    obj.active_material_index = material_slot(obj, kind)
    view_layer = context.view_layer
    if obj.name in view_layer.objects:
        for other in view_layer.objects:
            if other.select_get() and other != obj:
                other.select_set(False)
        obj.select_set(True)
        view_layer.objects.active = obj
    ts = scene.tool_settings
    if hasattr(ts, "gpencil_stroke_placement_view3d"):
        ts.gpencil_stroke_placement_view3d = 'ORIGIN'     # on the board's plane
    if hasattr(ts, "gpencil_sculpt") and hasattr(ts.gpencil_sculpt, "lock_axis"):
        ts.gpencil_sculpt.lock_axis = 'AXIS_Z'            # drawing plane: the floor (X-Y)
    return obj
