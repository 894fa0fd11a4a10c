"""Engine retarget (no bpy): name detection, bone maps, refusal, world-space rest alignment,
root modes, foot lock on the target and the ball on the target hands, on real scene motion
(``scene_support.line_plan`` lays real SNU clips along their capture paths)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from motion_grammar_addon.retarget import (RetargetError, RetargetOptions, load_map, map_bones,
                                           retarget, retarget_play, rig_from_points,
                                           scene_poses)
from motion_grammar_addon.retarget import metrics as M
from motion_grammar_addon.retarget.ball import source_palms, target_palms
from motion_grammar_addon.retarget.geometry import rotation_vectors
from motion_grammar_addon.scene.evaluate import evaluate_plan

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import retarget_rigs as rr  # noqa: E402
import scene_support  # noqa: E402

CMU31 = ["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RHipJoint",
         "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "LowerBack", "Spine", "Spine1",
         "Neck", "Neck1", "Head", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
         "LeftFingerBase", "LeftHandIndex1", "LThumb", "RightShoulder", "RightArm",
         "RightForeArm", "RightHand", "RightFingerBase", "RightHandIndex1", "RThumb"]
CMU31_PARENTS = [-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 15, 13, 17, 18, 19, 20,
                 21, 20, 13, 24, 25, 26, 27, 28, 27]
SMPLX = ["pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
         "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
         "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow",
         "right_elbow", "left_wrist", "right_wrist"]
SMPLX_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]


@pytest.fixture(scope="module")
def scene(sample_library):
    plan = scene_support.line_plan(sample_library)
    motion = evaluate_plan(plan, sample_library)
    return plan, scene_poses(motion), motion.ball


def _rig(name="rig", **kw):
    bones, parents, heads, tails, rolls = rr.rig_table(**kw)
    return rig_from_points(name, bones, parents, heads, tails, rolls)


# ----------------------------------------------------------------------------- mapping
@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1:", ""])
def test_mixamo_names_any_prefix(prefix):
    rig = _rig(names=rr.MIXAMO, prefix=prefix)
    report = map_bones("m", rig.bones, list(rig.parents))
    assert report.ok and report.convention == "mixamo" and not report.unmapped
    assert report.mapped["toe.L"] == prefix + "LeftToeBase"


def test_conventions_detected(sample_library):
    snu = map_bones("snu", sample_library.skeleton.names, list(sample_library.skeleton.parents))
    assert snu.convention == "snu" and not snu.unmapped
    cmu = map_bones("cmu", CMU31, CMU31_PARENTS)
    assert cmu.ok and cmu.convention == "cmu" and cmu.mapped["spine"] == "LowerBack"
    assert cmu.mapped["neck"] == "Neck" and cmu.mapped["toe.R"] == "RightToeBase"
    smpl = map_bones("smplx", SMPLX, SMPLX_PARENTS)
    assert smpl.ok and smpl.convention == "smplx" and smpl.mapped["upper_arm.L"] == "left_shoulder"
    ue4 = _rig(names=rr.UNREAL, twist=rr.UNREAL_TWIST, root="root")
    rep = map_bones("ue4", ue4.bones, list(ue4.parents))
    assert rep.ok and rep.convention == "unreal4" and rep.mapped["root"] == "root"
    assert rep.mapped["lower_arm.L"] == "lowerarm_l"                 # not the twist bone
    ue5 = dict(rr.UNREAL, chest="spine_03", upper_chest="spine_05")
    bones = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "spine_04", "spine_05"]
    extra = [n for n in ue5.values() if n not in bones]
    rep = map_bones("ue5", bones + extra, [-1, 0, 1, 2, 3, 4, 5] + [1] * len(extra))
    assert rep.convention == "unreal5" and rep.mapped["upper_chest"] == "spine_05"


def test_rigify_deform_names():
    names = {"hips": "DEF-spine", "spine": "DEF-spine.001", "chest": "DEF-spine.002",
             "upper_chest": "DEF-spine.003", "neck": "DEF-spine.004", "head": "DEF-spine.006"}
    for s in "LR":
        names.update({f"shoulder.{s}": f"DEF-shoulder.{s}", f"upper_arm.{s}": f"DEF-upper_arm.{s}",
                      f"lower_arm.{s}": f"DEF-forearm.{s}", f"hand.{s}": f"DEF-hand.{s}",
                      f"thigh.{s}": f"DEF-thigh.{s}", f"shin.{s}": f"DEF-shin.{s}",
                      f"foot.{s}": f"DEF-foot.{s}", f"toe.{s}": f"DEF-toe.{s}"})
    rig = _rig(names=names)
    rep = map_bones("rigify", rig.bones, list(rig.parents))
    assert rep.ok and rep.convention == "rigify_deform" and not rep.unmapped


def test_keyword_fallback_and_ambiguity():
    biped = {r: n for r, n in zip(rr.ROLE_ORDER, [
        "Bip01 Pelvis", "Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2", "Bip01 Neck", "Bip01 Head",
        "Bip01 L Clavicle", "Bip01 L UpperArm", "Bip01 L Forearm", "Bip01 L Hand",
        "Bip01 R Clavicle", "Bip01 R UpperArm", "Bip01 R Forearm", "Bip01 R Hand",
        "Bip01 L Thigh", "Bip01 L Calf", "Bip01 L Foot", "Bip01 L Toe0",
        "Bip01 R Thigh", "Bip01 R Calf", "Bip01 R Foot", "Bip01 R Toe0"])}
    rig = _rig(names=biped)
    rep = map_bones("biped", rig.bones, list(rig.parents))
    assert rep.ok and rep.mapped["shin.L"] == "Bip01 L Calf" and rep.mapped["toe.R"] == "Bip01 R Toe0"
    assert rep.how["shin.L"] == "keyword"
    # two namespaces of the same Mixamo rig: reported as ambiguous, still mapped
    rig = _rig(names=rr.MIXAMO, prefix="mixamorig:")
    bones = rig.bones + ["mixamorig1:Hips"]
    rep = map_bones("two", bones, list(rig.parents) + [-1])
    assert "hips" in rep.ambiguous and rep.mapped["hips"] == "mixamorig:Hips"
    assert any("several bones" in p.message for p in rep.problems)
    assert "ambiguous hips" in rep.text()


def test_unmappable_rig_report():
    rep = map_bones("crane", ["mast", "jib", "hook"], [-1, 0, 1])
    assert not rep.ok and "hips" in rep.unmapped and "thigh.L" in rep.unmapped
    assert "crane" in str(rep.problems[0]) and "bone map" in rep.problems[0].hint


def test_bone_map_file(tmp_path):
    rig = _rig(names={r: f"b{i}" for i, r in enumerate(rr.ROLE_ORDER)})
    assert not map_bones("studio", rig.bones, list(rig.parents)).ok
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"roles": {r: f"b{i}" for i, r in enumerate(rr.ROLE_ORDER)}}))
    rep = map_bones("studio", rig.bones, list(rig.parents), load_map(path))
    assert rep.ok and rep.how["hips"] == "map" and not rep.unmapped
    path.write_text(json.dumps({"hips": "nope"}))
    rep = map_bones("studio", rig.bones, list(rig.parents), load_map(path))
    assert any("'nope'" in p.message for p in rep.problems)
    path.write_text(json.dumps({"pelvis": "b0"}))
    with pytest.raises(RetargetError, match="unknown roles: pelvis"):
        load_map(path)
    path.write_text("{not json")
    with pytest.raises(RetargetError, match="not valid JSON"):
        load_map(path)
    with pytest.raises(RetargetError, match="does not exist"):
        load_map(tmp_path / "missing.json")


# ----------------------------------------------------------------------------- retarget
def test_own_rig_is_exact(scene, sample_library):
    """Onto a rig of the source skeleton itself (any bone rolls) nothing moves."""
    _, poses, _ = scene
    src = poses["A1"]
    sk = sample_library.skeleton
    heads = src.rest_positions
    tails = np.array([heads[[k for k, p in enumerate(sk.parents) if p == j][0]]
                      if j in sk.parents else heads[j] + sk.end_sites[j]
                      for j in range(len(sk.names))])
    rolls = np.random.default_rng(0).uniform(-3, 3, len(heads))
    rig = rig_from_points("own", sk.names, list(sk.parents), heads, tails, rolls)
    res = retarget(src, rig, options=RetargetOptions(foot_lock=False))
    assert np.abs(res.heads - src.positions).max() < 1e-9
    assert res.leg_ratio == pytest.approx(1.0)


@pytest.mark.parametrize("kw", [dict(names=rr.MIXAMO, seed=1),
                                dict(names=rr.MIXAMO, scale=1.2, arm_drop_deg=45, bend_deg=8, seed=2),
                                dict(names=rr.UNREAL, twist=rr.UNREAL_TWIST, root="root",
                                     scale=0.9, seed=3)],
                         ids=["t-pose", "a-pose-1.2x", "unreal-0.9x"])
def test_measures(scene, kw):
    plan, poses, ball = scene
    rigs = {pid: _rig(**kw) for pid in poses}
    out = retarget_play(poses, rigs, ball=ball)
    sp, tp = [], []
    for p in plan["players"]:
        pid = p["id"]
        src = out.sources[pid]
        # measured on the baked output (the keyed channels evaluated alone), world space
        res = M.baked(out.results[pid])
        assert np.abs(res.heads - out.results[pid].heads).max() < 1e-6
        free, locked = M.direction_errors(src, out.source_names, res)
        assert np.median(free) <= 1.0 and np.percentile(free, 95) <= 3.0
        naive = M.naive_copy(src, out.source_names, res)
        assert np.median(M.naive_direction_errors(src, out.source_names, res, naive)) > 10.0
        assert M.hips_path_error(res, np.asarray(p["root_path"])) <= 0.01
        drift = M.foot_drift(res)
        assert len(drift) > 5 and drift.max() <= 0.015, (pid, drift.max())   # every contact
        assert (M.contact_slide(res) <= drift + 1e-9).all()
        assert M.penetration(res.heads, res.roles, res.sole) <= 0.005
        a, b = source_palms(src, out.source_names), target_palms(res)
        sp.append((a["L"], a["R"]))
        tp.append((b["L"], b["R"]))
    err = M.ball_hand_error(ball, out.ball, sp, tp)
    assert len(err) > 10 and err.max() <= 0.03
    assert M.ball_hand_error(ball, ball, sp, tp).max() > 0.03       # the baseline misses


@pytest.mark.parametrize("scale", [0.5, 0.6])
def test_short_legs_keep_every_contact(scene, scale):
    """A rig with much shorter legs on the plan's exact floor path: a planted foot would be
    out of reach late in a contact (3-8 cm of slide before the fix); the anchor is chosen
    where the leg reaches it all contact long and the hips come down where even that is not
    enough, smoothly, the floor path untouched."""
    plan, poses, _ = scene
    rig = _rig(names=rr.UNREAL, twist=rr.UNREAL_TWIST, root="root", scale=scale, seed=3)
    out = retarget_play(poses, {pid: rig for pid in poses})
    dropped = 0.0
    for p in plan["players"]:
        solved = out.results[p["id"]]
        res = M.baked(solved)
        drift = M.foot_drift(res)
        assert len(drift) > 5 and drift.max() <= 0.015, (p["id"], drift.max())
        assert M.hips_path_error(res, np.asarray(p["root_path"])) <= 0.01
        assert M.penetration(res.heads, res.roles, res.sole) <= 0.005
        assert np.abs(np.diff(solved.hip_drop)).max() <= 0.01      # no jerk: <= 1 cm a frame
        dropped = max(dropped, float(solved.hip_drop.max()))
    assert dropped > 0.01 if scale == 0.5 else dropped >= 0.0


def test_rolls_do_not_matter(scene):
    _, poses, _ = scene
    a = retarget(poses["A2"], _rig(names=rr.MIXAMO, scale=1.1))
    b = retarget(poses["A2"], _rig(names=rr.MIXAMO, scale=1.1, seed=9))
    assert np.abs(a.heads - b.heads).max() < 1e-9


def test_elbows_and_knees_bend_about_the_target_hinge(scene):
    """No twisted limbs: the forearm turns about the target's elbow hinge (forward flexion)."""
    _, poses, _ = scene
    for kw in (dict(names=rr.MIXAMO, seed=1), dict(names=rr.MIXAMO, arm_drop_deg=45, seed=2)):
        rig = _rig(**kw)
        res = retarget(poses["A1"], rig)
        heads0, rot0, _ = rig.world_rest()
        for upper, lower, knee in (("upper_arm.L", "lower_arm.L", False),
                                   ("thigh.R", "shin.R", True)):
            u, l = res.roles[upper], res.roles[lower]
            rel = np.einsum("fji,fjk->fik", res.world[:, u], res.world[:, l]) @ (rot0[u].T @ rot0[l]).T
            v = rotation_vectors(rel)
            ang = np.linalg.norm(v, axis=1)
            bent = ang > np.radians(20)
            assert bent.sum() > 10
            a = heads0[l] - heads0[u]
            fwd = np.array([0.0, -1.0, 0.0])
            hinge = np.cross(fwd, a) if knee else np.cross(a, fwd)
            local = rot0[u].T @ (hinge / np.linalg.norm(hinge))
            cos = (v[bent] / ang[bent, None]) @ local
            assert np.degrees(np.arccos(np.clip(np.median(cos), -1, 1))) < 5.0


