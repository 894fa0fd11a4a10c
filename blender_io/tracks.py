"""The add-on's NLA tracks on a rig: their names and their removal.

Plans (``nla``) and users' rigs (``retarget``) both key a player through tracks named
``MG <player>``; this module owns that name so neither has to import the other.
"""

from __future__ import annotations

import bpy

TRACK_PREFIX = "MG "
BAKED_TRACK = "MG baked"


def track_name(player: str) -> str:
    """``MG <player>``: the track a plan or a retargeted play keys ``player`` on."""
    return f"{TRACK_PREFIX}{player}"


def clear_tracks(rig, player: str) -> int:
    """Remove this add-on's tracks of ``rig`` and the instance actions only they used."""
    ad = rig.animation_data
    if ad is None:
        return 0
    removed = 0
    for track in list(ad.nla_tracks):
        if track.name == track_name(player) or track.name == BAKED_TRACK:
            used = [s.action for s in track.strips if s.action is not None]
            ad.nla_tracks.remove(track)
            removed += 1
            for act in used:
                if act.users == 0 and act.get("mg_play") is not None:
                    bpy.data.actions.remove(act)
    if ad.action is not None and ad.action.get("mg_baked"):
        old = ad.action
        ad.action = None
        if old.users == 0:
            bpy.data.actions.remove(old)
    return removed
