"""Retargeting a motion onto another BVH skeleton, giving a ``Motion`` of that skeleton.

``solve.retarget`` carries a world pose onto a rig (a ``TargetRig``: rest matrices in the
Blender manner). Here the rig is built from the target skeleton's own rest (every rotation
identity, in the court frame) and the solved bone rotations are read back as that skeleton's
local joint rotations, so the result can be written as BVH of the target skeleton or fed to
whatever reads that skeleton (the embedding's autoencoder learns from CMU takes carried onto
the SNU skeleton this way). Pure numpy.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..motion import Motion, Skeleton
from ..motion.fk import rest_positions
from ..motion.rotations import matrix_to_quat
from ..motion.units import from_court_frame, guess_unit, skeleton_to_court_frame, to_court_frame
from .records import TargetRig, rig_from_points, world_pose
from .solve import RetargetOptions, retarget

MIN_TAIL = 1e-4      # m: a joint without a child or end site gets a tail this far along X


def skeleton_rig(skeleton: Skeleton, name: str = "target") -> TargetRig:
    """A ``TargetRig`` of ``skeleton`` (court frame, metres) at its zero-rotation rest: each
    bone from its joint to its first child (or its end site)."""
    heads = rest_positions(skeleton)
    tails = heads.copy()
    children: dict[int, int] = {}
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children.setdefault(int(p), j)
    for j in range(skeleton.num_joints):
        if j in children and np.linalg.norm(heads[children[j]] - heads[j]) > MIN_TAIL:
            tails[j] = heads[children[j]]
        elif j in skeleton.end_sites and np.linalg.norm(skeleton.end_sites[j]) > MIN_TAIL:
            tails[j] = heads[j] + skeleton.end_sites[j]
        else:
            tails[j] = heads[j] + np.array([MIN_TAIL * 10, 0.0, 0.0])
    return rig_from_points(name, list(skeleton.names), list(skeleton.parents), heads, tails)


def retarget_motion(motion: Motion, target: Skeleton, *,
                    source_unit: str | float | None = None,
                    target_unit: str | float | None = None,
                    options: RetargetOptions | None = None) -> Motion:
    """``motion`` carried onto ``target`` (both in their files' units and axes; units
    guessed from the rests when not given). ``options`` default to the floor motion scaled
    by the leg-length ratio (speeds in leg lengths per second are kept) with the feet locked.
    Raises ``RetargetError`` when either skeleton cannot be mapped onto body roles."""
    options = options or RetargetOptions(root_motion="scale")
    source_unit = source_unit or guess_unit(motion.skeleton)
    target_unit = target_unit or guess_unit(target)
    src = to_court_frame(motion, source_unit)
    pose = world_pose(src.skeleton, src.root_positions, src.rotations, src.fps)
    court = skeleton_to_court_frame(target, target_unit)
    rig = skeleton_rig(court, "target")
    res = retarget(pose, rig, options=options)
    # world rotation of each joint: the solved bone frame less the bone's rest frame (the
    # joint frames are the identity at the target's rest)
    joint_world = np.einsum("fbij,bkj->fbik", res.world, rig.rest[:, :3, :3])
    parents = np.asarray(court.parents)
    local = joint_world.copy()
    child = parents >= 0
    local[:, child] = np.einsum("fbji,fbjk->fbik", joint_world[:, parents[child]],
                                joint_world[:, child])
    quats = matrix_to_quat(local)
    flip = np.sum(quats[1:] * quats[:-1], axis=-1) < 0.0     # hemisphere continuity
    sign = np.ones(quats.shape[:2])
    sign[1:] = np.cumprod(np.where(flip, -1.0, 1.0), axis=0)
    out = Motion(court, res.heads[:, 0], quats * sign[..., None], src.fps,
                 name=motion.name)
    return replace(from_court_frame(out, target_unit), skeleton=target.copy())
