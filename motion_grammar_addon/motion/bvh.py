"""BVH reader and writer.

The HIERARCHY of a plainly written file (one statement per line, as every exporter writes
it) is read line by line without bookkeeping; anything else goes to the token-by-token parser
that tracks line numbers for its errors. The MOTION block is parsed in one pass by numpy's C
text parser, and the Euler -> quaternion conversion runs once per rotation order over all
frames and joints. Only when a fast path finds a problem does the slower path run, to name
the exact line, column and token.

Values stay in file units and axes (see :mod:`.units` for metres and the Z-up court frame).
"""

from __future__ import annotations

import io
import logging
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BVHError
from .motion import Motion
from .rotations import euler_components_to_quat, quat_to_euler
from .skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Skeleton

log = logging.getLogger(__name__)

_CANONICAL_CHANNEL = {c.lower(): c for c in ROTATION_CHANNELS + POSITION_CHANNELS}
_MOTION_RE = re.compile(rb"(?m)^[ \t]*MOTION[ \t]*\r?$")
_HINT_NUMBERS = "each MOTION line must hold exactly one number per channel"


class _Tokens:
    """Whitespace tokens of the HIERARCHY with their 1-based line numbers."""

    def __init__(self, text: str, source: str, motion_line: int | None = None) -> None:
        self.motion_line = motion_line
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
            if self.motion_line is not None:
                raise self.error(f"found 'MOTION' but the hierarchy is not finished, expected "
                                 f"{expected}", self.motion_line,
                                 hint="a '}' is missing or the hierarchy is cut short")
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


@dataclass
class _Joints:
    """The skeleton as a HIERARCHY parser collects it, joint by joint."""

    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)

    def add(self, name: str, parent: int, offset, chans: tuple[str, ...] = ()) -> int:
        self.names.append(name)
        self.parents.append(parent)
        self.offsets.append(offset)
        self.channels.append(chans)
        return len(self.names) - 1

    def skeleton(self) -> Skeleton:
        return Skeleton(self.names, np.array(self.parents),
                        np.array(self.offsets).reshape(-1, 3), self.channels, self.end_sites)


def _parse_hierarchy(tokens: _Tokens) -> Skeleton:
    """The skeleton of any HIERARCHY, token by token, with file:line errors."""
    _expect_start(tokens)
    joints = _Joints()
    name_lines: dict[str, int] = {}
    tok, line = tokens.next("'ROOT'")
    if tok.upper() != "ROOT":
        raise tokens.error(f"expected 'ROOT', found {tok!r}", line)
    _read_joint(tokens, joints, -1, line, name_lines)
    stack = [0]       # iterative descent: the joints whose '{' block we are inside
    while stack:
        tok, line = tokens.next("'JOINT', 'End Site' or '}'")
        upper = tok.upper()
        if upper == "JOINT":
            stack.append(_read_joint(tokens, joints, stack[-1], line, name_lines))
        elif upper == "END":
            _read_end_site(tokens, joints, stack[-1], line)
        elif tok == "}":
            stack.pop()
        elif upper == "ROOT":
            raise tokens.error("a second ROOT is not supported", line,
                               hint="export one skeleton per BVH file")
        else:
            raise tokens.error(f"expected 'JOINT', 'End Site' or '}}', found {tok!r}", line)
    if tokens.peek() is not None:
        tok, line = tokens.next("MOTION")
        if tok.upper() == "ROOT":
            raise tokens.error("a second ROOT is not supported", line,
                               hint="export one skeleton per BVH file")
        raise tokens.error(f"unexpected {tok!r} after the hierarchy, expected 'MOTION'", line)
    return joints.skeleton()


def _expect_start(tokens: _Tokens) -> None:
    """The opening ``HIERARCHY`` keyword, or the error naming what the file starts with."""
    first = tokens.peek()
    if first is None and tokens.motion_line is not None:
        raise tokens.error("missing HIERARCHY: the file starts with its MOTION block",
                           tokens.motion_line,
                           hint="a BVH file starts with HIERARCHY then ROOT; restore the "
                                "skeleton definition before MOTION")
    if first is None or first.upper() != "HIERARCHY":
        raise tokens.error(f"not a BVH file: expected 'HIERARCHY', found "
                           f"{first!r}" if first else "not a BVH file: it is empty",
                           hint="a BVH file starts with HIERARCHY then ROOT")
    tokens.expect("HIERARCHY")


