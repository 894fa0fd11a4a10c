"""Retarget quality and speed on the shipped plays, beside a naive rotation copy.

For every shipped play (synthesised with seed 0) and three target rigs with other rests,
rolls and proportions (a Mixamo-named T pose at 1.0x, an A pose with bent elbows and knees
at 1.2x, an Unreal mannequin with twist bones and a root at 0.9x), it prints:

* direction: angle between each mapped bone's world direction on the source and on the
  target, arms/torso/head, legs outside foot locks and legs during foot locks apart;
* hips: the target's hips point against the plan's root path on the floor (RMS);
* drift: how far a pinned foot joint moves during each contact (per contact);
* penetration: how deep a toe or ankle goes below its rest height above the floor;
* ball: change of the ball's distance to the holding palm during holds;

each beside the naive copy (the source's world rotation change from rest copied bone for
bone, the hips at the source's hips, the ball left where it was). Then the time to retarget
10 players x 300 frames, and, with bpy importable, to retarget and bake them into actions on
copies of a Mixamo-named armature; ratios against the scene evaluation of the same players
(``scene.evaluate.evaluate_plan``) in the same process. The speed goal (10 players x 300
frames retarget + bake in at most 5 s) is the line starting ``SPEED GOAL``.

    .venv/bin/python bench/bench_retarget.py [--time-limit 4] [--plans DIR] [--plays DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from motion_grammar_addon.library import default_library_path, load_library  # noqa: E402
from motion_grammar_addon.retarget import metrics as M  # noqa: E402
from motion_grammar_addon.retarget import (rig_from_points, retarget_play,  # noqa: E402
                                           scene_poses)
from motion_grammar_addon.retarget.ball import source_palms, target_palms  # noqa: E402
from motion_grammar_addon.retarget.roles import SIDES  # noqa: E402
from motion_grammar_addon.scene.evaluate import evaluate_plan  # noqa: E402
import retarget_rigs as rr  # noqa: E402

RIGS = {
    "mixamo T 1.0x": dict(names=rr.MIXAMO, prefix="mixamorig:", seed=1),
    "A pose 1.2x": dict(names=rr.MIXAMO, scale=1.2, arm_drop_deg=45, bend_deg=8, seed=2),
    "unreal 0.9x": dict(names=rr.UNREAL, twist=rr.UNREAL_TWIST, root="root", scale=0.9, seed=3),
}


def rig(name: str):
    bones, parents, heads, tails, rolls = rr.rig_table(**RIGS[name])
    return rig_from_points(name, bones, parents, heads, tails, rolls)


SHIPPED_PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"


def plans(lib, time_limit: float, folder: Path | None, plays: Path = SHIPPED_PLAYS):
    from motion_grammar_addon.synthesis import synthesize
    for path in sorted(plays.glob("*.json")):
        cached = folder / f"{path.stem}.plan.json" if folder else None
        if cached is not None and cached.is_file():
            yield path.stem, json.loads(cached.read_text())
            continue
        plan = synthesize(path, lib, seed=0, time_limit=time_limit, chains=2).plan
        if cached is not None:
            cached.write_text(json.dumps(plan))
        yield path.stem, plan


class Pool:
    def __init__(self):
        self.rows: dict[str, list[np.ndarray]] = {}
        self.worst = (0.0, "")         # the largest foot drift: (m, which contact)

    def add(self, key: str, values) -> None:
        self.rows.setdefault(key, []).append(np.atleast_1d(np.asarray(values, dtype=float)))

    def get(self, key: str) -> np.ndarray:
        return np.concatenate(self.rows.get(key, [np.zeros(0)]))


def measure(lib, named_plans) -> dict[str, Pool]:
    pools = {name: Pool() for name in RIGS}
    for play, plan in named_plans:
        motion = evaluate_plan(plan, lib)
        poses = scene_poses(motion)
        ball = motion.ball
        roots = {p["id"]: np.asarray(p["root_path"]) for p in plan["players"]}
        for name in RIGS:
            pool = pools[name]
            out = retarget_play(poses, {pid: rig(name) for pid in poses}, ball=ball)
            sp, tp, npalm = [], [], []
            for pid, solved in out.results.items():
                src = out.sources[pid]
                # every measure on the baked output: the keyed channels evaluated alone
                res = M.baked(solved)
                pool.add("bake vs solve", np.abs(res.heads - solved.heads).max())
                _, locked = M.direction_errors(src, out.source_names, res)
                pool.add("dir all-but-legs", _non_leg(src, out.source_names, res))
                pool.add("dir legs free", _legs_free(src, out.source_names, res))
                pool.add("dir legs locked", locked)
                naive = M.naive_copy(src, out.source_names, res)
                pool.add("naive dir", M.naive_direction_errors(src, out.source_names, res, naive))
                pool.add("hips", M.hips_path_error(res, roots[pid]))
                pool.add("naive hips", M.hips_path_error(naive, roots[pid]))
                drift = M.foot_drift(res)
                pool.add("drift", drift)
                pool.add("slide", M.contact_slide(res))
                pool.add("hip drop", solved.hip_drop.max())
                if len(drift) and drift.max() > pool.worst[0]:
                    k = int(np.argmax(drift))
                    runs = [(s, r) for s in SIDES for r in res.contacts.get(s, [])]
                    pool.worst = (float(drift.max()), f"{play} {pid} {runs[k][0]} frames "
                                    f"{runs[k][1][0]}-{runs[k][1][1]} ({runs[k][1][2]})")
                pool.add("naive drift", M.contact_drift(naive.heads, res.roles, res.contacts))
                pool.add("pen", M.penetration(res.heads, res.roles, res.sole))
                pool.add("naive pen", M.penetration(naive.heads, res.roles, res.sole))
                a, b = source_palms(src, out.source_names), target_palms(res)
                sp.append((a["L"], a["R"]))
                tp.append((b["L"], b["R"]))
            pool.add("ball", M.ball_hand_error(ball, out.ball, sp, tp))
            pool.add("naive ball", M.ball_hand_error(ball, ball, sp, tp))
    return pools


def _split(src, names, res):
    from motion_grammar_addon.retarget.geometry import angle_between
    legs_free, rest = [], []
    for role in res.roles:
        err = np.degrees(angle_between(M._source_dir(src, names, role, res.aims), M._target_dir(res, role)))
        if role[:-2] in ("thigh", "shin"):
            legs_free.append(err[~M.locked_frames(res, role[-1], src.num_frames)])
        else:
            rest.append(err)
    return np.concatenate(rest), np.concatenate(legs_free)


def _non_leg(src, names, res):
    return _split(src, names, res)[0]


def _legs_free(src, names, res):
    return _split(src, names, res)[1]


def report(pools: dict[str, Pool]) -> None:
    print(f"{'rig':<16} {'measure':<34} {'retarget':>16} {'naive copy':>16}  goal")
    for name, pool in pools.items():
        def row(label, ours, theirs, goal, scale=1.0, unit=""):
            print(f"{name:<16} {label:<34} {ours * scale:>14.2f}{unit:>2} "
                  f"{theirs * scale if theirs is not None else float('nan'):>14.2f}{unit:>2}  {goal}")
        d, nd = pool.get("dir all-but-legs"), pool.get("naive dir")
        row("direction median, arms/torso/head", np.median(d), np.median(nd), "<= 1 deg", unit="°")
        row("direction p95, arms/torso/head", np.percentile(d, 95), np.percentile(nd, 95), "<= 3 deg", unit="°")
        lf, ll = pool.get("dir legs free"), pool.get("dir legs locked")
        row("direction median/p95 legs (free)", np.median(lf), np.percentile(lf, 95), "(p95 in 2nd col)", unit="°")
        row("direction median/p95 legs (locked)", np.median(ll), np.percentile(ll, 95), "(apart)", unit="°")
        row("hips floor path RMS (worst player)", pool.get("hips").max(), pool.get("naive hips").max(), "<= 1 cm", 100, "cm")
        dr, ndr = pool.get("drift"), pool.get("naive drift")
        row("foot drift per contact p95", np.percentile(dr, 95), np.percentile(ndr, 95), "<= 1.5 cm", 100, "cm")
        row("foot drift per contact max", dr.max(), ndr.max(), f"({len(dr)} contacts)", 100, "cm")
        sl = pool.get("slide")
        row("foot slide per contact max (pairwise)", sl.max(), None, "(<= drift)", 100, "cm")
        worst = pool.worst
        print(f"{name:<16} {'worst contact':<34} {worst[0] * 100:>14.2f}cm  {worst[1]}")
        row("hips lowered for long strides, max", pool.get("hip drop").max(), None, "", 100, "cm")
        row("baked joints vs solve, max", pool.get("bake vs solve").max(), None, "(m)", 100, "cm")
        row("floor penetration max", pool.get("pen").max(), pool.get("naive pen").max(), "<= 0.5 cm", 100, "cm")
        b, nb = pool.get("ball"), pool.get("naive ball")
        row("ball to hand during holds max", b.max(), nb.max(), f"<= 3 cm ({len(b)} frames)", 100, "cm")


def timing(lib, named_plans) -> None:
    """10 players x 300 frames: the plays' players, their frames repeated to 300."""
    players = []
    for _, plan in named_plans:
        for pid, pose in scene_poses(evaluate_plan(plan, lib)).items():
            players.append((plan, pid, pose))
    players = players[:10]
    from motion_grammar_addon.retarget.records import WorldPose
    poses = {}
    for k, (_, pid, p) in enumerate(players):
        idx = np.arange(300) % p.num_frames
        poses[f"P{k}"] = WorldPose(p.names, p.parents, p.positions[idx], p.rotations[idx],
                                   p.rest_positions, p.rest_rotations, p.tips, p.fps)
    t0 = time.perf_counter()
    for plan, _, _ in players:
        evaluate_plan(plan, lib)
    t_scene = time.perf_counter() - t0
    target = rig("mixamo T 1.0x")
    t0 = time.perf_counter()
    out = retarget_play(poses, {pid: target for pid in poses})
    t_engine = time.perf_counter() - t0
    print(f"\nretarget 10 players x 300 frames: {t_engine:.2f} s "
          f"(scene evaluation of the plays they come from: {t_scene:.2f} s, ratio "
          f"{t_engine / t_scene:.2f})")
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("bake: bpy not importable here (run with the bpy venv)")
        return
    bake = _bake(out, target)
    total = t_engine + bake
    print(f"SPEED GOAL retarget + bake 10 players x 300 frames: {total:.2f} s "
          f"(retarget {t_engine:.2f} s, bake {bake:.2f} s; goal <= 5 s: "
          f"{'met' if total <= 5.0 else 'MISSED'})")