def test_root_modes(scene):
    plan, poses, _ = scene
    src = poses["A1"]
    root = np.asarray(plan["players"][0]["root_path"])
    big = _rig(names=rr.UNREAL, twist=rr.UNREAL_TWIST, root="root", scale=1.3)
    path = retarget(src, big)
    hips = src.positions[:, src.index("Hips")]
    assert M.hips_path_error(path, hips) < 1e-9                     # the source's floor path
    assert M.hips_path_error(path, root) < 0.01                     # (stitched) = the plan's
    ankle = np.percentile(src.positions[:, [src.index("LeftFoot"), src.index("RightFoot")], 2], 5)
    assert path.hips_point[:, 2] == pytest.approx((hips[:, 2] - ankle) * path.leg_ratio
                                                  + path.sole["ankle"])
    scaled = retarget(src, big, options=RetargetOptions(root_motion="scale"))
    travel = np.linalg.norm(scaled.hips_point[-1, :2] - scaled.hips_point[0, :2])
    assert travel == pytest.approx(path.leg_ratio * np.linalg.norm(hips[-1, :2] - hips[0, :2]),
                                   rel=0.05)
    # the root bone carries the floor motion: under the hips, on the floor, turning with them
    r = path.rig.index("root")
    assert np.abs(path.heads[:, r, :2] - path.hips_point[:, :2]).max() < 1e-9
    assert np.abs(path.heads[:, r, 2]).max() < 1e-9
    assert np.ptp(path.world[:, r, 0, 0]) > 0.1
    still = retarget(src, big, options=RetargetOptions(root_bone=False))
    assert np.abs(still.heads[:, r]).max() < 1e-9
    body = [b for b in range(len(big.bones)) if b != r]
    assert np.abs(still.heads[:, body] - path.heads[:, body]).max() < 1e-6   # same body


def test_unmappable_rig_is_refused(scene):
    _, poses, _ = scene
    crane = rig_from_points("crane", ["mast", "jib"], [-1, 0], np.zeros((2, 3)),
                            np.array([[0, 0, 1.0], [0, 0, 2.0]]))
    with pytest.raises(RetargetError) as info:
        retarget_play(poses, {"A1": _rig(names=rr.MIXAMO), "A2": crane})
    assert info.value.report is not None and "hips" in info.value.report.unmapped
    with pytest.raises(RetargetError, match="no player 'Z9'"):
        retarget_play(poses, {"Z9": _rig(names=rr.MIXAMO)})