def _read_joint(tokens: _Tokens, joints: _Joints, parent: int, line: int,
                name_lines: dict[str, int]) -> int:
    """A ROOT/JOINT statement after its keyword: name, '{', OFFSET, CHANNELS; its index."""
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
        chans = _read_channels(tokens, name)
    return joints.add(name, parent, offset, chans)


def _read_channels(tokens: _Tokens, name: str) -> tuple[str, ...]:
    """``CHANNELS n c1 .. cn`` of joint ``name``, canonical channel names."""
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
    return tuple(parsed)


def _read_end_site(tokens: _Tokens, joints: _Joints, joint: int, line: int) -> None:
    """An ``End Site { OFFSET x y z }`` block of ``joint`` after its ``End`` keyword."""
    rest = tokens.rest_of_line(line)
    brace = bool(rest) and rest[-1] == "{"
    if brace:
        rest = rest[:-1]
    if [r.upper() for r in rest] != ["SITE"]:
        raise tokens.error(f"expected 'End Site', found 'End {' '.join(rest)}'", line)
    if not brace:
        tokens.expect("{")
    tokens.expect("OFFSET")
    site = [tokens.number(f"End Site OFFSET of {joints.names[joint]!r}") for _ in range(3)]
    tokens.expect("}")
    if joint in joints.end_sites:
        raise tokens.error(f"joint {joints.names[joint]!r} has two End Sites", line)
    joints.end_sites[joint] = np.array(site)


# _fast_hierarchy's states: 0 before HIERARCHY, 1 expect ROOT, 2 expect '{' of a joint,
# 3 expect its OFFSET, 4 CHANNELS / JOINT / End / '}', 5 JOINT / End / '}', 6 expect '{' of
# an End Site, 7 expect its OFFSET, 8 expect its '}', 9 hierarchy closed
_FAST_CLOSED = 9


def _fast_hierarchy(text: str) -> Skeleton | None:
    """The skeleton of a HIERARCHY written one statement per line, or None.

    Accepts only lines ``HIERARCHY``, ``ROOT|JOINT name [{]``, ``{``, ``OFFSET x y z``,
    ``CHANNELS n c1 .. cn``, ``End Site [{]``, ``}`` and blank lines, in the BVH grammar's
    order, with one-word joint names. On those the result equals :func:`_parse_hierarchy`'s;
    anything else (including every error) returns None so that the line-numbered parser
    runs and names the problem.
    """
    joints = _Joints()
    seen: set[str] = set()
    stack: list[int] = []
    state = 0
    try:
        for line in text.splitlines():
            toks = line.split()
            if toks:
                state = _fast_statement(toks, state, joints, seen, stack)
                if state is None:
                    return None
    except (ValueError, KeyError, IndexError):
        return None
    return joints.skeleton() if state == _FAST_CLOSED else None


