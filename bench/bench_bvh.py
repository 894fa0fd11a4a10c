"""Benchmark: our vectorised BVH reader against naive pure-Python parsing, in one process.

Two comparisons over the same files (default: every BVH in ../shared/mocap):

1. values: a naive per-line parse that only splits each MOTION line and calls ``float`` per
   value, against our whole ``read_bvh`` (parse, validate, Euler -> quaternions) and against
   our reader's value parse alone (same work as the baseline);
2. full reader (first ``--full-limit`` files): against a naive importer that also converts
   every joint of every frame to a quaternion in a Python loop, as pure-Python BVH importers do.

    nice .venv/bin/python bench/bench_bvh.py [--mocap DIR] [--repeat N] [--limit N]
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.motion import read_bvh  # noqa: E402
from motion_grammar_addon.motion.bvh import (_Header, _parse_motion_block,  # noqa: E402
                                             read_bvh_skeleton)

log = logging.getLogger("bench_bvh")


def ours_values(path: Path) -> np.ndarray:
    """Our reader up to the ``(frames, channels)`` value array (no quaternion conversion)."""
    header = _Header(path.read_bytes(), str(path))
    return _parse_motion_block(header.body, header.first_frame_line, header.frames,
                               header.skeleton.num_channels, str(path), header.frames_line)


def naive_read(path: Path) -> np.ndarray:
    """Per-line Python parse of the MOTION block (the baseline)."""
    skeleton, frames, _ = read_bvh_skeleton(path)
    channels = skeleton.num_channels
    rows = []
    in_motion = False
    header_lines = 0
    with open(path, "r", encoding="latin-1") as handle:
        for line in handle:
            if not in_motion:
                if line.strip() == "MOTION":
                    in_motion = True
                continue
            if header_lines < 2:
                header_lines += 1
                continue
            parts = line.split()
            if not parts:
                continue
            if len(parts) != channels:
                raise ValueError(f"{path}: wrong number of values")
            rows.append([float(x) for x in parts])
    if len(rows) != frames:
        raise ValueError(f"{path}: {len(rows)} frames, expected {frames}")
    return np.array(rows)


def _axis_quat(axis: str, degrees: float) -> tuple[float, float, float, float]:
    half = math.radians(degrees) / 2
    c, s = math.cos(half), math.sin(half)
    return (c, s, 0.0, 0.0) if axis == "X" else (c, 0.0, s, 0.0) if axis == "Y" else (c, 0.0, 0.0, s)


def _mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def naive_full_read(path: Path) -> np.ndarray:
    """Naive importer: per-line parse, then a Python loop per frame and joint to quaternions."""
    skeleton, _, _ = read_bvh_skeleton(path)
    values = naive_read(path)
    layout = []                       # per joint: [(column, axis)] of its rotation channels
    column = 0
    for chans in skeleton.channels:
        rot = []
        for c in chans:
            if c.endswith("rotation"):
                rot.append((column, c[0]))
            column += 1
        layout.append(rot)
    out = []
    for row in values.tolist():
        frame = []
        for rot in layout:
            q = (1.0, 0.0, 0.0, 0.0)
            for col, axis in rot:
                q = _mul(q, _axis_quat(axis, row[col]))
            frame.append(q)
        out.append(frame)
    return np.array(out)


def time_pair(first, second, files: list[Path], repeat: int) -> tuple[float, float]:
    """Total seconds of ``first`` and ``second`` over ``files``, alternating per file (so load
    from other processes on a shared machine hits both alike), best of ``repeat`` per file."""
    totals = [0.0, 0.0]
    for path in files:
        best = [float("inf"), float("inf")]
        for _ in range(repeat):
            for k, fn in enumerate((first, second)):
                start = time.perf_counter()
                fn(path)
                best[k] = min(best[k], time.perf_counter() - start)
        totals[0] += best[0]
        totals[1] += best[1]
    return totals[0], totals[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", type=Path, default=REPO.parent / "shared" / "mocap")
    parser.add_argument("--repeat", type=int, default=2, help="best of N runs per file")
    parser.add_argument("--limit", type=int, default=0, help="only the first N files")
    parser.add_argument("--full-limit", type=int, default=12,
                        help="files for the (slow) full naive importer comparison")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    files = sorted(args.mocap.rglob("*.bvh"))
    if args.limit:
        files = files[: args.limit]
    if not files:
        log.error("no BVH files under %s", args.mocap)
        return 1
    size_mb = sum(p.stat().st_size for p in files) / 1e6
    frames = sum(read_bvh_skeleton(p)[1] for p in files)
    # Warm the OS file cache so neither side pays for the first disk read, and check both
    # parsers see the same numbers of frames.
    for path in files:
        path.read_bytes()
    for path in files[:: max(1, len(files) // 8)]:
        assert read_bvh(path).num_frames == naive_read(path).shape[0]
    ours_s, naive_s = time_pair(read_bvh, naive_read, files, args.repeat)
    values_s, naive2_s = time_pair(ours_values, naive_read, files, args.repeat)
    log.info("files %d, %.1f MB, %d frames", len(files), size_mb, frames)
    log.info("ours (read_bvh, full Motion): %.3f s  %.1f MB/s  %.0f frames/s",
             ours_s, size_mb / ours_s, frames / ours_s)
    log.info("naive per-line float() parse: %.3f s  %.1f MB/s", naive_s, size_mb / naive_s)
    log.info("ratio naive values parse / our full read_bvh: %.1fx", naive_s / ours_s)
    log.info("values only: ours %.3f s, naive %.3f s, ratio %.1fx", values_s, naive2_s,
             naive2_s / values_s)
    subset = files[:: max(1, len(files) // max(1, args.full_limit))][: args.full_limit]
    sub_mb = sum(p.stat().st_size for p in subset) / 1e6
    sub_ours, sub_naive = time_pair(read_bvh, naive_full_read, subset, 1)
    log.info("full reader on %d files (%.1f MB): ours %.3f s, naive importer %.3f s",
             len(subset), sub_mb, sub_ours, sub_naive)
    log.info("ratio naive/ours (full reader): %.1fx", sub_naive / sub_ours)
    return 0


if __name__ == "__main__":
    sys.exit(main())
