"""Driving a generated Rigify rig through its FK controls: the engine half.

``deform_rig`` keeps the deform bones, hung from each other as a game export sees them;
``fk_step`` turns controls until the measured bones reach their targets. Here the "rig" is
a plain FK chain evaluated in numpy (the Blender suite runs the real generated rig)."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.motion.rotations import quat_to_matrix
from motion_grammar_addon.retarget.rigify import (control_parents, deform_rig, fk_pairs,
                                                  fk_step, is_generated_rigify, pose_errors)
from motion_grammar_addon.retarget.records import rig_from_points


def _rig():
    bones = ["root", "ORG-spine", "DEF-spine", "MCH-arm_parent", "ORG-arm", "DEF-arm",
             "DEF-arm.001", "ORG-forearm", "DEF-forearm"]
    parents = [-1, 0, 0, 1, 3, 1, 5, 4, 7]
    heads = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1.4], [0.1, 0, 1.4],
                      [0.1, 0, 1.4], [0.25, 0, 1.4], [0.4, 0, 1.4], [0.4, 0, 1.4]], float)
    tails = heads + np.array([[0, 0.2, 0], [0, 0, 0.4], [0, 0, 0.4], [0.1, 0, 0], [0.3, 0, 0],
                              [0.15, 0, 0], [0.15, 0, 0], [0.3, 0, 0], [0.3, 0, 0]])
    return rig_from_points("Rig", bones, parents, heads, tails)


def test_deform_rig_hangs_deform_bones_from_their_org_twins():
    d = deform_rig(_rig())
    parent = {n: (d.bones[p] if p >= 0 else None) for n, p in zip(d.bones, d.parents)}
    assert parent == {"root": None, "DEF-spine": "root", "DEF-arm": "DEF-spine",
                      "DEF-arm.001": "DEF-arm", "DEF-forearm": "DEF-arm"}
    assert all(parent[n] is None or d.bones.index(parent[n]) < d.bones.index(n) for n in parent)
    assert not is_generated_rigify(d.bones)


def _fk(rest, parents, basis):
    """Armature-space pose matrices of a plain hierarchy."""
    inv = np.linalg.inv(rest)
    out = np.empty_like(rest)
    for j, p in enumerate(parents):
        base = rest[j] if p < 0 else out[p] @ inv[p] @ rest[j]
        out[j] = base @ basis[j]
    return out


def test_fk_step_reaches_targets_on_a_chain():
    names = ["torso", "upper_arm_fk.L", "forearm_fk.L", "hand_fk.L"]
    parents = np.array([-1, 0, 1, 2])
    heads = np.array([[0, 0, 1.0], [0.2, 0, 1.4], [0.5, 0, 1.4], [0.75, 0, 1.35]])
    tails = np.vstack([heads[1:], [[0.85, 0, 1.35]]])
    rig = rig_from_points("Chain", names, parents, heads, tails, rolls=[0.0, 0.4, -0.3, 1.0])
    rng = np.random.default_rng(1)
    true = np.tile(np.eye(4), (4, 1, 1))
    for k in range(4):
        q = np.r_[1.0, rng.normal(0, 0.4, 3)]
        true[k, :3, :3] = quat_to_matrix(q / np.linalg.norm(q))
    true[0, :3, 3] = [0.3, -0.2, 0.1]
    target = _fk(rig.rest, parents, true)
    up = control_parents(names, names, parents)
    assert up == [-1, 0, 1, 2]
    basis = np.tile(np.eye(4), (4, 1, 1))
    moving = np.array([True, False, False, False])
    errors = []
    for _ in range(3):
        pose = _fk(rig.rest, parents, basis)
        errors.append(pose_errors(pose, target))
        basis = fk_step(basis, pose, pose, target, up, moving)
    rot, pos = pose_errors(_fk(rig.rest, parents, basis), target)
    assert errors[0][0].max() > 10.0                      # the start is far off
    assert rot.max() < 1e-4 and pos.max() < 1e-9           # a plain FK chain: exact at once


def test_fk_pairs_of_a_generated_rig_names():
    bones = ["root", "torso", "spine_fk", "DEF-spine", "DEF-spine.001", "upper_arm_fk.L",
             "thigh_fk.L", "ORG-upper_arm.L", "DEF-upper_arm.L", "shoulder.L", "ORG-shoulder.L",
             "DEF-shoulder.L"]
    assert is_generated_rigify(bones)
    pairs = fk_pairs(bones)
    assert ("DEF-spine.001", "torso", "DEF-spine.001") in pairs
    assert ("DEF-upper_arm.L", "upper_arm_fk.L", "ORG-upper_arm.L") in pairs
    ctrls = [c for _, c, _ in pairs]
    parents = np.array([-1, 0, 1, 2, 3, 10, 2, 10, 7, 4, 9, 10])
    up = control_parents(ctrls, bones, parents)
    # the upper arm hangs from ORG-shoulder, which copies the shoulder control
    assert ctrls[up[ctrls.index("upper_arm_fk.L")]] == "shoulder.L"


def _fk_follow(rest, basis, w):
    """torso -> neck -> head, the head's parent copying the torso's rotation by ``w`` (as
    Rigify's MCH-ROT-head does with head_follow)."""
    from motion_grammar_addon.retarget.rigify import rotation_toward
    inv = np.linalg.inv(rest)
    t = rest[0] @ basis[0]
    n = t @ inv[0] @ rest[1] @ basis[1]
    base = n @ inv[1] @ rest[2]
    follow = t @ inv[0] @ rest[2]
    base[:3, :3] = rotation_toward(base[:3, :3], follow[:3, :3], w)
    return np.stack([t, n, base @ basis[2]])


@pytest.mark.parametrize("w", [1.0, 0.5])
def test_fk_step_follows_a_copied_rotation(w):
    """A head whose parent copies the torso's rotation inherits the torso's correction, not
    the neck's: with ``follow`` one step is exact, without it the head is left off."""
    names = ["torso", "neck", "head"]
    parents = np.array([-1, 0, 1])
    heads = np.array([[0, 0, 1.0], [0, 0, 1.5], [0, 0.02, 1.65]])
    tails = np.vstack([heads[1:], [[0, 0.03, 1.85]]])
    rig = rig_from_points("Spine", names, parents, heads, tails, rolls=[0.0, 0.3, -0.2])
    rng = np.random.default_rng(4)
    true = np.tile(np.eye(4), (3, 1, 1))
    for k in range(3):
        q = np.r_[1.0, rng.normal(0, 0.3, 3)]
        true[k, :3, :3] = quat_to_matrix(q / np.linalg.norm(q))
    target = _fk_follow(rig.rest, true, w)
    up = control_parents(names, names, parents)
    moving = np.zeros(3, dtype=bool)
    worst = {}
    for follow in (None, [(-1, 0.0), (-1, 0.0), (0, w)]):
        basis = np.tile(np.eye(4), (3, 1, 1))
        pose = _fk_follow(rig.rest, basis, w)
        basis = fk_step(basis, pose, pose, target, up, moving, follow=follow)
        worst[follow is None] = pose_errors(_fk_follow(rig.rest, basis, w), target)[0].max()
    assert worst[False] < 1e-4 and worst[True] > 1.0, worst
