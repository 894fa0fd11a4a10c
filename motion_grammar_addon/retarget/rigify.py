"""A generated Rigify rig driven through its FK controls (pure numpy).

A generated Rigify rig moves its deform bones (``DEF-``) through ``ORG-`` and mechanism
bones from the controls an animator keys (``torso``, ``spine_fk.*``, ``neck``, ``head``,
``shoulder.L``, ``upper_arm_fk.L`` ...). The retarget solves the deform bones on the deform
hierarchy alone (``deform_rig``: each ``DEF-`` bone hung from the ``DEF-`` twin of its
``ORG-`` parent, as a game export sees them); ``fk_step`` then turns the controls so the
deform bones, evaluated by Blender with every constraint live, land on those solved
matrices. The rig's own constraints are treated as a black box: each step measures the
deform bones and rotates each control by what its deform bone still misses, minus what its
nearest keyed control ancestor's rotation already carries down, so a plain FK chain is exact
after one step and the spine's tweak and stretch bones converge in a few.
"""

from __future__ import annotations

import numpy as np

from ..motion.rotations import quat_exp, quat_to_matrix
from .geometry import arc, rotation_vectors
from .records import TargetRig
from .roles import SIDES

#: deform bone -> (the FK control that carries it, the bone measured for it). Limbs are
#: measured on their ``ORG-`` bone (same rest frame as the deform bone; it copies the FK
#: control whole, while the first deform segment of a limb keeps its parent's twist);
#: ``torso`` carries the spine bone's whole placement (position too), the reverse hips
#: chain ``spine_fk`` the hips; the neck on its tweak bone (a rigid child of ``neck``:
#: the neck's deform bone also stretches toward the head, which let the neck and head
#: corrections fight and flip); the ``root`` bone is keyed from the retarget directly.
FK_CONTROLS: dict[str, tuple[str, str]] = {
    "DEF-spine.001": ("torso", "DEF-spine.001"), "DEF-spine": ("spine_fk", "DEF-spine"),
    "DEF-spine.002": ("spine_fk.002", "DEF-spine.002"),
    "DEF-spine.003": ("spine_fk.003", "DEF-spine.003"),
    "DEF-spine.004": ("neck", "tweak_spine.004"),
    "DEF-spine.006": ("head", "DEF-spine.006"),
    **{f"DEF-{b}.{{s}}": (f"{c}.{{s}}", f"ORG-{b}.{{s}}")
       for b, c in (("shoulder", "shoulder"), ("upper_arm", "upper_arm_fk"),
                    ("forearm", "forearm_fk"), ("hand", "hand_fk"), ("thigh", "thigh_fk"),
                    ("shin", "shin_fk"), ("foot", "foot_fk"), ("toe", "toe_fk"))},
}
#: controls that move a control through a constraint, not the hierarchy (``ORG-shoulder``
#: copies ``shoulder``, and the upper arm hangs from ``ORG-shoulder``)
CONTROL_PARENTS = {"upper_arm_fk.{s}": "shoulder.{s}"}
#: controls that only aim their deform bone (its twist comes from elsewhere: the chest's
#: deform bone copies the torso pivot's twist and stretches to the upper spine control)
AIM_CONTROLS = ("spine_fk.002",)
#: controls whose location is keyed (the rest turn about their heads)
MOVING_CONTROLS = ("torso",)
#: (pose bone, custom property, value): the limbs switched to FK
FK_SWITCHES = tuple((f"{limb}_parent.{s}", "IK_FK", 1.0)
                    for limb in ("upper_arm", "thigh") for s in SIDES)
#: bones whose presence marks a generated Rigify rig with FK controls
GENERATED_MARKERS = ("torso", "upper_arm_fk.L", "thigh_fk.L", "DEF-spine")


def fk_pairs(bones: list[str]) -> list[tuple[str, str, str]]:
    """(deform bone, control, measured bone) triples present on a rig, parents first."""
    names = set(bones)
    out = []
    for deform, (control, measured) in FK_CONTROLS.items():
        for s in (SIDES if "{s}" in deform else ("",)):
            d, c, m = deform.format(s=s), control.format(s=s), measured.format(s=s)
            if d in names and c in names and m in names:
                out.append((d, c, m))
    return out


def is_generated_rigify(bones: list[str]) -> bool:
    """A generated Rigify rig (deform bones and FK controls), not just its deform names."""
    names = set(bones)
    return all(m in names for m in GENERATED_MARKERS)


def _deform_parent(bones: list[str], parents: np.ndarray, j: int) -> int:
    """The deform parent of deform bone ``j``: up the real hierarchy to the first ``DEF-``
    bone, or the ``DEF-`` twin of an ``ORG-`` bone; -1 (or the top bone) if none."""
    index = {n: k for k, n in enumerate(bones)}
    p = int(parents[j])
    while p >= 0:
        name = bones[p]
        if name.startswith("DEF-") and p != j:
            return p
        if name.startswith("ORG-"):
            twin = index.get("DEF-" + name[4:])
            if twin is not None and twin != j:
                return twin
        if parents[p] < 0:
            return p                 # the rig's top bone (Rigify's ``root``)
        p = int(parents[p])
    return -1