def _bake(out, target) -> float:
    """Time to write the retargeted channels as one slotted action per player in Blender."""
    import bpy
    import importlib
    importlib.import_module  # noqa: B018
    sys.path.insert(0, str(REPO.parent))
    pkg = importlib.import_module(REPO.name)
    nla = importlib.import_module(f"{pkg.__name__}.blender_io.nla")
    retarget_io = importlib.import_module(f"{pkg.__name__}.blender_io.retarget")
    bpy.ops.wm.read_homefile(use_empty=True)
    arm = bpy.data.armatures.new("Bench")
    obj = bpy.data.objects.new("Bench", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    ebs = []
    for i, n in enumerate(target.bones):
        eb = arm.edit_bones.new(n)
        eb.matrix = [list(r) for r in target.rest[i]]
        eb.length = float(np.linalg.norm(target.tails[i] - target.rest[i, :3, 3])) or 0.05
        ebs.append(eb)
    for i, p in enumerate(target.parents):
        if p >= 0:
            ebs[i].parent = ebs[p]
    bpy.ops.object.mode_set(mode='OBJECT')
    coll = bpy.data.collections.new("Play: bench")
    bpy.context.scene.collection.children.link(coll)
    t0 = time.perf_counter()
    for pid, res in out.results.items():
        copy = retarget_io.make_player(obj, pid, "offense", "bench", coll, "mixamo")
        retarget_io.write_player_action(copy, "bench", pid, retarget_io.channels_of(res), 1)
    del nla
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-limit", type=float, default=4.0)
    ap.add_argument("--plans", type=Path, default=None, help="cache synthesised plans here")
    ap.add_argument("--plays", type=Path, default=SHIPPED_PLAYS,
                    help="diagrams to synthesise (default: the shipped plays)")
    ap.add_argument("--no-timing", action="store_true", help="measures only")
    args = ap.parse_args()
    if args.plans:
        args.plans.mkdir(parents=True, exist_ok=True)
    lib = load_library(default_library_path())
    named = list(plans(lib, args.time_limit, args.plans, args.plays))
    print(f"{len(named)} plays from {args.plays}")
    report(measure(lib, named))
    if args.no_timing:
        return 0
    t0 = time.perf_counter()
    timing(lib, named)
    print(f"(timing section {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
