"""World-space retargeting of a ``WorldPose`` onto a ``TargetRig``.

Every mapped bone gets a world rotation, never a copied local one, so rest poses that differ
(T against A pose, other rolls and bone axes, the SNU capture's every-bone-along-X rest) do
not twist anything:

* each role has an *anatomical frame*: its bone direction (toward the next mapped role, or
  the tip) and a second axis, the body's left for the torso, the elbow or knee hinge for the
  arm and leg segments with hand and foot. On the source the hinge is learnt from the motion
  (the axis a forearm or shin turns about); on the target it comes from the rest pose's bend
  or, for a straight limb, from the convention that an elbow flexes forward and a knee
  backward. A constant offset ``K = B_s B_t^T`` carries the source bone frame onto the
  target's, so the target bone points exactly where the source bone points;
* clavicles keep their parent's twist and only swing to the source direction;
* the hips: by default (``root_motion="path"``) the floor path is the source's, exactly, so
  the plan's passes, screens and spacing hold; hip height scales by the leg-length ratio
  (``"scale"`` scales the floor motion too, as classic retargeting does). A ``root`` bone
  above the hips (Unreal's) can carry the floor position and heading (``root_bone``);
* the feet: the source's contacts are pinned on the target at the target's own sole height,
  each at a floor point the target's leg reaches all contact long (the hips come down a
  little where a stride is longer than the target's legs span), with an analytic two-bone
  IK on thigh and shin; elsewhere feet are kept above the floor.

Output: per keyed bone the pose-bone (``matrix_basis``) quaternion and location per frame,
plus the target's world joint positions for checks. Pure numpy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..motion.rotations import matrix_to_quat
from ..problems import Problem
from ..scene.footlock import contact_runs, contact_steps
from .geometry import angle_between, arc, frame, rot_z, rotation_vectors, unit
from .mapping import MappingReport, RetargetError, map_bones, require
from .records import TargetRig, WorldPose
from .roles import AIM_ROLE, BODY_ROLES, HINGE_OF, PARENT_ROLE, SIDES, TORSO_ROLES

log = logging.getLogger(__name__)

MIN_HINGE_DEG = 8.0      # a source limb bending less than this on average teaches no hinge
BENT_REST_DEG = 3.0      # a target rest limb bent more than this gives its hinge by its bend
SAME_REST_DEG = 2.0      # rests this close are the same skeleton (our own rig): share hinges
RAMP = 8                 # frames over which a foot correction fades out beyond a contact
REACH = 0.999            # of the leg's length the IK never exceeds
PLAN_REACH = 0.99        # of the leg's length a held foot's anchor and the hips allow
MAX_DROP = 0.10          # m: the hips come down at most this far for a long stride
SPLIT = 0.02             # m: a source contact whose foot creeps further is split
MIN_BONE = 0.01          # m: a bone direction is measured toward a joint at least this far


@dataclass
class RetargetOptions:
    """How the floor motion and the feet are carried over."""

    root_motion: str = "path"     # "path": floor path exact, hips height scaled; "scale"
    root_bone: bool = True        # a root bone above the hips carries floor position + heading
    foot_lock: bool = True        # pin the source's contacts on the target
    floor: float = 0.0            # world height of the court floor

    def __post_init__(self) -> None:
        if self.root_motion not in ("path", "scale"):
            raise RetargetError(f"unknown root motion {self.root_motion!r}",
                                hint='use "path" (floor path exact) or "scale"')


@dataclass
class Retargeted:
    """A retargeted motion: pose-bone channels to key and the target's world joints."""

    rig: TargetRig
    report: MappingReport
    roles: dict[str, int]             # role -> target bone index (the roles in both rigs)
    aims: dict[str, str | None]       # role -> the role its direction points at (None: tip)
    keyed: list[int]                  # bone indices whose channels are keyed
    quaternions: np.ndarray           # (F, K, 4) pose-bone rotation (w, x, y, z)
    locations: np.ndarray             # (F, K, 3) pose-bone location
    moving: np.ndarray                # (K,) bool: location keyed
    heads: np.ndarray                 # (F, B, 3) world bone heads
    world: np.ndarray                 # (F, B, 3, 3) world bone rotations
    hips_point: np.ndarray            # (F, 3) the target's point that follows the source hips
    leg_ratio: float
    sole: dict[str, float]            # "toe" / "ankle" rest heights above the target's floor
    contacts: dict[str, list[tuple[int, int, str]]] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    hip_drop: np.ndarray | None = None   # (F,) m the hips came down for long strides

    def tip(self, bone: int) -> np.ndarray:
        """World tail (F, 3) of a bone."""
        heads0, rest_rot, tails = self.rig.world_rest()
        local = rest_rot[bone].T @ (tails[bone] - heads0[bone])
        return self.heads[:, bone] + self.world[:, bone] @ local


