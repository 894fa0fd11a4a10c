"""The one task builder: a batch (diagrams x seeds x engines x resolutions x samples) becomes
a list of :class:`FarmTask`, each one Blender (or bpy) process running ``batch_render.py`` on
one diagram with one seed into its own output folder. Every backend (serial, Dask, Flamenco,
Open Job Description) runs this same list; the Flamenco job type and the OpenJD template
rebuild the same argv from their settings (tests compare them).
"""

from __future__ import annotations

import importlib.util
import os
import posixpath
import re
import shutil
import sys
from dataclasses import dataclass, field, replace
from itertools import product
from pathlib import Path

from ..errors import FarmError
from ..retarget.sources import EXPORT_FORMATS, absolute_rig, parse_rig

#: ``batch_render.py`` beside the extension's ``__init__.py`` (the repository root).
DEFAULT_SCRIPT = Path(__file__).resolve().parents[2] / "batch_render.py"
ENGINES = ("workbench", "eevee", "cycles")
_RESOLUTION = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")
_DIGITS = re.compile(r"^[0-9]+$")
_PYTHON_NAME = re.compile(r"^python(\d+(\.\d+)*)?(\.exe)?$", re.IGNORECASE)


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds in Flamenco's frame-range notation: ``"0-7"``, ``"1,3,5-9"``, ``"2..4"``.
    Sorted, without repeats; raises :class:`FarmError` naming the bad part."""
    seeds: set[int] = set()
    for part in str(text).replace("..", "-").split(","):
        part = part.strip()
        bounds = [b.strip() for b in part.split("-")]
        if not part or len(bounds) > 2 or not all(_DIGITS.match(b) for b in bounds):
            raise FarmError(f"seed range part {part!r} is not N or A-B", where=f"seeds {text!r}",
                            hint="write seeds like 0-7 or 1,3,5-9 (non-negative integers)")
        lo, hi = int(bounds[0]), int(bounds[-1])
        if hi < lo:
            raise FarmError(f"seed range {part!r} runs backwards", where=f"seeds {text!r}",
                            hint=f"write {hi}-{lo}")
        seeds.update(range(lo, hi + 1))
    return tuple(sorted(seeds))


def format_seeds(seeds) -> str:
    """The shortest range notation of ``seeds`` (``[0, 1, 2, 5]`` -> ``"0-2,5"``), read back by
    :func:`parse_seeds`, Flamenco's job type and Open Job Description's range expressions."""
    parts: list[str] = []
    values = sorted(set(int(s) for s in seeds))
    start = prev = None
    for s in values + [None]:
        if start is not None and (s is None or s != prev + 1):
            parts.append(str(start) if start == prev else f"{start}-{prev}")
            start = None
        if s is not None and start is None:
            start = s
        prev = s
    return ",".join(parts)


def format_number(value: float | int) -> str:
    """The text of a number on a command line, the same as JavaScript's ``String(x)`` for the
    values used here (``10.0`` -> ``"10"``, ``0.5`` -> ``"0.5"``), so argv built by the
    Flamenco job type equals argv built here."""
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def check_resolution(text: str) -> str:
    """``"640x360"`` normalised; raises :class:`FarmError` otherwise."""
    m = _RESOLUTION.match(str(text))
    if not m or int(m.group(1)) < 4 or int(m.group(2)) < 4:
        raise FarmError(f"resolution {text!r} must look like 640x360", where="--resolution")
    return f"{int(m.group(1))}x{int(m.group(2))}"


@dataclass(frozen=True)
class Launcher:
    """How a task process starts: ``kind`` "blender" (a Blender binary: ``blender -b [FILE]
    --python-exit-code 1 --python batch_render.py -- ARGS``) or "python" (a Python with the
    ``bpy`` module: ``python batch_render.py -- [--blend FILE] ARGS``)."""

    exe: str
    kind: str = "blender"

    @classmethod
    def detect(cls, exe: str | None) -> "Launcher":
        """``exe`` named ``python``, ``python3``, ``python3.11`` (or a venv's) is a Python with
        bpy; anything else is a Blender binary. Without ``exe``: ``blender`` on PATH, else
        this Python when it can import bpy."""
        if exe:
            return cls(str(exe), "python" if _PYTHON_NAME.match(Path(exe).name) else "blender")
        found = shutil.which("blender")
        if found:
            return cls(found, "blender")
        if importlib.util.find_spec("bpy") is not None:
            return cls(sys.executable, "python")
        raise FarmError("no Blender found: no `blender` on PATH and this Python has no bpy",
                        where="--blender",
                        hint="give --blender /path/to/blender (or a Python with bpy installed)")


@dataclass(frozen=True)
class FarmTask:
    """One Blender invocation: ``play`` (the diagram's file stem) rendered with ``seed``
    (and an optional engine / resolution / samples variant) into ``out``, a folder no other
    task of the batch writes."""

    name: str                    # unique in the batch: "screen-seed-3[-eevee-1280x720-s64]"
    play: str
    seed: int
    diagram: str
    out: str                     # posix path: OUT/<play>/seed-<n>[-variant]
    script: str                  # batch_render.py as the worker sees it
    script_args: tuple[str, ...]  # what batch_render.py receives after "--"
    blend: str | None = None
    engine: str | None = None
    resolution: str | None = None
    samples: int | None = None
    variant: str = ""            # the axes that vary in the batch, for people: "eevee 1280x720"

    def python_args(self) -> list[str]:
        """The ``--python`` part of a Blender command line (what Flamenco's ``args`` holds)."""
        return python_args(self.script, self.script_args)

    def argv(self, launcher: Launcher) -> list[str]:
        """The full command line for ``launcher``."""
        return launch_argv(launcher, self.script, self.blend, self.script_args)

    def flamenco_command(self) -> dict:
        """The parameters of Flamenco's ``blender-render`` command for this task: the worker
        runs ``{blender} {blenderArgs} argsBefore blendfile args`` (``blenderArgs`` holds
        ``-b``), i.e. :meth:`argv` with the manager's Blender."""
        return {"exe": "{blender}", "exeArgs": "{blenderArgs}", "argsBefore": [],
                "blendfile": self.blend or "", "args": self.python_args()}

    def to_dict(self) -> dict:
        return {"name": self.name, "play": self.play, "seed": self.seed,
                "diagram": self.diagram, "out": self.out, "script": self.script,
                "script_args": list(self.script_args), "blend": self.blend,
                "engine": self.engine, "resolution": self.resolution, "samples": self.samples,
                "variant": self.variant}


def python_args(script: str, script_args) -> list[str]:
    return ["--python-exit-code", "1", "--python", script, "--", *script_args]


def launch_argv(launcher: Launcher, script: str, blend: str | None, script_args) -> list[str]:
    """``blender -b [BLEND] --python-exit-code 1 --python SCRIPT -- ARGS``, or for a Python
    with bpy ``python SCRIPT -- [--blend BLEND] ARGS``."""
    if launcher.kind == "python":
        return [launcher.exe, script, "--", *(["--blend", blend] if blend else []), *script_args]
    return [launcher.exe, "-b", *([blend] if blend else []), *python_args(script, script_args)]


@dataclass(frozen=True)
class BatchSpec:
    """What a user asks for: every diagram with every seed (and every engine, resolution and
    samples value given), into ``out``. ``None`` leaves a flag to batch_render.py's defaults;
    ``extra_args`` go to every task after the built flags (e.g. ``--frames``).
    ``allow_infeasible`` passes ``--allow-infeasible``: a task whose play has no
    violation-free scene exits 0 (it is rendered either way). ``rigs``, ``rig_map``,
    ``exports`` and ``keep_nla`` pass ``--rig`` (each), ``--rig-map``, ``--export`` (each)
    and ``--keep-nla`` to every task: the players on the user's characters, exported."""

    diagrams: tuple[str, ...]
    seeds: tuple[int, ...]
    out: str
    library: str | None = None
    engines: tuple[str | None, ...] = (None,)
    resolutions: tuple[str | None, ...] = (None,)
    samples: tuple[int | None, ...] = (None,)
    time_limit: float | None = None
    chains: int | None = None
    blend: str | None = None
    still: bool = True
    video: bool = True
    allow_infeasible: bool = False
    rigs: tuple[str, ...] = ()            # --rig values ([ID=]FILE[:OBJECT]), in order
    rig_map: str | None = None            # --rig-map MAP.json
    exports: tuple[str, ...] = ()         # --export glb|fbx
    keep_nla: bool = False                # --keep-nla: the characters' keys as NLA strips
    script: str = str(DEFAULT_SCRIPT)
    extra_args: tuple[str, ...] = field(default_factory=tuple)

    def resolved(self) -> "BatchSpec":
        """Absolute paths (workers may start in another folder). Symbolic links are kept: a
        shared-storage link may be the only name the workers know."""
        def absolute(p: str | None) -> str | None:
            return None if p in (None, "") else os.path.abspath(os.path.expanduser(p))
        return replace(self, diagrams=tuple(absolute(d) for d in self.diagrams),
                       out=absolute(self.out), library=absolute(self.library),
                       blend=absolute(self.blend), script=absolute(self.script),
                       rigs=tuple(absolute_rig(r) for r in self.rigs),
                       rig_map=absolute(self.rig_map))


def task_args(spec: "BatchSpec", *, diagram: str, library: str | None, out: str, seed: str,
              engine: str | None, resolution: str | None, samples: str | None) -> list[str]:
    """batch_render.py's arguments for one task (the values may be a template's
    placeholders: the OpenJD template builds its argv with this too)."""
    args = ["--diagram", diagram]
    if library:
        args += ["--library", library]
    args += ["--out", out, "--seed", seed]
    for flag, value in (("--engine", engine), ("--resolution", resolution),
                        ("--samples", samples)):
        if value:
            args += [flag, value]
    if spec.time_limit:
        args += ["--time-limit", format_number(spec.time_limit)]
    if spec.chains:
        args += ["--chains", str(spec.chains)]
    if spec.still:
        args += ["--still"]
    if not spec.video:
        args += ["--no-video"]
    if spec.allow_infeasible:
        args += ["--allow-infeasible"]
    return args + character_args(spec) + list(spec.extra_args)


def character_args(spec: "BatchSpec") -> list[str]:
    """batch_render.py's character and export flags of a batch (the same for every task)."""
    args = []
    for rig in spec.rigs:
        args += ["--rig", rig]
    if spec.rig_map:
        args += ["--rig-map", spec.rig_map]
    for fmt in spec.exports:
        args += ["--export", fmt]
    if spec.keep_nla:
        args += ["--keep-nla"]
    return args


def play_name(diagram: str) -> str:
    """The play's name: the diagram file's stem, as batch_render.py names its outputs."""
    return posixpath.splitext(posixpath.basename(str(diagram).replace("\\", "/")))[0]


def _suffix(value, many: bool, fmt=str) -> str:
    return f"-{fmt(value)}" if many and value is not None else ""


def build_tasks(spec: BatchSpec) -> list[FarmTask]:
    """diagrams x seeds x engines x resolutions x samples -> tasks, in that nesting order.

    The folder of a task is ``OUT/<play>/seed-<n>``, plus ``-<engine>``, ``-<WxH>``,
    ``-s<N>`` for every axis with more than one value. Raises :class:`FarmError` for an
    empty batch, two diagrams with one name, or a bad engine or resolution."""
    if not spec.diagrams:
        raise FarmError("the batch has no diagram", where="--diagram",
                        hint="give one or more diagram JSON files")
    if not spec.seeds:
        raise FarmError("the batch has no seed", where="--seeds", hint="e.g. --seeds 0-7")
    names: dict[str, str] = {}
    for d in spec.diagrams:
        name = play_name(d)
        if name in names and names[name] != d:
            raise FarmError(f"two diagrams are both named {name!r}: {names[name]} and {d}",
                            where="--diagram",
                            hint="rename one: each play's outputs go to OUT/<file stem>/")
        names[name] = d
    for e in spec.engines:
        if e is not None and e not in ENGINES:
            raise FarmError(f"unknown engine {e!r}", where="--engine",
                            hint=f"use one of {', '.join(ENGINES)}")
    for fmt in spec.exports:
        if fmt not in EXPORT_FORMATS:
            raise FarmError(f"unknown export format {fmt!r}", where="--export",
                            hint=f"use one of {', '.join(EXPORT_FORMATS)}")
    for rig in spec.rigs:
        if parse_rig(rig).file is None:
            raise FarmError(f"--rig {rig}: a farm task needs a character file",
                            where="--rig", hint="give FILE, FILE:OBJECT or ID=FILE[:OBJECT] "
                            "with a .blend, .fbx, .glb or .gltf file the workers can read")
    resolutions = tuple(None if r is None else check_resolution(r) for r in spec.resolutions)
    many_e, many_r, many_s = (len(spec.engines) > 1, len(resolutions) > 1,
                              len(spec.samples) > 1)
    tasks = []
    for diagram, seed, engine, res, samples in product(
            dict.fromkeys(spec.diagrams), spec.seeds, spec.engines, resolutions, spec.samples):
        play = play_name(diagram)
        folder = (f"seed-{seed}{_suffix(engine, many_e)}{_suffix(res, many_r)}"
                  f"{_suffix(samples, many_s, lambda s: f's{s}')}")
        out = posixpath.normpath(posixpath.join(str(spec.out).replace("\\", "/"), play, folder))
        args = task_args(spec, diagram=diagram, library=spec.library, out=out, seed=str(seed),
                         engine=engine, resolution=res,
                         samples=str(samples) if samples else None)
        variant = " ".join(v for v, many in ((engine, many_e), (res, many_r),
                                             (f"{samples} samples", many_s)) if many and v)
        tasks.append(FarmTask(name=f"{play}-{folder}", play=play, seed=seed, diagram=diagram,
                              out=out, script=spec.script, script_args=tuple(args),
                              blend=spec.blend, engine=engine, resolution=res,
                              samples=samples, variant=variant))
    return tasks
