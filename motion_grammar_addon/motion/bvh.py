"""BVH reader and writer.

The HIERARCHY is small and parsed token by token (with line numbers for errors); the MOTION
block is parsed in one vectorised pass: numpy counts the values on every line from the raw
bytes and converts all numbers at once. Only when that fast path finds a problem does a slow
per-line scan run, to name the exact line and token.

Values stay in file units and axes (see :mod:`.units` for metres and the Z-up court frame).
"""

from __future__ import annotations

import io
import logging
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import BVHError
from .motion import Motion
from .rotations import euler_to_quat, quat_identity, quat_to_euler
from .skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Skeleton

log = logging.getLogger(__name__)

_CANONICAL_CHANNEL = {c.lower(): c for c in ROTATION_CHANNELS + POSITION_CHANNELS}
_MOTION_RE = re.compile(rb"(?m)^[ \t]*MOTION[ \t]*\r?$")
_WHITESPACE = np.zeros(256, dtype=bool)
_WHITESPACE[[9, 10, 11, 12, 13, 32]] = True
_NOT_WHITESPACE = ~_WHITESPACE
_HINT_NUMBERS = "each MOTION line must hold exactly one number per channel"


class _Tokens:
    """Whitespace tokens of the HIERARCHY with their 1-based line numbers."""

    def __init__(self, text: str, source: str) -> None:
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            for tok in line.split():
                self.items.append((tok, lineno))
        self.pos = 0
        self.source = source
        self.last_line = max(1, text.count("\n") + 1)

    def error(self, message: str, line: int | None = None, hint: str = "") -> BVHError:
        return BVHError(message, where=f"{self.source}:{line or self.current_line()}", hint=hint)

    def current_line(self) -> int:
        if self.pos < len(self.items):
            return self.items[self.pos][1]
        return self.items[-1][1] if self.items else self.last_line

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def next(self, expected: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of HIERARCHY, expected {expected}",
                             hint="the file is truncated or a '}' is missing")
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {tok!r}", line)
        return line

    def rest_of_line(self, line: int) -> list[str]:
        out = []
        while self.pos < len(self.items) and self.items[self.pos][1] == line:
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {tok!r}", line) from None
        if not np.isfinite(value):
            raise self.error(f"{what} is {tok!r}, expected a finite number", line)
        return value


