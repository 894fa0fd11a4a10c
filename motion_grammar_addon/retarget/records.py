"""The two records a retarget reads: a source world pose and a target rig, plain numpy.

``WorldPose`` is what the scene evaluation gives per player: a skeleton (names, parents) and
per frame every joint's world position and world rotation, with the rest pose they are
measured against. ``TargetRig`` is the user's armature as Blender stores it: bone names,
parents, rest matrices in armature space (``Bone.matrix_local``) and the object's world
matrix. Neither knows bpy; ``blender_io.retarget`` fills ``TargetRig`` from an armature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..library.build import LIBRARY_FPS
from ..motion.rotations import quat_to_matrix
from ..motion.fk import pose_kinematics as forward_positions


@dataclass
class WorldPose:
    """A skeleton's motion in world space (court frame, metres)."""

    names: list[str]
    parents: np.ndarray          # (J,) -1 for the root
    positions: np.ndarray        # (F, J, 3) joint world positions
    rotations: np.ndarray        # (F, J, 3, 3) joint world rotations (frame axes as columns)
    rest_positions: np.ndarray   # (J, 3) joints at rest
    rest_rotations: np.ndarray   # (J, 3, 3) joint frames at rest
    tips: dict[int, np.ndarray]  # joint -> end point offset in its own frame (BVH End Site)
    fps: float = LIBRARY_FPS

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)


def world_pose(skeleton, root_positions: np.ndarray, rotations: np.ndarray,
               fps: float = LIBRARY_FPS) -> WorldPose:
    """The world pose of an engine motion (root positions + local quaternions)."""
    pos, quats = forward_positions(skeleton, root_positions, rotations, with_rotations=True)
    joints = len(skeleton.names)
    rest_pos = forward_positions(skeleton, np.asarray(skeleton.offsets[:1], dtype=np.float64),
                                 np.tile([1.0, 0.0, 0.0, 0.0], (1, joints, 1)))[0]
    return WorldPose(names=list(skeleton.names), parents=np.asarray(skeleton.parents),
                     positions=pos, rotations=quat_to_matrix(quats), rest_positions=rest_pos,
                     rest_rotations=np.tile(np.eye(3), (joints, 1, 1)),
                     tips={int(j): np.asarray(v, dtype=np.float64)
                           for j, v in (getattr(skeleton, "end_sites", None) or {}).items()},
                     fps=fps)


@dataclass
class TargetRig:
    """A user's armature: rest in armature space plus where the object stands."""

    name: str
    bones: list[str]
    parents: np.ndarray          # (B,) -1 for root bones; parents before children
    rest: np.ndarray             # (B, 4, 4) Bone.matrix_local (armature space)
    tails: np.ndarray            # (B, 3) Bone.tail_local
    matrix_world: np.ndarray     # (4, 4) the (player copy's) object matrix
    deform: np.ndarray | None = None   # (B,) bool Bone.use_deform

    def index(self, name: str) -> int:
        return self.bones.index(name)

    def world_rest(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rest heads (B, 3), rest rotations (B, 3, 3) and tails (B, 3) in world space."""
        m = self.matrix_world
        scale = np.cbrt(abs(np.linalg.det(m[:3, :3])))
        rot = m[:3, :3] / scale
        heads = self.rest[:, :3, 3] @ m[:3, :3].T + m[:3, 3]
        tails = self.tails @ m[:3, :3].T + m[:3, 3]
        return heads, np.einsum("ij,bjk->bik", rot, self.rest[:, :3, :3]), tails


def bone_matrix(head: np.ndarray, tail: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """Blender's rest matrix of a bone from head, tail and roll (``vec_roll_to_mat3``):
    Y along the bone, the rotation from +Y the shortest arc, then ``roll`` about Y."""
    y = (tail - head) / np.linalg.norm(tail - head)
    x, yy, z = y
    theta = 1.0 + yy
    if theta > 1e-5:
        m = np.array([[1 - x * x / theta, x, -x * z / theta],
                      [-x, yy, -z],
                      [-x * z / theta, z, 1 - z * z / theta]])
    else:                                          # pointing down -Y
        m = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])
    c, s = np.cos(roll), np.sin(roll)
    roll_m = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    out = np.eye(4)
    out[:3, :3] = m @ roll_m
    out[:3, 3] = head
    return out


def rig_from_points(name: str, bones: list[str], parents: list[int], heads: np.ndarray,
                    tails: np.ndarray, rolls: np.ndarray | None = None,
                    matrix_world: np.ndarray | None = None) -> TargetRig:
    """A ``TargetRig`` built like Blender builds an armature from edit-bone heads and tails."""
    heads, tails = np.asarray(heads, dtype=np.float64), np.asarray(tails, dtype=np.float64)
    rolls = np.zeros(len(bones)) if rolls is None else np.asarray(rolls, dtype=np.float64)
    rest = np.stack([bone_matrix(h, t, r) for h, t, r in zip(heads, tails, rolls)])
    return TargetRig(name=name, bones=list(bones), parents=np.asarray(parents), rest=rest,
                     tails=tails, matrix_world=np.eye(4) if matrix_world is None
                     else np.asarray(matrix_world, dtype=np.float64))
