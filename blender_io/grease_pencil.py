"""The "Tactics" Grease Pencil v3 board: strokes <-> the engine's diagram model.

A coach draws with the ordinary Grease Pencil tools; the *material* of a stroke says what it
is (offense circle, defense circle, move, pass, shoot, screen, feint) and the *layer* says the
phase ("Step 1", "Step 2", ...). ``read_diagram`` reads the strokes into the engine's
``tactics.sketch.RawStroke`` records, which ``tactics.sketch.strokes_to_dict`` turns into a
``diagram@1`` dict (fitting, ids, attaching strokes to players: no bpy, tested in the engine
suite); the engine's own validator then makes the ``Diagram``, so a sketch and a JSON file
meet in one model and get the same messages. ``draw_diagram`` writes the strokes of
``tactics.sketch.diagram_strokes``.

Strokes written by ``draw_diagram`` also flag their path corners (point attribute
``mg_vertex``), so JSON -> strokes -> JSON is exact even for nearly straight polylines; a
stroke without flags (hand drawn) is fitted. Nothing here changes the scene while reading:
problems come back as ``Problem`` records and ``ReadResult.stroke_of`` names the stroke
(layer name + stroke index) each is about, so the panel can select it.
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
from ..motion_grammar_addon.problems import Problem
from ..motion_grammar_addon.tactics import sketch
from ..motion_grammar_addon.tactics.model import Diagram
from ..motion_grammar_addon.tactics.sketch import KINDS, PLAYER_KINDS, RawStroke, StrokeRef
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

STROKE_RADIUS = 0.045          # line half-thickness (metres, GP v3 point radius)
BOARD_Z = 0.012                # the Tactics object floats just above the court lines


@dataclass
class ReadResult:
    """Outcome of reading the board: the diagram (or None) and every problem found."""

    data: dict[str, Any]
    diagram: Diagram | None
    problems: list[Problem] = field(default_factory=list)
    reading: sketch.SketchReading | None = None
    analysis: Any = None     # the engine's DiagramAnalysis when the play was checked

    @property
    def ok(self) -> bool:
        return self.diagram is not None and not self.problems

    @property
    def element_strokes(self) -> dict[int, StrokeRef]:
        return self.reading.element_strokes if self.reading is not None else {}

    @property
    def player_strokes(self) -> dict[str, StrokeRef]:
        return self.reading.player_strokes if self.reading is not None else {}

    def stroke_of(self, problem: Problem) -> StrokeRef | None:
        """The stroke a problem is about (to select it), or None."""
        return self.reading.stroke_of(problem) if self.reading is not None else None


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
        even.length = sketch.SAMPLE_SPACING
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


def _labels(scene: bpy.types.Scene | None = None) -> list[sketch.Label]:
    """Every text object in the scene as a sketch label: a text lying on a circle names that
    player (``draw_diagram`` writes them; a coach may add them with Add > Text)."""
    scene = scene or bpy.context.scene
    out = []
    for obj in scene.objects:
        if obj.type != 'FONT':
            continue
        at = world_matrix(obj)[:2, 3]
        out.append(sketch.Label(
            obj.data.body.strip(), (float(at[0]), float(at[1])),
            marks=str(obj[MARKS_PROP]) if MARKS_PROP in obj else None,
            facing=float(obj[FACING_PROP]) if FACING_PROP in obj else None))
    return out


# --------------------------------------------------------------------------- strokes -> diagram

def check_play(diagram: Diagram, grammar: Any) -> tuple[Any, list[Problem]]:
    """(DiagramAnalysis or None, feasibility problems) from the engine: ball holder, time
    order, role patterns against the grammar."""
    from ..motion_grammar_addon.errors import MotionGrammarError
    from ..motion_grammar_addon.tactics import analyse

    try:
        return analyse(diagram, grammar), []
    except DiagramError as exc:
        return None, _problems_of(exc)
    except (MotionGrammarError, ImportError) as exc:   # grammar not loadable: check the rest
        log.warning("grammar %r unavailable (%s); checked without it", grammar, exc)
        try:
            return analyse(diagram, None), []
        except DiagramError as exc2:
            return None, _problems_of(exc2)


def _problems_of(exc: DiagramError) -> list[Problem]:
    return list(exc.problems) or [Problem(exc.message, exc.hint, where=exc.where)]


def read_diagram(obj=None, *, grammar: Any = "basketball", check: bool = True,
                 scene: bpy.types.Scene | None = None) -> ReadResult:
    """Read the Tactics board into a validated ``Diagram``. Never changes the scene."""
    scene = scene or bpy.context.scene
    obj = obj or tactics_object(scene)
    if obj is None:
        return ReadResult({}, None, [Problem("there is no Tactics board",
                                             "press New court and draw, or Import diagram")])
    reading = sketch.strokes_to_dict(read_strokes(obj), _labels(scene),
                                     name=str(obj.get(NAME_PROP, "")),
                                     use_steps=True if obj.get(STEPS_PROP) else None)
    result = ReadResult(reading.data, None, list(reading.problems), reading)
    if result.problems:
        return result
    try:
        diagram = load_diagram(reading.data)
    except DiagramError as exc:
        result.problems.extend(_problems_of(exc))
        return result
    if check:
        result.analysis, problems = check_play(diagram, grammar)
        result.problems.extend(problems)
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


LABEL_MATERIAL = "MG Label"      # near black in the viewport and in renders (4.5 and 5.0)


def _label(coll, label: sketch.Label):
    """A text object on the player's circle: the id, plus 'marks'/'facing' as properties."""
    pid, at = label.text, label.at
    curve = bpy.data.curves.new(f"Label {pid}", 'FONT')
    curve.body = pid
    curve.align_x, curve.align_y = 'CENTER', 'CENTER'
    curve.size = 0.34
    curve.materials.append(compat.surface_material(LABEL_MATERIAL, (0.02, 0.02, 0.02, 1.0)))
    obj = bpy.data.objects.new(f"Label {pid}", curve)
    obj.location = (float(at[0]), float(at[1]), BOARD_Z + 0.002)
    obj.rotation_euler = (0.0, 0.0, math.pi)   # upright in the top camera (basket at the top)
    obj[LABEL_PROP] = True
    if label.marks is not None:   # "" keeps "not given" (the spec default) through a round trip
        obj[MARKS_PROP] = label.marks
    if label.facing is not None:
        obj[FACING_PROP] = float(label.facing)
    coll.objects.link(obj)
    return obj