def _parse_hierarchy(tokens: _Tokens) -> Skeleton:
    first = tokens.peek()
    if first is None or first.upper() != "HIERARCHY":
        raise tokens.error(f"not a BVH file: expected 'HIERARCHY', found "
                           f"{first!r}" if first else "not a BVH file: it is empty",
                           hint="a BVH file starts with HIERARCHY then ROOT")
    tokens.expect("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: dict[int, np.ndarray] = {}
    name_lines: dict[str, int] = {}

    tok, line = tokens.next("'ROOT'")
    if tok.upper() != "ROOT":
        raise tokens.error(f"expected 'ROOT', found {tok!r}", line)

    # Iterative descent: stack holds the joint index whose '{' block we are inside.
    def open_joint(parent: int, line: int) -> None:
        name_parts = [t for t in tokens.rest_of_line(line)]
        brace_on_line = bool(name_parts) and name_parts[-1] == "{"
        if brace_on_line:
            name_parts = name_parts[:-1]
        if not name_parts:
            raise tokens.error("joint without a name", line)
        name = " ".join(name_parts)
        if name in name_lines:
            raise tokens.error(f"duplicate joint name {name!r} (first defined on line "
                               f"{name_lines[name]})", line,
                               hint="joint names must be unique")
        name_lines[name] = line
        if not brace_on_line:
            tokens.expect("{")
        tokens.expect("OFFSET")
        offset = [tokens.number(f"OFFSET of {name!r}") for _ in range(3)]
        chans: tuple[str, ...] = ()
        if (tokens.peek() or "").upper() == "CHANNELS":
            tokens.next("CHANNELS")
            ntok, nline = tokens.next("the channel count")
            try:
                count = int(ntok)
            except ValueError:
                raise tokens.error(f"expected the channel count of {name!r}, found {ntok!r}",
                                   nline) from None
            if count < 0:
                raise tokens.error(f"negative channel count {count} for {name!r}", nline)
            parsed = []
            for _ in range(count):
                ctok, cline = tokens.next(f"a channel name of {name!r}")
                canonical = _CANONICAL_CHANNEL.get(ctok.lower())
                if canonical is None:
                    raise tokens.error(f"unknown channel {ctok!r} for joint {name!r}", cline,
                                       hint="channels are X/Y/Z + position/rotation")
                parsed.append(canonical)
            if len(set(parsed)) != len(parsed):
                raise tokens.error(f"joint {name!r} repeats a channel: {parsed}", nline)
            chans = tuple(parsed)
        names.append(name)
        parents.append(parent)
        offsets.append(offset)
        channels.append(chans)

    open_joint(-1, line)
    stack = [0]
    while stack:
        tok, line = tokens.next("'JOINT', 'End Site' or '}'")
        upper = tok.upper()
        if upper == "JOINT":
            open_joint(stack[-1], line)
            stack.append(len(names) - 1)
        elif upper == "END":
            rest = tokens.rest_of_line(line)
            brace = bool(rest) and rest[-1] == "{"
            if brace:
                rest = rest[:-1]
            if [r.upper() for r in rest] != ["SITE"]:
                raise tokens.error(f"expected 'End Site', found 'End {' '.join(rest)}'", line)
            if not brace:
                tokens.expect("{")
            tokens.expect("OFFSET")
            site = [tokens.number(f"End Site OFFSET of {names[stack[-1]]!r}") for _ in range(3)]
            tokens.expect("}")
            if stack[-1] in end_sites:
                raise tokens.error(f"joint {names[stack[-1]]!r} has two End Sites", line)
            end_sites[stack[-1]] = np.array(site)
        elif tok == "}":
            stack.pop()
        elif upper == "ROOT":
            raise tokens.error("a second ROOT is not supported", line,
                               hint="export one skeleton per BVH file")
        else:
            raise tokens.error(f"expected 'JOINT', 'End Site' or '}}', found {tok!r}", line)
    if tokens.peek() is not None:
        tok, line = tokens.next("MOTION")
        raise tokens.error(f"unexpected {tok!r} after the hierarchy, expected 'MOTION'", line)
    return Skeleton(names, np.array(parents), np.array(offsets).reshape(-1, 3), channels,
                    end_sites)


def _header_value(line: bytes, label: str, source: str, lineno: int) -> str:
    text = line.decode("utf-8", errors="replace").strip()
    match = re.fullmatch(rf"{label}\s*:?\s*(\S+)", text, flags=re.IGNORECASE)
    if not match:
        raise BVHError(f"expected '{label}: <value>', found {text!r}", where=f"{source}:{lineno}",
                       hint=f"the MOTION line is followed by '{'Frames'}: N' and "
                            f"'Frame Time: seconds'")
    return match.group(1)


def _snap_fps(frame_time: float) -> float:
    fps = 1.0 / frame_time
    nearest = round(fps)
    return float(nearest) if nearest > 0 and abs(fps - nearest) < 1e-3 * fps else fps


def _slow_find_bad_value(data: bytes, first_line: int, source: str) -> BVHError:
    """Failure path: the fast parser stopped early; name the offending token."""
    for k, raw_line in enumerate(data.split(b"\n")):
        for tok in raw_line.split():
            try:
                float(tok)
            except ValueError:
                shown = tok.decode("utf-8", errors="replace")
                return BVHError(f"expected a number, found {shown!r}",
                                where=f"{source}:{first_line + k}", hint=_HINT_NUMBERS)
    return BVHError("MOTION block could not be parsed as numbers",
                    where=f"{source}:{first_line}", hint=_HINT_NUMBERS)


def _parse_motion_block(data: bytes, first_line: int, frames: int, channels: int,
                        source: str, frames_line: int) -> np.ndarray:
    """All MOTION values as ``(frames, channels)``; strict per-line value counts."""
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size == 0:
        line_counts = np.zeros(0, dtype=np.int64)
    else:
        nonspace = _NOT_WHITESPACE[buf]
        starts = nonspace.copy()
        starts[1:] &= ~nonspace[:-1]
        newline = buf == 10
        line_of_byte = np.cumsum(newline) - newline
        n_lines = int(line_of_byte[-1]) + 1
        line_counts = np.bincount(line_of_byte[starts], minlength=n_lines)
    data_lines = np.flatnonzero(line_counts)           # 0-based line indices with values
    if data_lines.size < frames:
        last = first_line + (int(data_lines[-1]) if data_lines.size else 0)
        raise BVHError(f"truncated MOTION block: 'Frames: {frames}' (line {frames_line}) but "
                       f"only {data_lines.size} frame lines", where=f"{source}:{last}",
                       hint="the file was cut off; re-export it or fix the Frames count")
    if data_lines.size > frames:
        extra = first_line + int(data_lines[frames])
        raise BVHError(f"more frame lines than 'Frames: {frames}' (line {frames_line}) declares",
                       where=f"{source}:{extra}", hint="fix the Frames count")
    bad = np.flatnonzero(line_counts[data_lines] != channels)
    if bad.size:
        k = int(data_lines[bad[0]])
        raise BVHError(f"expected {channels} values (one per channel), found "
                       f"{int(line_counts[k])}", where=f"{source}:{first_line + k}",
                       hint=_HINT_NUMBERS)
    if frames == 0:
        return np.zeros((0, channels))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            values = np.fromstring(data.decode("latin-1"), dtype=np.float64, sep=" ")
        except ValueError:
            values = np.zeros(0)
    if values.size != frames * channels:
        raise _slow_find_bad_value(data, first_line, source)
    finite = np.isfinite(values)
    if not finite.all():
        idx = int(np.flatnonzero(~finite)[0])
        frame, column = divmod(idx, channels)
        raise BVHError(f"value {values[idx]!r} in column {column + 1} is not a finite number",
                       where=f"{source}:{first_line + int(data_lines[frame])}",
                       hint="NaN or infinity in the capture; clean the take")
    return values.reshape(frames, channels)


def _values_to_motion(skeleton: Skeleton, values: np.ndarray, fps: float, name: str) -> Motion:
    frames = values.shape[0]
    J = skeleton.num_joints
    rotations = quat_identity((frames, J))
    translations = np.broadcast_to(skeleton.offsets, (frames, J, 3)).copy()
    column = 0
    by_order: dict[str, tuple[list[int], list[list[int]]]] = {}
    moving_joints = False
    for j, chans in enumerate(skeleton.channels):
        rot_cols = []
        for c in chans:
            if c in POSITION_CHANNELS:
                translations[:, j, "XYZ".index(c[0])] = values[:, column]
                if j > 0:
                    moving_joints = True
            else:
                rot_cols.append(column)
            column += 1
        if rot_cols:
            joints, cols = by_order.setdefault(skeleton.rotation_order(j), ([], []))
            joints.append(j)
            cols.append(rot_cols)
    for order, (joints, cols) in by_order.items():
        angles = values[:, np.array(cols)]                  # (F, Jg, len(order))
        rotations[:, joints] = euler_to_quat(angles, order)
    root = translations[:, 0].copy() if J else np.zeros((frames, 3))
    return Motion(skeleton, root, rotations, fps,
                  translations if moving_joints else None, name=name)


def parse_bvh(data: bytes, source: str = "<bvh>") -> Motion:
    """Parse BVH file contents; ``source`` names the file in errors."""
    match = _MOTION_RE.search(data)
    header_end = match.start() if match else len(data)
    try:
        header_text = data[:header_end].decode("utf-8")
    except UnicodeDecodeError:
        header_text = data[:header_end].decode("latin-1")
    if "\x00" in header_text[:4096]:
        raise BVHError("not a BVH file: binary data", where=f"{source}:1",
                       hint="a BVH file is text starting with HIERARCHY")
    tokens = _Tokens(header_text, source)
    skeleton = _parse_hierarchy(tokens)
    if match is None:
        raise BVHError("missing 'MOTION' section after the hierarchy",
                       where=f"{source}:{tokens.last_line}", hint="the file is truncated")
    motion_line = data.count(b"\n", 0, match.start()) + 1
    rest = data[match.end():]
    # The MOTION line's own newline, then 'Frames:' and 'Frame Time:' lines.
    lines = rest.split(b"\n", 3)
    if len(lines) < 3:
        raise BVHError("truncated MOTION header, expected 'Frames:' and 'Frame Time:'",
                       where=f"{source}:{motion_line}", hint="the file is truncated")
    frames_line, time_line = motion_line + 1, motion_line + 2
    frames_text = _header_value(lines[1], "Frames", source, frames_line)
    try:
        frames = int(frames_text)
    except ValueError:
        raise BVHError(f"expected an integer frame count, found {frames_text!r}",
                       where=f"{source}:{frames_line}") from None
    if frames < 0:
        raise BVHError(f"negative frame count {frames}", where=f"{source}:{frames_line}")
    time_text = _header_value(lines[2], r"Frame\s+Time", source, time_line)
    try:
        frame_time = float(time_text)
    except ValueError:
        raise BVHError(f"expected the frame time in seconds, found {time_text!r}",
                       where=f"{source}:{time_line}") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise BVHError(f"frame time must be a positive number of seconds, found {time_text!r}",
                       where=f"{source}:{time_line}", hint="for 30 fps write 0.0333333")
    body = lines[3] if len(lines) > 3 else b""
    values = _parse_motion_block(body, time_line + 1, frames, skeleton.num_channels, source,
                                 frames_line)
    return _values_to_motion(skeleton, values, _snap_fps(frame_time), Path(source).stem)


def read_bvh(path: str | Path) -> Motion:
    """Read a BVH file in its own units and axes. Raises :class:`BVHError` (``file:line``)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BVHError(f"cannot read file: {exc.strerror or exc}", where=str(path)) from None
    return parse_bvh(data, str(path))


def read_bvh_skeleton(path: str | Path) -> tuple[Skeleton, int, float]:
    """Only the header: ``(skeleton, frames, frame_time)`` without parsing the MOTION block."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BVHError(f"cannot read file: {exc.strerror or exc}", where=str(path)) from None
    source = str(path)
    match = _MOTION_RE.search(data)
    header_text = data[: match.start() if match else len(data)].decode("latin-1")
    skeleton = _parse_hierarchy(_Tokens(header_text, source))
    if match is None:
        raise BVHError("missing 'MOTION' section", where=f"{source}:{header_text.count(chr(10)) + 1}")
    line = data.count(b"\n", 0, match.start()) + 1
    lines = data[match.end():].split(b"\n", 3)
    if len(lines) < 3:
        raise BVHError("truncated MOTION header", where=f"{source}:{line}")
    frames = int(_header_value(lines[1], "Frames", source, line + 1))
    frame_time = float(_header_value(lines[2], r"Frame\s+Time", source, line + 2))
    return skeleton, frames, frame_time


def motion_to_values(motion: Motion) -> np.ndarray:
    """``(F, channels)`` BVH channel values of a motion in the skeleton's channel layout."""
    sk = motion.skeleton
    frames = motion.num_frames
    translations = motion.local_translations()
    out = np.zeros((frames, sk.num_channels))
    column = 0
    for j, chans in enumerate(sk.channels):
        order = sk.rotation_order(j)
        angles = quat_to_euler(motion.rotations[:, j], order) if order else None
        r = 0
        for c in chans:
            if c in POSITION_CHANNELS:
                out[:, column] = translations[:, j, "XYZ".index(c[0])]
            else:
                out[:, column] = angles[:, r]
                r += 1
            column += 1
    return out


def format_bvh(motion: Motion, *, precision: int = 10) -> str:
    """BVH text of a motion (LF line endings, tab indentation)."""
    sk = motion.skeleton
    lines = ["HIERARCHY"]
    depth_of: list[int] = []
    open_stack: list[int] = []

    def fmt(v: np.ndarray) -> str:
        return " ".join(f"{x:.{precision}g}" for x in v)

    def close_until(parent: int) -> None:
        while open_stack and open_stack[-1] != parent:
            j = open_stack.pop()
            ind = "\t" * depth_of[j]
            if j in sk.end_sites:
                lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{",
                              f"{ind}\t\tOFFSET {fmt(sk.end_sites[j])}", f"{ind}\t}}"])
            lines.append(f"{ind}}}")

    for j, name in enumerate(sk.names):
        parent = int(sk.parents[j])
        close_until(parent)
        depth = 0 if parent < 0 else depth_of[parent] + 1
        depth_of.append(depth)
        ind = "\t" * depth
        lines.append(f"{ind}{'ROOT' if parent < 0 else 'JOINT'} {name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {fmt(sk.offsets[j])}")
        lines.append(f"{ind}\tCHANNELS {len(sk.channels[j])}"
                     + "".join(f" {c}" for c in sk.channels[j]))
        open_stack.append(j)
    close_until(-2)
    lines.append("MOTION")
    lines.append(f"Frames: {motion.num_frames}")
    lines.append(f"Frame Time: {1.0 / motion.fps:.10g}")
    body = io.StringIO()
    values = motion_to_values(motion)
    if values.size:
        np.savetxt(body, values, fmt=f"%.{precision}g", delimiter=" ")
    return "\n".join(lines) + "\n" + body.getvalue()


