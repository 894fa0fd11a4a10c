"""``bvh info FILE...``: what a BVH file holds (joints, channels, frames, frame time)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..motion.bvh import has_converter_tpose, read_bvh, read_bvh_skeleton
from ..motion.units import guess_unit


def register(sub: argparse._SubParsersAction) -> None:
    bvh = sub.add_parser("bvh", help="BVH motion capture files")
    cmds = bvh.add_subparsers(dest="bvh_command", metavar="SUBCOMMAND")
    cmds.required = True
    info = cmds.add_parser("info", help="joints, end sites, channels, frames and frame time")
    info.add_argument("files", nargs="+", type=Path, metavar="FILE")
    info.add_argument("--json", action="store_true", help="print a JSON list on stdout")
    info.set_defaults(handler=_info)


def file_info(path: Path) -> dict:
    """Summary of one BVH file; reads it fully so a malformed file raises BVHError."""
    motion = read_bvh(path)
    _, _, frame_time = read_bvh_skeleton(path)
    sk = motion.skeleton
    return {
        "file": str(path),
        "joints": sk.num_joints,
        "end_sites": len(sk.end_sites),
        "frames": motion.num_frames,
        "frame_time": frame_time,
        "fps": motion.fps,
        "channels": sk.num_channels,
        "root": sk.names[0] if sk.names else None,
        "root_channels": list(sk.channels[0]) if sk.names else [],
        "rotation_orders": sorted({sk.rotation_order(j) for j in range(sk.num_joints)} - {""}),
        "joints_with_position_channels": sum(sk.has_position_channels(j)
                                             for j in range(sk.num_joints)),
        "unit_guess": guess_unit(sk),
        "converter_tpose_frame0": has_converter_tpose(motion),
    }


def _info(args: argparse.Namespace) -> int:
    infos = [file_info(path) for path in args.files]
    if args.json:
        json.dump(infos, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    for info in infos:
        print(f"{info['file']}: {info['joints']} joints, {info['end_sites']} end sites, "
              f"{info['channels']} channels per frame, {info['frames']} frames, "
              f"frame time {info['frame_time']:g} s ({info['fps']:g} fps), "
              f"root {info['root']} channels {' '.join(info['root_channels'])}"
              + (", frame 0 is a converter T-pose" if info["converter_tpose_frame0"] else ""))
    return 0
