"""Our BVH import vs Blender's ``bpy.ops.import_anim.bvh`` on the same files, one process.

Rows: an SNU folder of annotated takes (ours: the Library panel's folder import, .lab
labels, one clip Action per labelled segment; Blender: every BVH take of that folder), and
for each data set (cmu16 cm, CMU mb2 in CMU units at 120 fps, SNU cm) a few files imported
as whole-take clips (ours: parse, metres/Z-up, 30 fps, clip features, transition costs, the
reference armature, one slotted Action per clip with bulk keys, the .mglib written with
stored members as the import writes it). Blender's side is ``import_anim.bvh`` per file
(armature + action per file, native rotations). Both run into an empty scene in this
process (files already in the page cache; small rows: best of ``--repeat`` alternating
runs); it prints seconds per side and the ratio Blender / ours, and where our time goes:
engine build (of which the MOTION text parse, numpy's ``loadtxt``), Blender Actions (of
which the keyframe writes through RNA: ``keyframe_points.add`` and two ``foreach_set`` per
F-Curve), and the .mglib save.

What bounds the small rows: our import costs a per-value text parse (numpy's C parser,
about 60-90 ns a value here) and a per-key RNA write (about 70 ns a key on 4.5: ``co`` and
``interpolation`` go item by item, BezTriple has no raw access), plus fixed costs per file
and per F-Curve; Blender's importer costs its per-frame Python. Six short cmu16 takes
(120 frames, 127 F-Curves each) leave Blender little per-frame work to lose against.

Run: ``make bench`` (isolated HOME/TMPDIR) or
``.venv/bin/python bench/bench_import.py [--files-per-set N]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRATCH = REPO / ".scratch" / "bench"
for var, sub in (("HOME", "home"), ("TMPDIR", "tmp"), ("XDG_CACHE_HOME", "home/.cache"),
                 ("BLENDER_USER_RESOURCES", "blender_user")):
    os.environ.setdefault(var, str(SCRATCH / sub))
    Path(os.environ[var]).mkdir(parents=True, exist_ok=True)

import bpy  # noqa: E402

MOCAP = Path(os.environ.get("MG_SHARED_MOCAP", REPO.parent / "shared" / "mocap"))
# data set -> (folder, Blender importer global_scale to metres)
DATASETS = {
    "snu": (MOCAP / "snu_basketball" / "motion", 0.01),
    "cmu_mb2": (MOCAP / "cmu_mb2", 0.05644),
    "cmu16": (MOCAP / "cmu16_30fps_cm", 0.01),
}


def _load_addon():
    """Load the extension from the source tree as a plain package (no repo needed)."""
    pkg_dir = Path(tempfile.mkdtemp(prefix="mg_bench_pkg_"))
    (pkg_dir / "motion_grammar").symlink_to(REPO, target_is_directory=True)
    sys.path.insert(0, str(pkg_dir))
    import motion_grammar

    motion_grammar.register()
    return motion_grammar


def _ours_files(files: list[Path]) -> float:
    bpy.ops.wm.read_homefile(use_empty=True)
    start = time.perf_counter()
    result = bpy.ops.motion_grammar.import_bvh(
        source='FILES', directory=str(files[0].parent), label="walk",
        files=[{"name": f.name} for f in files])
    elapsed = time.perf_counter() - start
    assert result == {'FINISHED'}, result
    assert len(bpy.context.scene.motion_grammar_library.clips) == len(files)
    return elapsed


def _ours_folder(folder: Path) -> float:
    bpy.ops.wm.read_homefile(use_empty=True)
    start = time.perf_counter()
    result = bpy.ops.motion_grammar.import_bvh(source='FOLDER', directory=str(folder))
    elapsed = time.perf_counter() - start
    assert result == {'FINISHED'}, result
    return elapsed


def _blender(files: list[Path], scale: float) -> float:
    bpy.ops.wm.read_homefile(use_empty=True)
    start = time.perf_counter()
    for f in files:
        result = bpy.ops.import_anim.bvh(filepath=str(f), target='ARMATURE', global_scale=scale,
                                         frame_start=1, use_fps_scale=False,
                                         update_scene_fps=False, update_scene_duration=False,
                                         rotate_mode='NATIVE', axis_forward='-Z', axis_up='Y')
        assert result == {'FINISHED'}, result
    return time.perf_counter() - start


def _frames(files: list[Path]) -> int:
    return sum(int(f.read_bytes().split(b"Frames:", 1)[1].split()[0]) for f in files)


def _labelled_takes(snu: Path, limit: int | None) -> tuple[Path, list[Path]]:
    """An SNU-layout folder (symlinks) with ``limit`` annotated takes, and their BVH files."""
    labs = sorted((snu / "annotation").glob("*.lab"))[:limit]
    root = Path(tempfile.mkdtemp(prefix="mg_bench_snu_"))
    for sub in ("motion", "annotation", "ballAnnotation"):
        (root / sub).mkdir()
    files: list[Path] = []
    for lab in labs:
        (root / "annotation" / lab.name).symlink_to(lab)
        ball = snu / "ballAnnotation" / lab.name
        if ball.exists():
            (root / "ballAnnotation" / lab.name).symlink_to(ball)
        for bvh in sorted((snu / "motion").glob(lab.stem + "_*.bvh")):
            (root / "motion" / bvh.name).symlink_to(bvh)
            files.append(bvh)
    return root, files


class _Timed:
    """Seconds spent in ``owner.name`` while installed (a context manager)."""

    def __init__(self, owner, name: str) -> None:
        self.owner, self.name, self.seconds = owner, name, 0.0
        self.original = getattr(owner, name)

    def __enter__(self) -> "_Timed":
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return self.original(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
        setattr(self.owner, self.name, timed)
        return self

    def __exit__(self, *_exc) -> None:
        setattr(self.owner, self.name, self.original)


def _phases(label: str, entries: list[tuple[str, str, str]]) -> None:
    """Where our import spends its time (engine build, Actions, library file)."""
    from motion_grammar.blender_io import actions, library_store
    from motion_grammar.motion_grammar_addon.motion import bvh

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    library_store.add_sources(scene, entries)
    with _Timed(bvh, "_parse_motion_block") as parse:
        t0 = time.perf_counter()
        library = library_store.build_engine_library(scene)
        t1 = time.perf_counter()
    with _Timed(actions, "_write_curves") as curves:
        library_store.store_library(scene, library)
        t2 = time.perf_counter()
    library.save(Path(tempfile.mkdtemp(prefix="mg_bench_lib_")) / "lib.mglib", compress=False)
    t3 = time.perf_counter()
    keys = sum(len(fc.keyframe_points) for a in bpy.data.actions
               for fc in a.layers[0].strips[0].channelbags[0].fcurves)
    print(f"phases of {label}: engine build {t1 - t0:.3f} s (text parse {parse.seconds:.3f}), "
          f"Blender Actions {t2 - t1:.3f} s (F-Curves and keys {curves.seconds:.3f}; "
          f"{library.num_clips} clips, {library.num_frames} frames, {keys} keys), "
          f".mglib save {t3 - t2:.3f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files-per-set", type=int, default=6,
                        help="whole-file clips per CMU data set")
    parser.add_argument("--snu-takes", type=int, default=0,
                        help="annotated SNU takes for the folder import (0 = all, the real "
                             "library import; about 1.5 min for Blender's side)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs per side for the small rows (best time counts)")
    args = parser.parse_args()
    addon = _load_addon()
    rows = []
    try:
        print(f"bpy {bpy.app.version_string}")
        snu_root, snu_files = _labelled_takes(DATASETS["snu"][0].parent, args.snu_takes or None)
        rows.append(("snu .lab folder", len(snu_files), _frames(snu_files),
                     lambda: _ours_folder(snu_root),
                     lambda: _blender(snu_files, DATASETS["snu"][1]), snu_files))
        for name in ("cmu16", "cmu_mb2", "snu"):
            folder, scale = DATASETS[name]
            pattern = "06_*.bvh" if name == "cmu_mb2" else "*.bvh"   # one skeleton per library
            files = [f for f in sorted(folder.glob(pattern)) if f.name != "t_pose.bvh"]
            files = files[: args.files_per_set]
            rows.append((f"{name} files", len(files), _frames(files),
                         lambda files=files: _ours_files(files),
                         lambda files=files, scale=scale: _blender(files, scale), files))
        # warm-up: the page cache holds every file (neither side pays cold disk reads), and
        # the first calls import modules and compile caches on both sides
        for path in {*snu_files, *(f for row in rows[1:] for f in row[5])}:
            path.read_bytes()
        warm = [sorted(DATASETS["cmu16"][0].glob("*.bvh"))[0]]
        _ours_files(warm)
        _blender(warm, DATASETS["cmu16"][1])
        print(f"{'import':16} {'files':>5} {'frames':>7} {'ours s':>8} {'blender s':>10} {'ratio':>7}")
        total_ours = total_blender = 0.0
        for label, count, frames, ours_fn, theirs_fn, _files in rows:
            # best of N alternating runs: the machine is shared, the minimum is the least noisy
            repeat = 1 if frames > 50000 else args.repeat
            try:
                ours = theirs = float("inf")
                for _ in range(repeat):
                    ours = min(ours, ours_fn())
                    theirs = min(theirs, theirs_fn())
            except RuntimeError as exc:   # an engine refusal (e.g. fps) is reported, not hidden
                print(f"{label:16} ours refused: {str(exc).splitlines()[0][:110]}")
                continue
            total_ours += ours
            total_blender += theirs
            print(f"{label:16} {count:5d} {frames:7d} {ours:8.3f} {theirs:10.3f} {theirs / ours:6.1f}x")
        print(f"RATIO blender/ours = {total_blender / total_ours:.1f} "
              f"(ours {total_ours:.2f} s, blender {total_blender:.2f} s)")
        _phases("the snu .lab folder", [('FOLDER', str(snu_root), "")])
        for name, pattern in (("snu", "s_*.bvh"), ("cmu16", "*.bvh")):
            files = sorted(DATASETS[name][0].glob(pattern))[: args.files_per_set]
            _phases(f"the {name} files", [('FILE', str(f), "walk") for f in files])
    finally:
        addon.unregister()
    return 0


if __name__ == "__main__":
    sys.exit(main())