# ----------------------------------------------------------------------------- helpers
def _body_axes(points: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, up, forward) unit vectors from rest joint positions keyed by role."""
    left = unit(points["thigh.L"] - points["thigh.R"])
    top = points.get("neck", points["head"])
    up = top - points["hips"]
    up = unit(up - (up @ left) * left)
    return left, up, np.cross(left, up)


def _aim(role: str, both: set[str]) -> str | None:
    """The next role along ``role``'s chain mapped on both rigs (None: use the tip)."""
    nxt = AIM_ROLE.get(role)
    while nxt is not None and nxt not in both:
        nxt = AIM_ROLE.get(nxt)
    return nxt


def _aims(both: set[str], src_pts: dict[str, np.ndarray],
          tgt_pts: dict[str, np.ndarray]) -> dict[str, str | None]:
    """Per role the joint its direction is measured toward: the next role along its chain
    mapped on both rigs and at least ``MIN_BONE`` away on both rests (CMU's hips, lower back
    and hip joints start at one point), else None (the bone's tip)."""
    out = {}
    for role in both:
        nxt = _aim(role, both)
        while nxt is not None and min(np.linalg.norm(src_pts[nxt] - src_pts[role]),
                                      np.linalg.norm(tgt_pts[nxt] - tgt_pts[role])) < MIN_BONE:
            nxt = _aim(nxt, both)
        out[role] = nxt
    return out


def _parent_role(role: str, both: set[str]) -> str | None:
    up = PARENT_ROLE.get(role)
    while up is not None and up not in both:
        up = PARENT_ROLE.get(up)
    return up


def _source_hinge(src: WorldPose, upper: int, lower: int) -> np.ndarray | None:
    """World-at-rest hinge axis (flexion positive) of the joint between ``upper`` and
    ``lower``, learnt from how the lower segment turns against the upper one."""
    r0u, r0l = src.rest_rotations[upper], src.rest_rotations[lower]
    rel0 = r0u.T @ r0l
    e = np.einsum("ji,fjk->fik", rel0, np.einsum("fji,fjk->fik", src.rotations[:, upper],
                                                   src.rotations[:, lower]))
    v = rotation_vectors(e)
    mean = v.mean(axis=0)
    if np.degrees(np.linalg.norm(mean)) < MIN_HINGE_DEG:
        return None
    return r0l @ unit(mean)


def _target_hinge(a: np.ndarray, b: np.ndarray, forward: np.ndarray, knee: bool) -> np.ndarray:
    """Hinge of a target rest limb with segment directions a, b: its bend, or the convention
    (elbows flex forward, knees backward) when it is straight."""
    convention = unit(np.cross(forward, a) if knee else np.cross(a, forward))
    bend = np.cross(unit(a), unit(b))
    if np.degrees(np.arcsin(min(np.linalg.norm(bend), 1.0))) > BENT_REST_DEG \
            and bend @ convention > 0.0:
        return unit(bend)
    return convention


# ----------------------------------------------------------------------------- main
def retarget(src: WorldPose, rig: TargetRig, *, options: RetargetOptions | None = None,
             override: dict[str, str | None] | None = None, map_source: str = "bone map",
             source_report: MappingReport | None = None) -> Retargeted:
    """Retarget ``src`` onto ``rig``; raises ``RetargetError`` (with the report) when the
    rig cannot be mapped. Nothing is changed on failure: this only computes arrays.

    Four steps: map the bones, align the rests (``_Rests``: anatomical frames and the
    offsets ``K``), turn the source's motion into the target bones' world rotations
    (``_world_rotations``), place hips and root (``_place_body``); then the solver writes
    the pose-bone channels and the foot lock pins the contacts."""
    options = options or RetargetOptions()
    report = require(map_bones(rig.name, rig.bones, list(rig.parents), override,
                               map_source=map_source))
    sreport = source_report or require(map_bones("source", src.names, list(src.parents)))
    rests = _Rests(src, rig, {r: src.index(b) for r, b in sreport.mapped.items()},
                   {r: rig.index(b) for r, b in report.mapped.items()}, report)
    W = _world_rotations(src, rests)
    body = _place_body(src, rests, W, options, report)
    solved = _Solver(rig, W, rests.tgt_map, body.hips_head, body.root_world,
                     [r for r in BODY_ROLES if r in rests.both])
    heads, world = solved.pose()
    contacts: dict[str, list[tuple[int, int, str]]] = {}
    drop = np.zeros(len(heads))
    if options.foot_lock:
        contacts, drop = _lock_feet(src, rests, body, solved, heads, options.floor)
        heads, world = solved.pose()
    quats, locs, moving, keyed = solved.channels()
    return Retargeted(rig=rig, report=report,
                      roles={r: rests.tgt_map[r] for r in rests.both}, aims=rests.aims,
                      keyed=keyed, quaternions=quats, locations=locs, moving=moving,
                      heads=heads, world=world, hips_point=body.hips_point,
                      leg_ratio=body.ratio, sole=body.sole, contacts=contacts,
                      problems=rests.problems + report.problems, hip_drop=drop)


