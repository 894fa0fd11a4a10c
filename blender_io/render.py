"""Render settings and output for plays: Workbench / EEVEE / Cycles, PNG frames and MP4.

Engines by short name (``workbench``, ``eevee``, ``cycles``); the EEVEE id differs between
4.5 and 5.0 (``compat.eevee_engine_id``), and 5.0 needs ``media_type = 'VIDEO'`` before
``FFMPEG`` (``compat.set_video_output``). The camera is the court's broadcast camera when
there is one; ``frame_play`` adds a camera that keeps the whole play in view (used by
``play.build_play``), read from the plan's ``SceneMotion`` like every other writer.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from . import compat

log = logging.getLogger(__name__)

ENGINES = ("workbench", "eevee", "cycles")
PLAY_CAMERA = "MG Play Camera"


@dataclass(frozen=True)
class RenderOptions:
    engine: str = "workbench"
    resolution: tuple[int, int] = (640, 360)
    samples: int | None = None     # None: 16 for Cycles/EEVEE, FXAA for Workbench
    frame_step: int = 1


def engine_id(name: str) -> str:
    name = name.lower()
    if name not in ENGINES:
        raise ValueError(f"unknown render engine {name!r}; use one of {', '.join(ENGINES)}")
    return {"workbench": "BLENDER_WORKBENCH", "cycles": "CYCLES"}.get(name) or compat.eevee_engine_id()


def workbench_aa(samples: int | None) -> str:
    """Workbench anti-aliasing for a sample count: FXAA (fast) unless more were asked for."""
    if samples is None or samples <= 1:
        return 'FXAA'
    return min(('5', '8', '11', '16', '32'), key=lambda v: abs(int(v) - samples))


def parse_resolution(text: str) -> tuple[int, int]:
    """'640x360' -> (640, 360); ValueError with the expected form otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"resolution {text!r} must look like 640x360") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"resolution {text!r} out of range (16..8192 per side)")
    return w, h


def configure(scene, options: RenderOptions) -> None:
    """Engine, resolution, samples and shading that make a play readable."""
    r = scene.render
    r.engine = engine_id(options.engine)
    r.resolution_x, r.resolution_y = options.resolution
    r.resolution_percentage = 100
    r.frame_map_old = r.frame_map_new = 100
    scene.frame_step = max(1, int(options.frame_step))
    if r.engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light = 'STUDIO'
        shading.color_type = 'MATERIAL'
        shading.show_shadows = True
        shading.show_cavity = False
        scene.display.render_aa = workbench_aa(options.samples)
    elif r.engine == "CYCLES":
        scene.cycles.samples = max(1, int(options.samples or 16))
        scene.cycles.device = 'CPU'
        scene.cycles.use_denoising = False
        if hasattr(scene.cycles, "use_adaptive_sampling"):
            scene.cycles.use_adaptive_sampling = False
    else:
        eevee = scene.eevee
        if hasattr(eevee, "taa_render_samples"):
            eevee.taa_render_samples = max(1, int(options.samples or 16))
    ensure_camera(scene)


