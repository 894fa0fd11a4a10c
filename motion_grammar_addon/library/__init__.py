"""Action library [B]: labelled clips cut from mocap takes, their features and transition costs.

``build_library(sources, labels_csv)`` reads SNU ``.lab`` annotations, a labels CSV or
file-name prefixes; ``load_library(path)`` reads a versioned ``.mglib``;
``default_library_path()`` is the sample library shipped with the extension.
"""

from pathlib import Path

from .build import build_library
from .clips import ActionLibrary, Clip
from .store import FORMAT_VERSION, load_library, read_header, save_library

_DATA = Path(__file__).resolve().parent.parent / "data" / "library"
DEFAULT_LIBRARY_NAME = "snu_basketball.mglib"


def default_library_path() -> Path:
    """The sample library shipped in ``motion_grammar_addon/data/library/``."""
    return _DATA / DEFAULT_LIBRARY_NAME


__all__ = ["ActionLibrary", "Clip", "build_library", "load_library", "save_library",
           "read_header", "default_library_path", "FORMAT_VERSION", "DEFAULT_LIBRARY_NAME"]
