"""Long capture takes in the scene: import a BVH take as an armature with one Action, and
find it again by its source path (recorded on the object and its Action).

Timeline frame of take frame ``f`` (0-based, as in ``.lab`` files) = ``TAKE_FRAME_START + f``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..motion_grammar_addon.library.build import LIBRARY_FPS
from . import actions as actions_mod
from . import armature as armature_mod
from .characters import scene_collection

TAKE_SOURCE_PROP = "mg_take_source"          # absolute BVH path, on the take object and Action
TAKE_FRAME_START_PROP = "mg_take_frame_start"
TAKES_COLLECTION = "Motion Grammar Takes"
TAKE_FRAME_START = 1


def take_source(obj) -> str:
    """Source BVH path of an imported take armature (object or its Action), else ''."""
    if obj is None or obj.type != 'ARMATURE':
        return ""
    path = obj.get(TAKE_SOURCE_PROP, "")
    if not path and obj.animation_data and obj.animation_data.action:
        path = obj.animation_data.action.get(TAKE_SOURCE_PROP, "")
    return str(path)


def take_frame_start(obj) -> int:
    return int(obj.get(TAKE_FRAME_START_PROP, TAKE_FRAME_START))


def find_take(scene, path: Path):
    wanted = os.path.normpath(str(path))
    for obj in scene.objects:
        if take_source(obj) and os.path.normpath(take_source(obj)) == wanted:
            return obj
    return None


def import_take(context, path: Path, units: str = "auto"):
    """A long take as an armature + Action (keys at ``TAKE_FRAME_START + f``), its source
    path recorded on both so Discover and Add to library know the file."""
    from ..motion_grammar_addon.motion import read_bvh
    from ..motion_grammar_addon.motion.units import UNIT_SCALE, guess_unit, to_court_frame

    motion = read_bvh(path)
    unit = guess_unit(motion.skeleton) if units == "auto" else units
    court = to_court_frame(motion, UNIT_SCALE[unit])
    scene = context.scene
    obj = armature_mod.build_armature(court.skeleton, Path(path).stem,
                                      collection=scene_collection(TAKES_COLLECTION, scene),
                                      context=context)
    action, slot = actions_mod.write_motion_action(court, f"MG take:{Path(path).stem}",
                                                   frame_start=TAKE_FRAME_START,
                                                   slot_name=obj.name)
    actions_mod.assign_action(obj, action, slot)
    for holder in (obj, action):
        holder[TAKE_SOURCE_PROP] = str(path)
        holder[TAKE_FRAME_START_PROP] = TAKE_FRAME_START
    scene.render.fps = int(round(motion.fps)) or int(LIBRARY_FPS)
    scene.frame_start = TAKE_FRAME_START
    scene.frame_end = TAKE_FRAME_START + motion.num_frames - 1
    return obj