def _play_bounds(scene) -> tuple[np.ndarray, np.ndarray]:
    """xy bounds of every character root over the scene (from the rigs' evaluated positions)."""
    pts = []
    rigs = [o for o in scene.objects if o.get("mg_role") == "rig"]
    current = scene.frame_current
    step = max(1, (scene.frame_end - scene.frame_start) // 8)
    for f in range(scene.frame_start, scene.frame_end + 1, step):
        scene.frame_set(f)
        for rig in rigs:
            pts.append(np.array(rig.matrix_world @ rig.pose.bones[0].head)[:2])
    scene.frame_set(current)
    if not pts:
        return np.array([-5.0, 0.0]), np.array([5.0, 9.0])
    pts = np.array(pts)
    return pts.min(axis=0), pts.max(axis=0)


def ensure_camera(scene) -> bpy.types.Object:
    """The scene camera: the court's broadcast camera, else a play camera framing the action."""
    from . import court
    cam = bpy.data.objects.get(PLAY_CAMERA)
    if cam is None or cam.name not in scene.objects:
        cam = court.court_object("broadcast_camera", scene)
    if cam is None:
        cam = bpy.data.objects.get(PLAY_CAMERA)
        if cam is None:
            data = bpy.data.cameras.new(PLAY_CAMERA)
            data.lens = 30.0
            data.clip_end = 200.0
            cam = bpy.data.objects.new(PLAY_CAMERA, data)
            scene.collection.objects.link(cam)
        lo, hi = _play_bounds(scene)
        centre = np.append(0.5 * (lo + hi), 0.9)
        span = float(max(np.linalg.norm(hi - lo), 6.0))
        cam.location = Vector((centre[0] + 1.1 * span, centre[1] - 0.2 * span, 0.55 * span + 2.0))
        direction = Vector(centre.tolist()) - cam.location
        cam.rotation_euler = direction.to_track_quat('-Z', 'Y').to_euler()
    scene.camera = cam
    if not any(o.type == 'LIGHT' for o in scene.objects):
        sun = bpy.data.lights.new("MG Sun", 'SUN')
        sun.energy = 3.0
        obj = bpy.data.objects.new("MG Sun", sun)
        obj.rotation_euler = (math.radians(40), 0.0, math.radians(30))
        scene.collection.objects.link(obj)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("MG World")
        scene.world.color = (0.05, 0.05, 0.06)
    return cam


VIEW_DIRECTION = np.array([15.5, 1.0, 6.4])   # from the action toward the camera (the court's
                                              # broadcast view: from the +x sideline, raised)


def animator_camera(scene):
    """The scene camera when it is the animator's own (neither a court camera nor the play
    camera), else None: plays are framed without taking that camera over."""
    cam = scene.camera
    if cam is None or cam.name == PLAY_CAMERA or cam.get("mg_court_part"):
        return None
    return cam


def frame_play(scene, motion, *, lens: float = 30.0, margin: float = 1.3):
    """A camera (``MG Play Camera``) that keeps every player and the ball of ``motion`` (the
    plan's ``scene.evaluate.SceneMotion``) in view.

    Same viewing direction as the court's broadcast camera, aimed at the middle of everything
    the play covers (the players' roots, the ball) and moved back until that fits the frame.
    """
    pts = [m.root_positions[:, :2] for m in motion.players.values() if len(m.root_positions)]
    if len(motion.ball):
        pts.append(np.asarray(motion.ball)[:, :2])
    if not pts:
        return ensure_camera(scene)
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0) - 0.8, pts.max(axis=0) + 0.8
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 1.0])
    view = VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION)
    aspect = scene.render.resolution_x / max(scene.render.resolution_y, 1)
    half_w = math.atan(18.0 / lens)                 # 36 mm sensor width, fit 'AUTO'
    half_h = math.atan(math.tan(half_w) / aspect)
    # extent seen across the view (court y) and along it (court x, foreshortened by the tilt)
    across = (hi[1] - lo[1]) / 2
    along = (hi[0] - lo[0]) / 2 * math.sin(math.atan2(view[2], math.hypot(view[0], view[1])))
    dist = margin * max(across / math.tan(half_w), (along + 1.2) / math.tan(half_h), 6.0)
    cam = bpy.data.objects.get(PLAY_CAMERA)
    if cam is None:
        data = bpy.data.cameras.new(PLAY_CAMERA)
        cam = bpy.data.objects.new(PLAY_CAMERA, data)
        scene.collection.objects.link(cam)
    cam.data.lens = lens
    cam.data.clip_end = 300.0
    cam.location = Vector((centre + view * dist).tolist())
    cam.rotation_euler = (Vector(centre.tolist()) - cam.location).to_track_quat('-Z', 'Y').to_euler()
    scene.camera = cam
    return cam


def render_video(scene, path: Path) -> Path:
    """Render the frame range to an H.264 MP4 at ``path``; returns the file written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    r = scene.render
    compat.set_video_output(r.image_settings)
    r.ffmpeg.format = 'MPEG4'
    r.ffmpeg.codec = 'H264'
    r.ffmpeg.constant_rate_factor = 'MEDIUM'
    r.use_file_extension = False
    r.filepath = str(path)
    bpy.ops.render.render(animation=True, scene=scene.name)
    if not path.is_file():
        raise RuntimeError(f"Blender did not write the video {path}")
    return path


def render_frames(scene, folder: Path, stem: str, frames: list[int] | None = None) -> list[Path]:
    """Render PNG stills of ``frames`` (default: the whole range) into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    r = scene.render
    compat.set_image_output(r.image_settings, 'PNG')
    r.use_file_extension = True
    frames = frames if frames is not None else list(range(scene.frame_start, scene.frame_end + 1,
                                                          scene.frame_step))
    out = []
    current = scene.frame_current
    for f in frames:
        scene.frame_set(int(f))
        target = folder / f"{stem}_{int(f):04d}.png"
        r.filepath = str(target)
        bpy.ops.render.render(write_still=True, scene=scene.name)
        out.append(target)
    scene.frame_set(current)
    return out


def time_still(scene, frame: int | None = None, repeats: int = 2) -> float:
    """Seconds per still render (best of ``repeats``), for the render benchmark."""
    if frame is not None:
        scene.frame_set(frame)
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False, scene=scene.name)
        best = min(best, time.perf_counter() - t)
    return best
