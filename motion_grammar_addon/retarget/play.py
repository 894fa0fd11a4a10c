"""A whole play on the user's characters: every chosen player's scene motion retargeted onto
its rig, the ball moved onto the target hands.

Input is the scene's world pose per player, read from the one evaluation of the plan
(``scene.evaluate.SceneMotion``, which Blender's ``nla.apply_scene`` writes from), so no
plan is evaluated twice.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..progress import Progress, ProgressFn
from ..scene.evaluate import SceneMotion
from .ball import source_palms, target_palms, transfer_ball
from .mapping import MappingReport, map_bones, require
from .records import TargetRig, WorldPose, world_pose
from .roles import SIDES
from .solve import RetargetOptions, Retargeted, retarget

log = logging.getLogger(__name__)


@dataclass
class PlayRetarget:
    """Per retargeted player its result and source pose; the ball on the target hands."""

    results: dict[str, Retargeted] = field(default_factory=dict)
    sources: dict[str, WorldPose] = field(default_factory=dict)
    source_names: dict[str, str] = field(default_factory=dict)     # role -> source joint
    ball_source: np.ndarray | None = None
    ball: np.ndarray | None = None


def scene_poses(scene: SceneMotion) -> dict[str, WorldPose]:
    """World pose per player of an evaluated plan (its stitched, foot-locked motions)."""
    return {pid: world_pose(scene.skeleton, m.root_positions, m.rotations, scene.fps)
            for pid, m in scene.players.items()}


def source_report(pose: WorldPose) -> MappingReport:
    return require(map_bones("source", pose.names, list(pose.parents)))


def retarget_play(poses: dict[str, WorldPose], rigs: dict[str, TargetRig], *,
                  ball: np.ndarray | None = None, options: RetargetOptions | None = None,
                  overrides: dict[str, dict] | None = None, map_source: str = "bone map",
                  progress: ProgressFn | None = None) -> PlayRetarget:
    """Retarget every player in ``rigs`` (player -> rig); all rigs are mapped first, so a
    rig that cannot be mapped raises ``RetargetError`` before any work is done."""
    overrides = overrides or {}
    for pid, rig in rigs.items():
        if pid not in poses:
            from .mapping import RetargetError
            raise RetargetError(f"the play has no player {pid!r}", where=f"rig for {pid}",
                                hint="players are " + ", ".join(poses))
        require(map_bones(rig.name, rig.bones, list(rig.parents), overrides.get(pid),
                          map_source=map_source))
    out = PlayRetarget()
    if not rigs:
        out.ball = out.ball_source = ball
        return out
    sreport = source_report(next(iter(poses.values())))
    out.source_names = dict(sreport.mapped)
    for k, (pid, rig) in enumerate(rigs.items()):
        if progress:
            progress(Progress(f"retargeting {pid} onto {rig.name}", k / len(rigs), "retarget"))
        out.results[pid] = retarget(poses[pid], rig, options=options, override=overrides.get(pid),
                                    map_source=map_source, source_report=sreport)
        out.sources[pid] = poses[pid]
    out.ball_source = ball
    if ball is not None:
        hands = []
        for pid, res in out.results.items():
            sp, tp = source_palms(poses[pid], out.source_names), target_palms(res)
            hands.append((tuple(sp[s] for s in SIDES), tuple(tp[s] for s in SIDES)))
        out.ball = transfer_ball(ball, hands)
    return out