def deform_rig(rig: TargetRig) -> TargetRig:
    """The rig's deform hierarchy alone (``DEF-`` bones and the top bone they hang from,
    Rigify's ``root``), parents first."""
    deform = [j for j, n in enumerate(rig.bones) if n.startswith("DEF-")]
    parent = {j: _deform_parent(rig.bones, rig.parents, j) for j in deform}
    tops = sorted({p for p in parent.values() if p >= 0 and not rig.bones[p].startswith("DEF-")})
    parent.update({j: -1 for j in tops})
    keep = tops + deform
    order: list[int] = []
    placed: set[int] = set()
    pending = list(keep)
    while pending:
        rest = []
        for j in pending:
            if parent[j] < 0 or parent[j] in placed:
                order.append(j)
                placed.add(j)
            else:
                rest.append(j)
        if len(rest) == len(pending):       # parents outside ``keep``: hang them at the top
            for j in rest:
                parent[j] = -1
        pending = rest
    new = {j: k for k, j in enumerate(order)}
    return TargetRig(name=rig.name, bones=[rig.bones[j] for j in order],
                     parents=np.array([new.get(parent[j], -1) for j in order]),
                     rest=rig.rest[order], tails=rig.tails[order],
                     matrix_world=rig.matrix_world,
                     deform=None if rig.deform is None else rig.deform[order])


def control_parents(controls: list[str], bones: list[str], parents: np.ndarray) -> list[int]:
    """Per control the index (into ``controls``) of its nearest ancestor among them, or -1."""
    index = {n: k for k, n in enumerate(bones)}
    pos = {n: k for k, n in enumerate(controls)}
    via = {c.format(s=s): p.format(s=s) for c, p in CONTROL_PARENTS.items() for s in SIDES}
    out = []
    for c in controls:
        if via.get(c) in pos:
            out.append(pos[via[c]])
            continue
        p = int(parents[index[c]])
        while p >= 0 and bones[p] not in pos:
            p = int(parents[p])
        out.append(pos[bones[p]] if p >= 0 else -1)
    return out


def rotation_toward(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """The rotation ``w`` of the way from ``a`` to ``b`` (3, 3) (slerp; Copy Rotation's
    influence)."""
    v = rotation_vectors(a.T @ b) * w
    return a @ quat_to_matrix(quat_exp(0.5 * v))


def fk_step(basis: np.ndarray, control_pose: np.ndarray, deform_pose: np.ndarray,
            target: np.ndarray, up: list[int], moving: np.ndarray,
            aim: np.ndarray | None = None,
            follow: list[tuple[int, float]] | None = None) -> np.ndarray:
    """New basis matrices (C, 4, 4) of the controls after one correction step.

    ``basis``: the controls' current ``matrix_basis``; ``control_pose`` / ``deform_pose``:
    the evaluated armature-space matrices of the controls and of their deform bones;
    ``target``: the deform bones' wanted armature-space matrices; ``up``: nearest control
    ancestor (``control_parents``); ``moving``: controls whose location is solved too;
    ``aim``: controls that only swing their deform bone's Y axis onto the target's;
    ``follow``: per control (index, influence) of a control whose rotation its parent copies
    (Rigify's neck and head follow the torso: ``MCH-ROT-*`` Copy Rotation), (-1, 0) if none.

    Each control turns in armature space by ``delta = target @ deform^-1`` (rotation), less
    its control ancestor's delta (which its children inherit rigidly); a moving control also
    shifts by what its deform bone misses after that turn."""
    rot_err = np.einsum("cij,ckj->cik", target[:, :3, :3], deform_pose[:, :3, :3])
    if aim is not None and aim.any():
        rot_err[aim] = arc(deform_pose[aim, :3, 1], target[aim, :3, 1])
    out = basis.copy()
    for c in range(len(basis)):
        inherited = np.eye(3) if up[c] < 0 else rot_err[up[c]]
        if follow is not None and follow[c][0] >= 0 and follow[c][1] > 0.0:
            inherited = rotation_toward(inherited, rot_err[follow[c][0]], follow[c][1])
        delta = inherited.T @ rot_err[c]
        w = control_pose[c, :3, :3]
        b = basis[c, :3, :3]
        out[c, :3, :3] = b @ w.T @ delta @ w
        if moving[c]:
            # head moves by the deform head's miss after the turn about the control's head
            head_c = control_pose[c, :3, 3]
            turned = head_c + rot_err[c] @ (deform_pose[c, :3, 3] - head_c)
            shift = target[c, :3, 3] - turned
            # armature-space shift -> basis location (through the rest-and-parent rotation)
            parent_rot = w @ b.T
            out[c, :3, 3] = basis[c, :3, 3] + parent_rot.T @ shift
    # keep the rotations orthonormal (numerical drift over many steps)
    u, _, vt = np.linalg.svd(out[:, :3, :3])
    out[:, :3, :3] = u @ vt
    return out


def pose_errors(deform_pose: np.ndarray, target: np.ndarray,
                aim: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per measured bone the rotation error (degrees; for ``aim`` controls the angle of
    the bone's Y axis only) and head error (m)."""
    rel = np.einsum("cji,cjk->cik", target[:, :3, :3], deform_pose[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    if aim is not None and aim.any():
        cos[aim] = np.clip(np.sum(target[aim, :3, 1] * deform_pose[aim, :3, 1], axis=-1),
                           -1.0, 1.0)
    return np.degrees(np.arccos(cos)), np.linalg.norm(deform_pose[:, :3, 3] - target[:, :3, 3],
                                                      axis=1)
