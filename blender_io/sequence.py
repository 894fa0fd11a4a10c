"""An armature's NLA strips read as an action string, and a library clip appended to them.

The Grammar panel checks what an animator laid out by hand: every unmuted strip on every
unmuted track, in order of ``frame_start`` (ties: track order), is one action; its terminal is
what ``nla.strip_clip`` reads from the strip ``nla.add_clip_strip`` made. ``append_clip``
adds a library clip after the last strip, moved to where the rig stands then (position and
facing) when the scene's library file has the clip, so the character continues instead of
jumping back to the capture location.
"""

from __future__ import annotations

import logging

import bpy
import numpy as np

from ..motion_grammar_addon.errors import LibraryError, MotionGrammarError
from ..motion_grammar_addon.motion import facing
from . import actions as actions_mod
from . import armature as armature_mod
from . import library_store, nla

log = logging.getLogger(__name__)

EDIT_TRACK = "MG edit"     # the track appended clips go to when no track has room


def strip_sequence(obj) -> list:
    """Unmuted NLA strips of ``obj`` in time order (ties: track order)."""
    ad = obj.animation_data if obj is not None else None
    if ad is None:
        return []
    strips = []
    for t_index, track in enumerate(ad.nla_tracks):
        if track.mute:
            continue
        for strip in track.strips:
            if not strip.mute:
                strips.append((strip.frame_start, t_index, strip))
    strips.sort(key=lambda item: (item[0], item[1]))
    return [s for _, _, s in strips]


def action_string(obj) -> list[str]:
    """The terminals of ``obj``'s strip sequence."""
    return [nla.strip_clip(s)[0] for s in strip_sequence(obj)]


def clip_counts(scene) -> dict[str, int]:
    """Clips with an Action per terminal in the scene's library."""
    counts: dict[str, int] = {}
    lib = getattr(scene, "motion_grammar_library", None)
    for clip in (lib.clips if lib is not None else ()):
        if clip.action is not None:
            counts[clip.terminal] = counts.get(clip.terminal, 0) + 1
    return counts


def _engine_clip(scene, clip_id: str):
    """(engine library, clip Motion) of ``clip_id`` from the scene's library file, or None."""
    try:
        library = library_store.engine_library(scene)
        return library, library.motion(clip_id)
    except (MotionGrammarError, KeyError, IndexError, ValueError) as exc:
        log.info("clip %s is appended unplaced: %s", clip_id, exc)
        return None


def _end_placement(scene, obj, strips, skeleton) -> tuple[float, float, float] | None:
    """Where ``obj`` stands at the end of its last strip: (x, y, heading) in court metres."""
    if not strips:
        return None
    names = list(obj.data.get(armature_mod.JOINTS_PROP, [b.name for b in obj.data.bones]))
    if names != list(skeleton.names):
        return None
    current = scene.frame_current
    scene.frame_set(int(round(max(s.frame_end for s in strips))))
    positions = armature_mod.evaluated_joint_positions(obj)
    scene.frame_set(current)
    root = int(np.flatnonzero(np.asarray(skeleton.parents) < 0)[0])
    heading = float(facing.heading_angles(skeleton, positions[None])[0])
    return float(positions[root, 0]), float(positions[root, 1]), heading


def _free_track(obj, frame: int):
    """The last unmuted track of ``obj`` with nothing at or after ``frame``, else a new one."""
    ad = obj.animation_data or obj.animation_data_create()
    for candidate in reversed(list(ad.nla_tracks)):
        if not candidate.mute and all(s.frame_end < frame for s in candidate.strips):
            return candidate
    track = ad.nla_tracks.new()
    track.name = EDIT_TRACK
    return track


def append_clip(scene, obj, terminal: str, clip_id: str = ""):
    """Append the library clip ``clip_id`` (default: a clip of ``terminal`` not yet on the rig)
    as a strip after the last strip of ``obj``; returns ``(strip, placed)``: ``placed`` False
    when the stored clip Action is used as it is (the library file lacks the clip)."""
    lib = getattr(scene, "motion_grammar_library", None)
    clips = [c for c in (lib.clips if lib is not None else ())
             if c.terminal == terminal and c.action is not None and (not clip_id or c.name == clip_id)]
    if not clips:
        raise LibraryError(f"the scene library has no clip of '{terminal}'"
                           + (f" named {clip_id!r}" if clip_id else ""), where=f"scene {scene.name!r}",
                           hint="import clips with that label in Motion Grammar > Library")
    strips = strip_sequence(obj)
    used = {nla.strip_clip(s)[1] for s in strips}
    clip = next((c for c in clips if c.name not in used), clips[0])
    frame = int(round(max((s.frame_end for s in strips), default=scene.frame_start - 1))) + 1
    action, slot, placed = clip.action, clip.action.slots[0], False
    found = _engine_clip(scene, clip.name)
    if found is not None:
        library, motion = found
        place = _end_placement(scene, obj, strips, library.skeleton)
        if place is not None:
            action, slot = actions_mod.write_motion_action(
                motion, f"{obj.name}|{terminal}|{clip.name}", frame_start=1, place=place)
            action[nla.CLIP_ID_PROP] = clip.name
            placed = True
    track = _free_track(obj, frame)
    bpy.context.view_layer.update()  # the rig must be evaluated before strip.action_slot
    strip = nla.add_clip_strip(track, terminal, clip.name, frame, action, slot)
    if strip.frame_end > scene.frame_end:
        scene.frame_end = int(strip.frame_end)
    return strip, placed
