"""Blender-side bake of a play on a generated Rigify rig: FK controls against deform bones.

A Rigify user's characters are keyed on the FK controls (``blender_io.rigify.drive_fk``:
Blender evaluates the whole rig, constraints and drivers live), which costs far more than
keying the deform bones of an ordinary rig. This bench generates the human rig with the
bundled Rigify (``tests/blender/retarget_support.rigify_blend``, cached in ``--scratch``),
puts the test play (``scene_support.line_plan``: 3 players x 150 frames) on it twice in the
same process, once through the FK controls and once on the deform bones
(``"controls": false``), and prints both times and their ratio, the FK solve's worst miss
(logged) and, for both, the direction errors and foot drift measured on the bones Blender
evaluates from the keyed play.

    .venv/bin/python bench/bench_rigify.py [--scratch .scratch/bench_rigify] [--repeat 1]

Run it in the bpy venv (``.venv`` for 4.5, ``.venv-blender5`` for 5.0).
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import logging
import pstats
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "engine"))
sys.path.insert(0, str(REPO / "tests" / "blender"))


def _package():
    """The repository imported as the extension package (relative imports of blender_io)."""
    sys.path.insert(0, str(REPO.parent))
    return importlib.import_module(REPO.name)


def _bake(pkg, lib, plan, motion, rig_file: Path, controls: bool, profile: bool):
    """Seconds to prepare, copy, solve and key every player of ``plan`` on the rig."""
    import bpy
    rt = importlib.import_module(f"{pkg.__name__}.blender_io.retarget")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    coll = bpy.data.collections.new("Play: bench")
    scene.collection.children.link(coll)
    table = {"*": rt.CharacterSource(file=str(rig_file), object="HumanRig", controls=controls)}
    prepared = rt.prepare(plan, scene, table)      # loads the file once (not timed)
    prof = cProfile.Profile() if profile else None
    t0 = time.perf_counter()
    if prof:
        prof.enable()
    out = rt.apply_prepared(prepared, motion, coll, "bench")
    if prof:
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
    return time.perf_counter() - t0, out


def _measure(pkg, out, plan) -> dict[str, float]:
    """Direction errors (all mapped bones, legs outside locks included) and foot drift per
    contact, measured on the bones Blender evaluates from the keyed play, every frame."""
    import dataclasses

    import bpy
    import numpy as np
    metrics = importlib.import_module(f"{pkg.__name__}.motion_grammar_addon.retarget.metrics")
    scene = bpy.context.scene
    rigs = {o.get("mg_player"): o for o in bpy.data.objects
            if o.type == 'ARMATURE' and o.get("mg_character_source")}
    free_all, locked_all, drift_all = [], [], []
    for pid, res in out.results.items():
        obj = rigs[pid]
        index = {b.name: k for k, b in enumerate(obj.pose.bones)}
        pick = [index[n] for n in res.rig.bones]
        m = np.array(obj.matrix_world)
        rot = m[:3, :3] / np.cbrt(abs(np.linalg.det(m[:3, :3])))
        F, n = res.heads.shape[0], len(obj.pose.bones)
        heads, world = np.empty((F, len(pick), 3)), np.empty((F, len(pick), 3, 3))
        buf = np.empty(n * 16, dtype=np.float32)
        for f in range(F):
            scene.frame_set(f + 1)
            ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
            ev.pose.bones.foreach_get("matrix", buf)
            mats = buf.reshape(n, 4, 4).transpose(0, 2, 1)[pick].astype(np.float64)
            heads[f] = mats[:, :3, 3] @ m[:3, :3].T + m[:3, 3]
            world[f] = np.einsum("ij,bjk->bik", rot, mats[:, :3, :3])
        baked = dataclasses.replace(res, heads=heads, world=world)
        free, locked = metrics.direction_errors(out.sources[pid], out.source_names, baked)
        free_all.append(free)
        locked_all.append(locked)
        drift_all.append(metrics.foot_drift(baked))
    free, locked, drift = (np.concatenate(x) for x in (free_all, locked_all, drift_all))
    return {"median": float(np.median(free)), "p95": float(np.percentile(free, 95)),
            "locked p95": float(np.percentile(locked, 95)), "drift max": float(drift.max())}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scratch", type=Path, default=REPO / ".scratch" / "bench_rigify")
    ap.add_argument("--profile", action="store_true", help="cProfile the FK bake")
    args = ap.parse_args()
    args.scratch.mkdir(parents=True, exist_ok=True)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    import bpy
    import retarget_support as rs
    import scene_support
    from motion_grammar_addon.library import default_library_path, load_library
    from motion_grammar_addon.scene.evaluate import evaluate_plan
    rig_file = rs.rigify_blend(args.scratch)
    pkg = _package()
    lib = load_library(default_library_path())
    plan = scene_support.line_plan(lib)
    motion = evaluate_plan(plan, lib)
    players, frames = len(plan["players"]), plan["frame_count"]
    t_deform, out = _bake(pkg, lib, plan, motion, rig_file, False, False)
    m_deform = _measure(pkg, out, plan)
    t_fk, out = _bake(pkg, lib, plan, motion, rig_file, True, args.profile)
    m_fk = _measure(pkg, out, plan)
    print(f"bpy {bpy.app.version_string}, {players} players x {frames} frames on the "
          f"generated Rigify rig")
    print(f"deform bones bake: {t_deform:.2f} s")
    print(f"FK controls bake:  {t_fk:.2f} s  (ratio FK / deform {t_fk / t_deform:.1f}; "
          f"{1000 * t_fk / (players * frames):.1f} ms per player-frame)")
    for label, m in (("deform bones", m_deform), ("FK controls ", m_fk)):
        print(f"{label} as Blender evaluates the keyed play: direction median {m['median']:.4f} "
              f"deg, p95 {m['p95']:.2f} deg (goal 1 / 3; legs while locked p95 "
              f"{m['locked p95']:.2f}), foot drift per contact max {100 * m['drift max']:.2f} cm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