def _fast_statement(toks: list[str], state: int, joints: _Joints, seen: set[str],
                    stack: list[int]) -> int | None:
    """The state after one statement of a plainly written HIERARCHY (None: not plain, let the
    line-numbered parser read the file); ValueError/KeyError/IndexError mean the same."""
    head = toks[0].upper()
    if state == 0:
        return 1 if len(toks) == 1 and head == "HIERARCHY" else None
    if state in (1, 4, 5) and head in ("ROOT", "JOINT"):
        if (head == "ROOT") != (state == 1) or not 2 <= len(toks) <= 3:
            return None
        name = toks[1]
        if name == "{" or name in seen or (len(toks) == 3 and toks[2] != "{"):
            return None
        seen.add(name)
        stack.append(joints.add(name, stack[-1] if stack else -1, None))
        return 3 if len(toks) == 3 else 2
    if state in (2, 6):
        return state + 1 if len(toks) == 1 and toks[0] == "{" else None
    if state in (3, 7):
        if len(toks) != 4 or head != "OFFSET":
            return None
        offset = (float(toks[1]), float(toks[2]), float(toks[3]))
        if not (math.isfinite(offset[0]) and math.isfinite(offset[1])
                and math.isfinite(offset[2])):
            return None
        if state == 3:
            joints.offsets[-1] = offset
            return 4
        joints.end_sites[stack[-1]] = np.array(offset)
        return 8
    if state == 4 and head == "CHANNELS":
        count = int(toks[1])
        if count < 0 or len(toks) != 2 + count:
            return None
        chans = tuple(_CANONICAL_CHANNEL[c.lower()] for c in toks[2:])
        if len(set(chans)) != count:
            return None
        joints.channels[-1] = chans
        return 5
    if state in (4, 5) and head == "END":
        if not 2 <= len(toks) <= 3 or toks[1].upper() != "SITE" \
                or (len(toks) == 3 and toks[2] != "{") or stack[-1] in joints.end_sites:
            return None
        return 7 if len(toks) == 3 else 6
    if state in (4, 5, 8) and toks[0] == "}":
        if len(toks) != 1:
            return None
        if state == 8:
            return 5
        stack.pop()
        return 5 if stack else _FAST_CLOSED
    return None


_HEADER_PATTERNS = {"Frames": r"Frames", "Frame Time": r"Frame\s*Time"}


def _header_value(line: bytes, label: str, source: str, lineno: int) -> str:
    text = line.decode("utf-8", errors="replace").strip()
    match = re.fullmatch(rf"{_HEADER_PATTERNS[label]}\s*:?\s*(\S+)", text, flags=re.IGNORECASE)
    if not match:
        raise BVHError(f"expected '{label}: <value>', found {text!r}", where=f"{source}:{lineno}",
                       hint="the MOTION line is followed by 'Frames: N' and "
                            "'Frame Time: seconds'")
    return match.group(1)


def _snap_fps(frame_time: float) -> float:
    fps = 1.0 / frame_time
    nearest = round(fps)
    return float(nearest) if nearest > 0 and abs(fps - nearest) < 1e-3 * fps else fps


def _diagnose_motion_block(data: bytes, first_line: int, frames: int, channels: int,
                           source: str, frames_line: int) -> BVHError:
    """Failure path only: walk the MOTION lines in Python to name the first bad one."""
    seen = 0
    last = first_line
    for k, raw_line in enumerate(data.split(b"\n")):
        tokens = raw_line.split()
        if not tokens:
            continue
        lineno = first_line + k
        last = lineno
        if seen == frames:
            return BVHError(f"more frame lines than 'Frames: {frames}' (line {frames_line}) "
                            f"declares", where=f"{source}:{lineno}", hint="fix the Frames count")
        for column, tok in enumerate(tokens, start=1):
            try:
                value = float(tok)
            except ValueError:
                shown = tok.decode("utf-8", errors="replace")
                return BVHError(f"expected a number in column {column}, found {shown!r}",
                                where=f"{source}:{lineno}", hint=_HINT_NUMBERS)
            if not np.isfinite(value):
                shown = tok.decode("utf-8", errors="replace")
                return BVHError(f"value {shown!r} in column {column} is not a finite number",
                                where=f"{source}:{lineno}",
                                hint="NaN or infinity in the capture; clean the take")
        if len(tokens) != channels:
            return BVHError(f"expected {channels} values (one per channel), found {len(tokens)}",
                            where=f"{source}:{lineno}", hint=_HINT_NUMBERS)
        seen += 1
    if seen < frames:
        return BVHError(f"truncated MOTION block: 'Frames: {frames}' (line {frames_line}) but "
                        f"only {seen} frame lines", where=f"{source}:{last}",
                        hint="the file was cut off; re-export it or fix the Frames count")
    return BVHError("MOTION block could not be parsed", where=f"{source}:{first_line}",
                    hint=_HINT_NUMBERS)