class _Rests:
    """Both rests side by side: roles mapped on both rigs, the joint each role's direction
    aims at, body axes, elbow/knee hinges and per role the offset ``K = B_s B_t^T`` between
    the source's and the target's anatomical frames."""

    def __init__(self, src: WorldPose, rig: TargetRig, src_map: dict[str, int],
                 tgt_map: dict[str, int], report: MappingReport) -> None:
        self.src, self.rig, self.src_map, self.tgt_map = src, rig, src_map, tgt_map
        self.both = {r for r in BODY_ROLES if r in src_map and r in tgt_map}
        if not {"hips", "thigh.L", "thigh.R", "head"} <= self.both:
            raise RetargetError("source and target share too few roles", report=report,
                                hint="the source needs hips, thighs and head too")
        P0 = src.rest_positions
        self.H0, self.T0, self.tails0 = rig.world_rest()
        self.s_pts = {r: P0[src_map[r]] for r in self.both}
        self.t_pts = {r: self.H0[tgt_map[r]] for r in self.both}
        self.aims = _aims(self.both, self.s_pts, self.t_pts)
        self.s_left, _, self.s_fwd = _body_axes(self.s_pts)
        self.t_left, t_up, self.t_fwd = _body_axes(self.t_pts)
        self.problems: list[Problem] = []
        if t_up[2] < 0.7:
            self.problems.append(Problem(
                f"rig {rig.name!r} does not stand upright at rest (up = "
                f"{np.round(t_up, 2).tolist()})", severity="warning",
                hint="limb twist assumes an upright T or A pose rest", where=f"rig {rig.name}"))
        self.same_rest = all(
            np.degrees(angle_between(self.src_aim(r), self.tgt_aim(r))) < SAME_REST_DEG
            for r in self.both) and np.degrees(angle_between(self.s_left, self.t_left)) \
            < SAME_REST_DEG
        self.hinges_s, self.hinges_t = self._hinges()
        self.K = self._offsets()

    def src_aim(self, role: str) -> np.ndarray:
        """World rest direction of a source role (toward its aim joint, else its tip)."""
        src, nxt, j = self.src, self.aims[role], self.src_map[role]
        P0, R0 = src.rest_positions, src.rest_rotations
        if nxt is not None:
            return P0[self.src_map[nxt]] - P0[j]
        if j in src.tips:
            return R0[j] @ src.tips[j]
        kids = [k for k, p in enumerate(src.parents) if p == j]
        return (P0[kids[0]] - P0[j]) if kids else R0[j] @ np.array([0.0, 1.0, 0.0])

    def tgt_aim(self, role: str) -> np.ndarray:
        """World rest direction of a target role."""
        nxt, b = self.aims[role], self.tgt_map[role]
        return (self.H0[self.tgt_map[nxt]] - self.H0[b]) if nxt is not None \
            else (self.tails0[b] - self.H0[b])

    def _hinges(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        hinges_s: dict[str, np.ndarray] = {}
        hinges_t: dict[str, np.ndarray] = {}
        for s in SIDES:
            for name, upper, lower, knee in ((f"elbow.{s}", f"upper_arm.{s}", f"lower_arm.{s}",
                                              False),
                                             (f"knee.{s}", f"thigh.{s}", f"shin.{s}", True)):
                ht = _target_hinge(self.tgt_aim(upper), self.tgt_aim(lower), self.t_fwd, knee)
                hs = _source_hinge(self.src, self.src_map[upper], self.src_map[lower])
                if hs is None:
                    hs = _target_hinge(self.src_aim(upper), self.src_aim(lower), self.s_fwd, knee)
                hinges_s[name], hinges_t[name] = hs, (hs if self.same_rest else ht)
        return hinges_s, hinges_t

    def _offsets(self) -> dict[str, np.ndarray]:
        R0 = self.src.rest_rotations

        def secondary(role: str, left, hinges) -> np.ndarray:
            return left if role in TORSO_ROLES else hinges[HINGE_OF[role]]

        K: dict[str, np.ndarray] = {}
        for role in self.both:
            if role.startswith("shoulder"):
                continue
            j, b = self.src_map[role], self.tgt_map[role]
            bs = frame(R0[j].T @ self.src_aim(role),
                       R0[j].T @ secondary(role, self.s_left, self.hinges_s))
            bt = frame(self.T0[b].T @ self.tgt_aim(role),
                       self.T0[b].T @ secondary(role, self.t_left, self.hinges_t))
            K[role] = bs @ bt.T
        return K


def _world_rotations(src: WorldPose, rests: _Rests) -> dict[str, np.ndarray]:
    """Per mapped role the target bone's world rotation (F, 3, 3): the source bone's
    rotation carried by ``K``, then the shortest arc that points it exactly where the source
    bone points; clavicles keep their parent's twist and only swing."""
    P, R, R0 = src.positions, src.rotations, src.rest_rotations
    T0 = rests.T0

    def src_dir(role: str) -> np.ndarray:
        nxt, j = rests.aims[role], rests.src_map[role]
        if nxt is not None:
            return P[:, rests.src_map[nxt]] - P[:, j]
        return R[:, j] @ (R0[j].T @ rests.src_aim(role))

    W: dict[str, np.ndarray] = {}
    for role in BODY_ROLES:
        if role not in rests.both:
            continue
        b = rests.tgt_map[role]
        u_t = T0[b].T @ rests.tgt_aim(role)
        if role in rests.K:
            w = R[:, rests.src_map[role]] @ rests.K[role]
        else:                                      # clavicle: parent's twist, own swing
            pr = _parent_role(role, rests.both)
            w = W[pr] @ (T0[rests.tgt_map[pr]].T @ T0[b])
        W[role] = arc(w @ u_t, src_dir(role)) @ w
    return W


@dataclass
class _Body:
    """Where the target's body stands: hips and root placement, leg ratio, sole heights."""

    ratio: float
    sole: dict[str, float]
    hips_point: np.ndarray
    hips_head: np.ndarray
    root_world: tuple[np.ndarray, np.ndarray] | None


def _place_body(src: WorldPose, rests: _Rests, W: dict[str, np.ndarray],
                options: RetargetOptions, report: MappingReport) -> _Body:
    """Hips by the root mode (floor path exact, or scaled), hip height by the leg-length
    ratio over the target's own ankle height; a ``root`` bone above the hips gets the floor
    position and heading."""
    P, R, R0 = src.positions, src.rotations, src.rest_rotations
    src_map, tgt_map, s_pts, t_pts = rests.src_map, rests.tgt_map, rests.s_pts, rests.t_pts
    H0, T0, rig = rests.H0, rests.T0, rests.rig
    F = src.num_frames

    def leg(pts, side):
        return (np.linalg.norm(pts[f"shin.{side}"] - pts[f"thigh.{side}"])
                + np.linalg.norm(pts[f"foot.{side}"] - pts[f"shin.{side}"]))

    ratio = float(np.mean([leg(t_pts, s) for s in SIDES]) / np.mean([leg(s_pts, s) for s in SIDES]))
    mid_s = 0.5 * (P[:, src_map["thigh.L"]] + P[:, src_map["thigh.R"]])
    hips_s = P[:, src_map["hips"]]
    # heights: the leg above the ankle scales by the ratio, the ankle stands at the target's
    # own ankle height (so a longer leg is not asked to be straighter than the source's)
    ankles = P[:, [src_map["foot.L"], src_map["foot.R"]], 2]
    src_ankle = float(np.percentile(ankles, 5)) - options.floor
    _, sole = _soles(H0, rests.tails0, tgt_map, rests.both)
    if rests.same_rest:         # the source's own skeleton: its rest says nothing of the floor
        toes = [src_map[f"toe.{s}"] for s in SIDES if f"toe.{s}" in rests.both]
        sole = {"ankle": src_ankle,
                "toe": float(np.percentile(P[:, toes, 2], 5)) - options.floor if toes
                else src_ankle}
    mid_t = np.empty_like(mid_s)
    mid_t[:, 2] = (mid_s[:, 2] - options.floor - src_ankle) * ratio + sole["ankle"] + options.floor
    if options.root_motion == "path":
        mid_t[:, :2] = mid_s[:, :2] + (1.0 - ratio) * (hips_s[:, :2] - mid_s[:, :2])
    else:
        start = hips_s[0, :2]
        mid_t[:, :2] = start + ratio * (mid_s[:, :2] - start)
    hips_point = mid_t + ratio * (hips_s - mid_s)
    hb = tgt_map["hips"]
    mid_t0 = 0.5 * (H0[tgt_map["thigh.L"]] + H0[tgt_map["thigh.R"]])
    hips_head = mid_t + W["hips"] @ (T0[hb].T @ (H0[hb] - mid_t0))

    root_world = None
    root = tgt_map.get("root") if "root" in report.mapped else None
    if options.root_bone and root is not None and _is_ancestor(rig.parents, root, hb):
        fwd = R[:, src_map["hips"]] @ (R0[src_map["hips"]].T @ rests.s_fwd)
        yaw = np.arctan2(fwd[:, 1], fwd[:, 0]) - np.arctan2(rests.t_fwd[1], rests.t_fwd[0])
        root_world = (rot_z(yaw) @ T0[root],
                      np.column_stack([hips_point[:, :2], np.full(F, options.floor)]))
    return _Body(ratio=ratio, sole=sole, hips_point=hips_point, hips_head=hips_head,
                 root_world=root_world)


def _soles(H0, tails0, tgt_map, both) -> tuple[float, dict[str, float]]:
    """The target rest's floor (its origin, or lower if its feet are) and the rest heights
    of ankle and toe joints above it."""
    pts = []
    for s in SIDES:
        pts.append(H0[tgt_map[f"foot.{s}"], 2])
        if f"toe.{s}" in both:
            pts += [H0[tgt_map[f"toe.{s}"], 2], tails0[tgt_map[f"toe.{s}"], 2]]
    floor = min(0.0, float(min(pts)))
    sole = {"ankle": float(np.mean([H0[tgt_map[f"foot.{s}"], 2] for s in SIDES]) - floor)}
    sole["toe"] = (float(np.mean([H0[tgt_map[f"toe.{s}"], 2] for s in SIDES]) - floor)
                   if all(f"toe.{s}" in both for s in SIDES) else sole["ankle"])
    return floor, sole


def _is_ancestor(parents: np.ndarray, a: int, b: int) -> bool:
    while b >= 0:
        b = int(parents[b])
        if b == a:
            return True
    return False


class _Solver:
    """Turns world rotations of the mapped bones (and hips/root placement) into pose-bone
    basis matrices, top-down through the target's whole hierarchy."""

    def __init__(self, rig: TargetRig, W: dict[str, np.ndarray], tgt_map: dict[str, int],
                 hips_head: np.ndarray, root_world, keyed_roles: list[str]) -> None:
        self.rig, self.W, self.map = rig, W, tgt_map
        self.hips_head, self.root_world = hips_head, root_world
        self.roles = keyed_roles
        m = rig.matrix_world
        self.scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
        self.obj_rot = m[:3, :3] / self.scale
        self.obj_inv = np.linalg.inv(m)
        self.F = len(hips_head)

    def _targets(self) -> dict[int, tuple[np.ndarray, np.ndarray | None]]:
        """bone -> (armature-space rotation (F,3,3), armature-space head (F,3) or None)."""
        inv_rot = self.obj_rot.T
        out = {}
        for role in self.roles:
            out[self.map[role]] = (inv_rot @ self.W[role], None)
        hb = self.map["hips"]
        out[hb] = (out[hb][0], self.hips_head @ self.obj_inv[:3, :3].T + self.obj_inv[:3, 3])
        if self.root_world is not None:
            rot, pos = self.root_world
            out[self.map["root"]] = (inv_rot @ rot, pos @ self.obj_inv[:3, :3].T
                                     + self.obj_inv[:3, 3])
        return out

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World heads (F, B, 3) and rotations (F, B, 3, 3) of every bone."""
        rig = self.rig
        targets = self._targets()
        n, F = len(rig.bones), self.F
        rest = rig.rest
        inv = np.linalg.inv(rest)
        arm = np.empty((F, n, 4, 4))
        basis = np.tile(np.eye(4), (F, n, 1, 1))
        for j, p in enumerate(rig.parents):
            base = np.broadcast_to(rest[j], (F, 4, 4)) if p < 0 else arm[:, p] @ (inv[p] @ rest[j])
            if j in targets:
                rot, head = targets[j]
                b = np.tile(np.eye(4), (F, 1, 1))
                b[:, :3, :3] = np.einsum("fji,fjk->fik", base[:, :3, :3], rot)
                if head is not None:
                    b[:, :3, 3] = np.einsum("fji,fj->fi", base[:, :3, :3], head - base[:, :3, 3])
                basis[:, j] = b
                arm[:, j] = base @ b
            else:
                arm[:, j] = base
        self.basis = basis
        m = rig.matrix_world
        heads = arm[:, :, :3, 3] @ m[:3, :3].T + m[:3, 3]
        world = np.einsum("ij,fbjk->fbik", self.obj_rot, arm[:, :, :3, :3])
        return heads, world

    def channels(self):
        keyed = sorted(self._targets())
        b = self.basis[:, keyed]
        quats = matrix_to_quat(b[..., :3, :3])
        # hemisphere continuity so interpolation never takes the long way round
        flip = np.sum(quats[1:] * quats[:-1], axis=-1) < 0.0
        sign = np.ones(quats.shape[:2])
        sign[1:] = np.cumprod(np.where(flip, -1.0, 1.0), axis=0)
        quats = quats * sign[..., None]
        locs = b[..., :3, 3]
        moving = np.abs(locs).max(axis=(0, 2)) > 1e-7
        return quats, locs, moving, keyed



def solve_pose(rig: TargetRig, rotations: dict[str, np.ndarray], roles: dict[str, int],
               hips_head: np.ndarray, root_world=None) -> tuple[np.ndarray, np.ndarray]:
    """World heads (F, B, 3) and rotations (F, B, 3, 3) of every bone of ``rig`` whose mapped
    bones (``roles``: role -> bone) take the world rotations ``rotations`` (role -> (F, 3, 3))
    with the hips head at ``hips_head``: the solver ``retarget`` keys with, for baselines
    posed on the same rig (``metrics.naive_copy``)."""
    return _Solver(rig, rotations, roles, hips_head, root_world, list(roles)).pose()

def _split_contacts(pos: np.ndarray, toe: int, ankle: int, mask: np.ndarray,
                    toe_mode: np.ndarray) -> list[tuple[int, int, str]]:
    """Contact runs (first, last, "toe"|"heel") of one source foot, split wherever the
    planted joint has crept more than ``SPLIT`` from where the piece began (a scene foot
    dragged along the plan's path is not one contact)."""
    out = []
    for a, b in contact_runs(mask):
        steps = toe_mode[a:max(a + 1, b)]
        mode = "toe" if steps.mean() >= 0.5 else "heel"
        p = pos[:, toe if mode == "toe" else ankle, :2]
        start = a
        for f in range(a + 1, b + 1):
            if np.linalg.norm(p[f] - p[start]) > SPLIT:
                if f - 1 - start >= 1:
                    out.append((start, f - 1, mode))
                start = f
        if b - start >= 1:
            out.append((start, b, mode))
    return out


@dataclass
class _FootGoal:
    """Where one target foot's ankle must be per frame (``goal``), the contacts it holds
    (first, last, "toe"|"heel") and the leg's bone indices and lengths."""

    runs: list[tuple[int, int, str]]
    goal: np.ndarray                  # (F, 3) ankle goal, world
    held: np.ndarray                  # (F,) bool: a contact holds the foot
    thigh: int
    shin: int
    foot: int
    lengths: tuple[float, float]      # thigh, shin


def _reachable_anchor(anchor: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                      iterations: int = 60) -> np.ndarray:
    """A floor point (2,) near ``anchor`` inside every disc (``centres`` (n, 2), ``radii``
    (n,)): alternating projections, which reach the discs' intersection when there is
    one and otherwise stop at a compromise (the hips then come down, ``_hip_drop``)."""
    x = anchor.copy()
    for _ in range(iterations):
        off = x - centres
        dist = np.linalg.norm(off, axis=1)
        over = dist - radii
        if over.max() <= 1e-5:
            break
        for k in np.flatnonzero(over > 0.0):
            d = x - centres[k]
            n = np.linalg.norm(d)
            if n > radii[k]:
                x = centres[k] + d * (radii[k] / max(n, 1e-12))
    return x


def _foot_goal(src: WorldPose, src_map, tgt_map, side: str, heads, sole: dict[str, float],
               ratio: float, floor: float, both: set[str],
               anchors: list[np.ndarray] | None = None) -> tuple[_FootGoal, list[np.ndarray]]:
    """The ankle goals of one target foot: the source's contacts pinned at the target's
    sole height, each at a floor point the leg reaches on every frame of the contact (the
    mean of the unlocked foot if it can; ``anchors`` reuses earlier ones), the corrections
    carried between contacts and faded out beyond them, the foot kept above the floor."""
    th, sh, ft = (tgt_map[f"{r}.{side}"] for r in ("thigh", "shin", "foot"))
    toe_role = f"toe.{side}"
    s_ank = src_map[f"foot.{side}"]
    s_toe = src_map[toe_role] if toe_role in both else s_ank
    t_toe = tgt_map[toe_role] if toe_role in both else ft
    F = len(heads)
    planted, toe_mode = contact_steps(src.positions, s_toe, s_ank, [])
    frame_mask = np.zeros(F, dtype=bool)
    frame_mask[:-1] |= planted
    frame_mask[1:] |= planted
    src_toe_z, src_ank_z = src.positions[:, s_toe, 2], src.positions[:, s_ank, 2]
    low = frame_mask if frame_mask.any() else np.ones(F, dtype=bool)
    s_sole_toe = float(np.median(src_toe_z[low]) - floor)
    s_sole_ank = float(np.median(src_ank_z[low]) - floor)
    H, A, T = heads[:, th], heads[:, ft], heads[:, t_toe]
    l1 = float(np.linalg.norm(heads[0, sh] - H[0]))
    l2 = float(np.linalg.norm(A[0] - heads[0, sh]))
    reach = PLAN_REACH * (l1 + l2)
    delta = np.zeros((F, 3))
    keys = np.zeros(F, dtype=bool)
    runs, used = [], []
    for n, (a, b, mode) in enumerate(_split_contacts(src.positions, s_toe, s_ank, frame_mask,
                                                     toe_mode)):
        p = T if mode == "toe" else A
        z_src = src_toe_z if mode == "toe" else src_ank_z
        z0 = (s_sole_toe if mode == "toe" else s_sole_ank)
        want = np.empty((b - a + 1, 3))
        want[:, 2] = floor + sole["toe" if mode == "toe" else "ankle"] \
            + np.maximum(z_src[a:b + 1] - floor - z0, 0.0) * ratio
        if anchors is not None:
            anchor = anchors[n]
        else:
            # the ankle sits at the anchor plus the foot's own offset (its orientation is
            # the source's); every frame the leg reaches it within ``PLAN_REACH``
            off = (A - p)[a:b + 1]
            dz = want[:, 2] + off[:, 2] - H[a:b + 1, 2]
            radii = np.sqrt(np.maximum(reach ** 2 - dz ** 2, 0.0))
            anchor = _reachable_anchor(p[a:b + 1, :2].mean(axis=0),
                                       H[a:b + 1, :2] - off[:, :2], radii)
        used.append(anchor)
        want[:, :2] = anchor
        delta[a:b + 1] = want - p[a:b + 1]
        keys[a:b + 1] = True
        runs.append((a, b, mode))
    if keys.any():
        frames = np.arange(F)
        idx = np.flatnonzero(keys)
        delta = np.column_stack([np.interp(frames, idx, delta[idx, c]) for c in range(3)])
        # between contacts the correction moves from one to the next; before the first and
        # after the last it fades out over RAMP frames
        dist = np.where(frames < idx[0], idx[0] - frames, np.where(frames > idx[-1],
                                                                     frames - idx[-1], 0))
        delta *= np.clip(1.0 - dist / RAMP, 0.0, 1.0)[:, None]
    # keep the foot above the floor everywhere
    lift = np.maximum.reduce([np.zeros(F), floor + sole["toe"] - (T[:, 2] + delta[:, 2]),
                              floor + sole["ankle"] - (A[:, 2] + delta[:, 2])])
    delta[:, 2] += lift
    return _FootGoal(runs=runs, goal=A + delta, held=keys, thigh=th, shin=sh, foot=ft,
                     lengths=(l1, l2)), used


def _hip_drop(goals: list[_FootGoal], heads: np.ndarray) -> np.ndarray:
    """How far (F,) the hips come down so every held ankle goal is within ``PLAN_REACH`` of
    its leg: a longer stride than the target's legs span (the floor path is the source's,
    the legs are not) is taken by bending both knees, as a person does, not by sliding the
    planted foot. Smooth: a running maximum over ``RAMP`` frames either side, then their
    mean, which never falls below the drop a frame needs."""
    F = len(heads)
    need = np.zeros(F)
    for g in goals:
        reach = PLAN_REACH * sum(g.lengths)
        H = heads[:, g.thigh]
        h = np.linalg.norm(g.goal[:, :2] - H[:, :2], axis=1)
        dz = H[:, 2] - g.goal[:, 2]
        d = dz - np.sqrt(np.maximum(reach ** 2 - h ** 2, 0.0))
        need = np.maximum(need, np.where(g.held, np.clip(d, 0.0, MAX_DROP), 0.0))
    if not need.any():
        return need
    pad = np.pad(need, RAMP, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(pad, 2 * RAMP + 1)
    peak = np.pad(windows.max(axis=1), RAMP, mode="edge")
    smooth = np.lib.stride_tricks.sliding_window_view(peak, 2 * RAMP + 1).mean(axis=1)
    return np.maximum(smooth, need)


def _two_bone_ik(g: _FootGoal, side: str, solved: _Solver, heads) -> None:
    """Bend thigh and shin so the ankle reaches its goal (knee in the plane of hip, old knee
    and goal; the foot keeps its world orientation)."""
    H, K, A = heads[:, g.thigh], heads[:, g.shin], heads[:, g.foot]
    F = len(heads)
    l1, l2 = g.lengths
    to_goal = g.goal - H
    d = np.linalg.norm(to_goal, axis=1)
    d_max = REACH * (l1 + l2)
    d_c = np.clip(d, abs(l1 - l2) + 1e-6, d_max)
    u = to_goal / np.maximum(d, 1e-9)[:, None]
    bend = (K - H) - np.sum((K - H) * u, axis=1, keepdims=True) * u
    weak = np.linalg.norm(bend, axis=1) < 1e-4        # straight leg: keep the last bend
    v = unit(bend)
    if weak.any() and not weak.all():
        last = np.maximum.accumulate(np.where(~weak, np.arange(F), -1))
        last[last < 0] = int(np.argmax(~weak))
        v = v[last]
        v = unit(v - np.sum(v * u, axis=1, keepdims=True) * u)
    cos_a = np.clip((l1 ** 2 + d_c ** 2 - l2 ** 2) / (2 * l1 * d_c), -1.0, 1.0)
    K_new = H + l1 * (cos_a[:, None] * u + np.sqrt(1 - cos_a ** 2)[:, None] * v)
    goal_c = H + u * d_c[:, None]
    r_thigh = arc(K - H, K_new - H)
    shin_old = r_thigh @ (A - K)[..., None]
    r_shin = arc(shin_old[..., 0], goal_c - K_new)
    W = solved.W
    W[f"thigh.{side}"] = r_thigh @ W[f"thigh.{side}"]
    W[f"shin.{side}"] = r_shin @ r_thigh @ W[f"shin.{side}"]


def _lock_feet(src: WorldPose, rests: _Rests, body: _Body, solved: _Solver, heads: np.ndarray,
               floor: float) -> tuple[dict[str, list[tuple[int, int, str]]], np.ndarray]:
    """Pin the source's contacts on the target: anchors the legs reach, the hips lowered
    where a stride is still too long for them, then a two-bone IK per leg (changes
    ``solved`` and ``body``)."""
    args = (rests.src_map, rests.tgt_map)
    first = {s: _foot_goal(src, *args, s, heads, body.sole, body.ratio, floor, rests.both)
             for s in SIDES}
    drop = _hip_drop([g for g, _ in first.values()], heads)
    goals = {s: g for s, (g, _) in first.items()}
    if drop.any():
        solved.hips_head = solved.hips_head - drop[:, None] * np.array([0.0, 0.0, 1.0])
        body.hips_point = body.hips_point - drop[:, None] * np.array([0.0, 0.0, 1.0])
        heads, _ = solved.pose()
        goals = {s: _foot_goal(src, *args, s, heads, body.sole, body.ratio, floor, rests.both,
                               anchors=used)[0] for s, (_, used) in first.items()}
    for s, g in goals.items():
        _two_bone_ik(g, s, solved, heads)
    return {s: g.runs for s, g in goals.items()}, drop
