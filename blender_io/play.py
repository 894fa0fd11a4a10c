"""Build the whole scene of a plan in Blender: court, characters with NLA, ball, camera.

The one entry point the Synthesize operator, ``batch_render.py`` and the sample-blend script
share, so the viewport and the headless road produce the same file. The plan is evaluated
once (``scene.evaluate.evaluate_plan``, or the ``SceneMotion`` a caller already has) and every
writer here (NLA, ball, play camera) reads that one record.
"""

from __future__ import annotations

import logging

import bpy

from ..motion_grammar_addon.scene.evaluate import SceneMotion, evaluate_plan
from . import court, nla, render

log = logging.getLogger(__name__)


def ensure_court(scene=None):
    """Build the court unless the scene already has one; its broadcast camera becomes the
    scene camera unless the animator has a camera of their own there."""
    scene = scene or bpy.context.scene
    if court.court_object("floor", scene) is None:
        court.build_court(scene)
    cam = court.court_object("broadcast_camera", scene)
    if cam is not None and render.animator_camera(scene) is None:
        scene.camera = cam


def build_play(plan: dict, library, scene=None, *, with_court: bool = True,
               frame_camera: bool = True,
               scene_motion: SceneMotion | None = None) -> nla.PlayResult:
    """Apply ``plan`` to ``scene`` (replacing the play's previous tracks); returns what was built.

    ``scene_motion``: the plan already evaluated on ``library`` (else it is evaluated here,
    before anything in the scene changes); ``frame_camera``: aim the play camera at it."""
    scene = scene or bpy.context.scene
    if scene_motion is None:
        scene_motion = evaluate_plan(plan, library)
    # the user's rigs are checked (nla.apply_scene prepares them) before anything changes
    result = nla.apply_scene(scene_motion, library, scene=scene)
    if with_court:
        ensure_court(scene)
    if frame_camera:
        render.frame_play(scene, scene_motion)
    log.info("play %r: %d characters, frames %d-%d", result.play, len(result.rigs),
             result.frame_start, result.frame_end)
    return result