def draw_diagram(diagram: Diagram, scene: bpy.types.Scene | None = None):
    """Draw a validated diagram on the Tactics board (replacing what was drawn): the strokes
    and labels of ``tactics.sketch.diagram_strokes`` / ``diagram_labels``."""
    scene = scene or bpy.context.scene
    obj = ensure_tactics_object(scene)
    clear_board(obj)
    coll = bpy.data.collections[COLLECTION_NAME]
    obj[NAME_PROP] = diagram.name
    obj[STEPS_PROP] = any(e.step is not None for e in diagram.elements)
    inv = np.linalg.inv(world_matrix(obj))

    def local(points: np.ndarray) -> np.ndarray:
        p3 = np.column_stack([points, np.full(len(points), BOARD_Z)])
        return (p3 @ inv[:3, :3].T + inv[:3, 3])[:, :2]

    ensure_step_layer(obj, 1)
    for stroke in sketch.diagram_strokes(diagram):
        drawing = _drawing(ensure_step_layer(obj, stroke.step))
        _add_stroke(drawing, local(stroke.points), material_slot(obj, stroke.kind),
                    cyclic=stroke.cyclic, decor=stroke.decor,
                    corners=list(stroke.corners) if stroke.corners is not None else None,
                    no_step=stroke.no_step)
    for label in sketch.diagram_labels(diagram):
        _label(coll, label)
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