def _parse_motion_block(data: bytes, first_line: int, frames: int, channels: int,
                        source: str, frames_line: int, start: int = 0) -> np.ndarray:
    """All MOTION values as ``(frames, channels)``, from ``data[start:]`` (so a caller with
    the whole file need not copy its frame lines out of it).

    Fast path: numpy's C text parser reads the whole block at once; the result is accepted
    only if it has exactly ``frames`` rows of ``channels`` finite values (it already rejects
    rows of unequal length). Anything else goes to :func:`_diagnose_motion_block`.
    """
    if frames == 0 or channels == 0:
        values = np.zeros((frames, channels))
        if data[start:].strip() or (frames and not channels):
            raise _diagnose_motion_block(data[start:], first_line, frames, channels, source,
                                         frames_line)
        return values
    stream = io.BytesIO(data)                        # shares the bytes object, no copy
    stream.seek(start)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # loadtxt warns on an empty block
            values = np.loadtxt(stream, dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        values = None
    if (values is None or values.shape != (frames, channels)
            or not np.isfinite(values).all()):
        raise _diagnose_motion_block(data[start:], first_line, frames, channels, source,
                                     frames_line)
    return values


def channel_layout(skeleton: Skeleton):
    """Where each joint's channels sit in a MOTION row: rotation columns grouped by rotation
    order, position columns per joint, and the joints without rotation channels."""
    column = 0
    by_order: dict[str, tuple[list[int], list[list[int]]]] = {}
    position_columns: dict[int, list[tuple[int, int]]] = {}  # joint -> [(axis, column)]
    unrotated = []
    for j, chans in enumerate(skeleton.channels):
        rot_cols = []
        for c in chans:
            if c in POSITION_CHANNELS:
                position_columns.setdefault(j, []).append(("XYZ".index(c[0]), column))
            else:
                rot_cols.append(column)
            column += 1
        if rot_cols:
            joints, cols = by_order.setdefault(skeleton.rotation_order(j), ([], []))
            joints.append(j)
            cols.append(rot_cols)
        else:
            unrotated.append(j)
    return by_order, position_columns, unrotated


def _positions(skeleton: Skeleton, columns: np.ndarray, position_columns: dict,
               frames: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Root positions ``(F, 3)`` and, when a non-root joint has position channels, every
    joint's translation ``(F, J, 3)``, from channel-major ``columns``."""
    J = skeleton.num_joints
    root = np.empty((frames, 3))
    root[:] = skeleton.offsets[0] if J else 0.0
    for axis, col in position_columns.get(0, []):
        root[:, axis] = columns[col]
    translations = None
    if any(j > 0 for j in position_columns):
        translations = np.broadcast_to(skeleton.offsets, (frames, J, 3)).copy()
        translations[:, 0] = root
        for j, pairs in position_columns.items():
            for axis, col in pairs:
                translations[:, j, axis] = columns[col]
    return root, translations


def _rotation_planes(skeleton: Skeleton, columns: np.ndarray, layout=None) -> np.ndarray:
    """Local quaternions of every joint from channel-major ``columns``, component-major
    ``(4, J, F)``: ``_values_to_motion``'s rotations are ``planes.transpose(2, 1, 0)``."""
    by_order, _positions_columns, unrotated = layout or channel_layout(skeleton)
    planes = np.empty((4, skeleton.num_joints, columns.shape[1]))
    every = list(range(skeleton.num_joints))
    for order, (joints, cols) in by_order.items():
        angles = columns[np.array(cols).T]                  # (len(order), Jg, F)
        if joints == every:                                 # one order for all joints
            euler_components_to_quat(angles, order, out=planes)
        else:
            planes[:, joints] = euler_components_to_quat(angles, order)
    if unrotated:
        planes[0, unrotated] = 1.0
        planes[1:, unrotated] = 0.0
    return planes


def _values_to_motion(skeleton: Skeleton, values: np.ndarray, fps: float, name: str) -> Motion:
    frames = values.shape[0]
    J = skeleton.num_joints
    rotations = np.empty((frames, J, 4))
    columns = np.ascontiguousarray(values.T)                 # (channels, F): one row per channel
    by_order, position_columns, unrotated = channel_layout(skeleton)
    for order, (joints, cols) in by_order.items():
        angles = columns[np.array(cols).T]                   # (len(order), Jg, F)
        quats = euler_components_to_quat(angles, order)      # (4, Jg, F)
        rotations[:, joints] = quats.transpose(2, 1, 0)
    if unrotated:
        rotations[:, unrotated] = (1.0, 0.0, 0.0, 0.0)
    root, translations = _positions(skeleton, columns, position_columns, frames)
    return Motion(skeleton, root, rotations, fps, translations, name=name)


@dataclass(eq=False)
class BVHData:
    """A parsed BVH file before its Euler angles become quaternions.

    ``values (F, channels)`` are the MOTION rows in file units and axes (every line parsed
    and checked). ``motion(frames)`` converts only the frames asked for, so a caller that
    keeps every 4th frame (120 -> 30 fps) converts a quarter of them, with the same values.
    """

    skeleton: Skeleton
    values: np.ndarray
    fps: float
    name: str

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    def motion(self, frames: np.ndarray | slice | None = None, fps: float | None = None) -> Motion:
        """Frames ``frames`` (default all) as a :class:`Motion` at ``fps`` (default the file's)."""
        values = self.values if frames is None else self.values[frames]
        return _values_to_motion(self.skeleton, values, self.fps if fps is None else fps,
                                 self.name)

    def planes(self, frames: np.ndarray | slice | None = None, layout=None):
        """Frames ``frames`` as ``(quaternion planes (4, J, F), root positions (F, 3), joint
        translations (F, J, 3) or None)``: the values of :meth:`motion` with the rotations
        component-major (``Motion.rotations == planes.transpose(2, 1, 0)``), the layout that
        vectorised conversions on them want. ``layout``: ``channel_layout(skeleton)``."""
        values = self.values if frames is None else self.values[frames]
        columns = values.T                 # gathered per rotation order, no transposed copy
        layout = layout or channel_layout(self.skeleton)
        root, translations = _positions(self.skeleton, columns, layout[1], values.shape[0])
        return _rotation_planes(self.skeleton, columns, layout), root, translations

    def positions(self, frames: np.ndarray | slice | None = None):
        """Only ``Motion.root_positions`` and ``Motion.joint_translations`` of ``frames``."""
        values = self.values if frames is None else self.values[frames]
        columns = np.ascontiguousarray(values.T)
        return _positions(self.skeleton, columns, channel_layout(self.skeleton)[1],
                          values.shape[0])


class _Header:
    """The parsed HIERARCHY and MOTION header of a file, and where its frame lines start."""

    def __init__(self, data: bytes, source: str,
                 skeletons: dict[str, Skeleton] | None = None) -> None:
        match = _MOTION_RE.search(data)
        header_end = match.start() if match else len(data)
        try:
            header_text = data[:header_end].decode("utf-8")
        except UnicodeDecodeError:
            header_text = data[:header_end].decode("latin-1")
        if "\x00" in header_text[:4096]:
            raise BVHError("not a BVH file: binary data", where=f"{source}:1",
                           hint="a BVH file is text starting with HIERARCHY")
        motion_line = data.count(b"\n", 0, match.start()) + 1 if match else None
        # files of one capture session repeat the same HIERARCHY text: parsed once per text
        skeleton = skeletons.get(header_text) if skeletons is not None and match else None
        if skeleton is None:
            skeleton = _fast_hierarchy(header_text) if match else None
            if skeleton is None:       # unusual layout or an error: the line-numbered parser
                tokens = _Tokens(header_text, source, motion_line)
                skeleton = _parse_hierarchy(tokens)
            if skeletons is not None and match:
                skeletons[header_text] = skeleton
        self.skeleton = skeleton
        if match is None or motion_line is None:
            raise BVHError("missing 'MOTION' section after the hierarchy",
                           where=f"{source}:{tokens.current_line()}", hint="the file is truncated")
        # The rest of the MOTION line, then the 'Frames:' and 'Frame Time:' lines, then frames
        # (``data[match.end():].split(b"\n", 3)`` without copying the frame lines twice).
        starts = [match.end()]
        while len(starts) < 4:
            newline = data.find(b"\n", starts[-1])
            if newline < 0:
                break
            starts.append(newline + 1)
        lines = [data[a:b - 1] for a, b in zip(starts, starts[1:])]
        if len(starts) < 4:                          # the file ends before any frame line
            lines.append(data[starts[-1]:])
        if len(lines) < 3:
            raise BVHError("truncated MOTION header, expected 'Frames:' and 'Frame Time:'",
                           where=f"{source}:{motion_line}", hint="the file is truncated")
        self.frames_line, time_line = motion_line + 1, motion_line + 2
        frames_text = _header_value(lines[1], "Frames", source, self.frames_line)
        try:
            self.frames = int(frames_text)
        except ValueError:
            raise BVHError(f"expected an integer frame count, found {frames_text!r}",
                           where=f"{source}:{self.frames_line}") from None
        if self.frames < 0:
            raise BVHError(f"negative frame count {self.frames}",
                           where=f"{source}:{self.frames_line}")
        time_text = _header_value(lines[2], "Frame Time", source, time_line)
        try:
            self.frame_time = float(time_text)
        except ValueError:
            raise BVHError(f"expected the frame time in seconds, found {time_text!r}",
                           where=f"{source}:{time_line}") from None
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise BVHError(f"frame time must be a positive number of seconds, found "
                           f"{time_text!r}", where=f"{source}:{time_line}",
                           hint="for 30 fps write 0.0333333")
        self.data = data
        self.body_start = starts[3] if len(starts) > 3 else len(data)  # frame lines from here
        self.first_frame_line = time_line + 1

    @property
    def body(self) -> bytes:
        """The frame lines (a copy; the reader parses them in place, see ``body_start``)."""
        return self.data[self.body_start:]


def parse_bvh_data(data: bytes, source: str = "<bvh>", *,
                   skeletons: dict[str, Skeleton] | None = None) -> BVHData:
    """Parse BVH file contents up to the channel values; ``source`` names the file in errors.

    ``skeletons`` (HIERARCHY text -> Skeleton) lets a caller reading many files of one
    capture session parse their shared hierarchy once: files with the same text get the same
    (read-only) ``Skeleton`` object.
    """
    header = _Header(data, source, skeletons)
    values = _parse_motion_block(data, header.first_frame_line, header.frames,
                                 header.skeleton.num_channels, source, header.frames_line,
                                 header.body_start)
    log.debug("read %s: %d joints, %d frames at %g fps", source, header.skeleton.num_joints,
              values.shape[0], _snap_fps(header.frame_time))
    return BVHData(header.skeleton, values, _snap_fps(header.frame_time), Path(source).stem)


def parse_bvh(data: bytes, source: str = "<bvh>") -> Motion:
    """Parse BVH file contents; ``source`` names the file in errors."""
    return parse_bvh_data(data, source).motion()


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise BVHError(f"cannot read file: {exc.strerror or exc}", where=str(path),
                       hint="check the path and its permissions") from None


def read_bvh(path: str | Path) -> Motion:
    """Read a BVH file in its own units and axes. Raises :class:`BVHError` (``file:line``)."""
    return read_bvh_data(path).motion()


def read_bvh_data(path: str | Path, *, skeletons: dict[str, Skeleton] | None = None) -> BVHData:
    """:func:`read_bvh` up to the channel values (see :class:`BVHData`; ``skeletons`` as in
    :func:`parse_bvh_data`)."""
    path = Path(path)
    return parse_bvh_data(_read_bytes(path), str(path), skeletons=skeletons)


def read_bvh_skeleton(path: str | Path) -> tuple[Skeleton, int, float]:
    """Only the header: ``(skeleton, frames, frame_time)``, without parsing the frames."""
    path = Path(path)
    header = _Header(_read_bytes(path), str(path))
    return header.skeleton, header.frames, header.frame_time


def motion_to_values(motion: Motion, order: list[int] | None = None) -> np.ndarray:
    """``(F, channels)`` BVH channel values in the skeleton's channel layout, joints in
    ``order`` (default: index order)."""
    sk = motion.skeleton
    frames = motion.num_frames
    translations = motion.local_translations()
    out = np.zeros((frames, sk.num_channels))
    column = 0
    for j in (range(sk.num_joints) if order is None else order):
        chans = sk.channels[j]
        rot_order = sk.rotation_order(j)
        angles = quat_to_euler(motion.rotations[:, j], rot_order) if rot_order else None
        r = 0
        for c in chans:
            if c in POSITION_CHANNELS:
                out[:, column] = translations[:, j, "XYZ".index(c[0])]
            else:
                out[:, column] = angles[:, r]
                r += 1
            column += 1
    return out


def _depth_first_order(skeleton: Skeleton) -> list[int]:
    """Joint indices in BVH (depth-first) order; equal to ``range(J)`` for skeletons read
    from BVH, different when joints were added in another parent-before-child order."""
    children: list[list[int]] = [[] for _ in range(skeleton.num_joints)]
    for j in range(1, skeleton.num_joints):
        children[int(skeleton.parents[j])].append(j)
    order: list[int] = []
    stack = [0] if skeleton.num_joints else []
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order


def format_bvh(motion: Motion, *, precision: int = 10) -> str:
    """BVH text of a motion (LF line endings, tab indentation).

    Joints are written depth-first, as BVH requires; reading the text back gives the joints
    in that order (the same order for any skeleton that came from a BVH file).
    """
    sk = motion.skeleton
    order = _depth_first_order(sk)
    lines = ["HIERARCHY"]
    depth_of: dict[int, int] = {}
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

    for j in order:
        parent = int(sk.parents[j])
        close_until(parent)
        depth = 0 if parent < 0 else depth_of[parent] + 1
        depth_of[j] = depth
        ind = "\t" * depth
        lines.append(f"{ind}{'ROOT' if parent < 0 else 'JOINT'} {sk.names[j]}")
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
    values = motion_to_values(motion, order)
    if values.size:
        np.savetxt(body, values, fmt=f"%.{precision}g", delimiter=" ")
    return "\n".join(lines) + "\n" + body.getvalue()


def write_bvh(motion: Motion, path: str | Path, *, precision: int = 10) -> None:
    """Write a BVH file; :func:`read_bvh` of it gives the same motion to 1e-6."""
    Path(path).write_text(format_bvh(motion, precision=precision), encoding="utf-8")


def has_converter_tpose(motion: Motion) -> bool:
    """True when frame 0 is a T-pose the converter prepended (as in every ``cmu_mb2`` file).

    Such a frame keeps frame 1's root position exactly and sets most joints to exactly zero
    rotation (07_12 even follows it with an all-zero frame 1). The reader keeps all frames; callers that want
    only captured poses use :func:`drop_converter_tpose`.
    """
    if motion.num_frames < 2 or motion.skeleton.num_joints < 2:
        return False
    return is_converter_tpose(motion.rotations[0], motion.root_positions[:2])


def is_converter_tpose(first_rotations: np.ndarray, first_roots: np.ndarray) -> bool:
    """:func:`has_converter_tpose` from frame 0's local quaternions ``(J, 4)`` and the root
    positions of frames 0 and 1 ``(2, 3)`` (a motion of at least 2 frames and 2 joints)."""
    identity = np.all(first_rotations[:, 1:] == 0.0, axis=-1)            # (J,)
    same_root = np.array_equal(first_roots[0], first_roots[1])
    mostly_zero = identity.sum() >= 0.5 * first_rotations.shape[0]
    return bool(same_root and mostly_zero)


def drop_converter_tpose(motion: Motion) -> Motion:
    """The motion without a converter-added T-pose frame 0 (unchanged if there is none)."""
    if has_converter_tpose(motion):
        return motion.slice(1, motion.num_frames - 1)
    return motion