def write_bvh(motion: Motion, path: str | Path, *, precision: int = 10) -> None:
    """Write a BVH file; :func:`read_bvh` of it gives the same motion to 1e-6."""
    Path(path).write_text(format_bvh(motion, precision=precision), encoding="utf-8")


def has_converter_tpose(motion: Motion) -> bool:
    """True when frame 0 is a T-pose the converter prepended (as in every ``cmu_mb2`` file).

    Such a frame keeps frame 1's root position exactly and sets most joints to exactly zero
    rotation, while frame 1 is a captured pose. The reader keeps all frames; callers that want
    only captured poses use :func:`drop_converter_tpose`.
    """
    if motion.num_frames < 2 or motion.skeleton.num_joints < 2:
        return False
    identity = np.all(motion.rotations[:2, :, 1:] == 0.0, axis=-1)      # (2, J)
    same_root = np.array_equal(motion.root_positions[0], motion.root_positions[1])
    mostly_zero = identity[0].sum() >= 0.5 * motion.skeleton.num_joints
    return bool(same_root and mostly_zero and identity[1].sum() < identity[0].sum())


def drop_converter_tpose(motion: Motion) -> Motion:
    """The motion without a converter-added T-pose frame 0 (unchanged if there is none)."""
    if has_converter_tpose(motion):
        return motion.slice(1, motion.num_frames - 1)
    return motion
