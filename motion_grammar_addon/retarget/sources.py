"""The ``--rig`` notation, shared by ``batch_render.py``, the farm and the Blender side.

``FILE[:OBJECT]`` puts every player on a rig; ``ID=FILE[:OBJECT]`` one player or a team
(``offense=`` / ``defense=``); a bare name is an armature of the open scene. Pure text: no
file is opened here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import PurePath

FILE_TYPES = (".blend", ".fbx", ".glb", ".gltf")
EXPORT_FORMATS = ("glb", "fbx")


@dataclass(frozen=True)
class RigSpec:
    """One ``--rig`` value: ``key`` (player id, team or ``*``), ``file`` (None: an armature
    of the scene) and ``object``."""

    key: str
    file: str | None
    object: str | None

    def text(self) -> str:
        body = (f"{self.file}:{self.object}" if self.object else self.file) if self.file \
            else (self.object or "")
        return body if self.key == "*" else f"{self.key}={body}"


def parse_source(text: str) -> tuple[str | None, str | None]:
    """``FILE[:OBJECT]`` or an armature name -> (file, object)."""
    if PurePath(text).suffix.lower() in FILE_TYPES or os.path.isfile(text):
        return text, None
    head, sep, tail = text.rpartition(":")
    if sep and PurePath(head).suffix.lower() in FILE_TYPES:
        return head, tail or None
    return None, text


def parse_rig(text: str) -> RigSpec:
    """A ``--rig`` value (``[ID=]FILE[:OBJECT]``)."""
    key, sep, rest = text.partition("=")
    if sep and key and "/" not in key and "\\" not in key and not PurePath(key).suffix:
        return RigSpec(key, *parse_source(rest))
    return RigSpec("*", *parse_source(text))


def absolute_rig(text: str) -> str:
    """The same ``--rig`` value with its file made absolute (workers start elsewhere)."""
    spec = parse_rig(text)
    if spec.file is None:
        return text
    path = os.path.abspath(os.path.expanduser(spec.file))
    return RigSpec(spec.key, path, spec.object).text()
