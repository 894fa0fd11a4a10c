"""``blender -b ...`` emulated with the bpy module (there is no Blender binary here).

    python fake_blender.py [--extension REPO_DIR] [--pref NAME=VALUE]... \\
        blender -b [FILE.blend] [-S SCENE] [--python-expr EXPR] [--python-exit-code N] \\
        --python SCRIPT.py [-- SCRIPT ARGS...]

Before ``blender`` (emulator options): ``--extension`` enables the add-on from a folder the
way an installed, enabled extension is loaded at Blender's start-up (a user repository whose
directory holds ``motion_grammar``), and ``--pref`` sets its preferences (the user's saved
preferences). From ``blender`` on, the arguments are Blender's, handled in order as Blender's
``creator_args.cc`` does in background mode:

- a positional ``FILE.blend`` is opened (``bpy.ops.wm.open_mainfile``) where it appears;
- ``-S``/``--scene`` makes a scene current; ``--python-expr`` runs a string;
- ``--python-exit-code N`` sets the exit code for a script that raises;
- ``--python``/``-P`` runs the file like ``BPY_run_filepath``: a fresh module ``__main__``
  in ``sys.modules`` with ``__name__ == "__main__"``, ``__file__`` (absolute) and
  ``__builtins__``, the file compiled and executed in its dict (the script's folder is NOT on
  ``sys.path``), ``sys.argv`` = the whole Blender command line. An exception goes to
  ``PyErr_Print``: for ``SystemExit`` that ends the process with its code (CPython's
  ``handle_system_exit``), for anything else it prints the traceback, and Blender then exits
  with the ``--python-exit-code`` value if one was set, else goes on;
- ``--`` ends Blender's arguments; after the last one a background Blender exits 0.

Leaving: the add-on is disabled first (bpy 4.5 hangs at exit while an Operator/Panel class is
registered, a bpy-module artefact, not Blender's), then ``os._exit(code)``.
"""

from __future__ import annotations

import builtins
import os
import sys
import traceback
import types
from pathlib import Path

EXTENSION_ID = "motion_grammar"
REPO_MODULE = "mgfake"
_enabled: list[str] = []


def _finish(code: int) -> None:
    import addon_utils
    for module in _enabled:
        addon_utils.disable(module, default_set=True)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _system_exit_code(exc: SystemExit) -> int:
    """What CPython's ``handle_system_exit`` exits with."""
    code = exc.code
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def _enable_extension(repo_dir: str, prefs: list[str]) -> None:
    import addon_utils
    import bpy
    folder = Path(os.environ["TMPDIR"]) / "fake_blender_repo"
    folder.mkdir(parents=True, exist_ok=True)
    link = folder / EXTENSION_ID
    if not link.exists():
        link.symlink_to(Path(repo_dir).resolve(), target_is_directory=True)
    bpy.context.preferences.extensions.repos.new(
        name="Fake user repo", module=REPO_MODULE, custom_directory=str(folder), source='USER')
    module = f"bl_ext.{REPO_MODULE}.{EXTENSION_ID}"
    if addon_utils.enable(module, default_set=True, handle_error=None) is None:
        print(f"fake_blender: cannot enable {module}", file=sys.stderr)
        _finish(3)
    _enabled.append(module)
    values = bpy.context.preferences.addons[module].preferences
    for item in prefs:
        name, _, text = item.partition("=")
        current = getattr(values, name)
        if isinstance(current, bool):
            value = text.lower() in ("1", "true", "yes")
        elif isinstance(current, (int, float, str)):
            value = type(current)(text)
        else:                                   # a vector such as batch_resolution
            value = tuple(type(current[0])(v) for v in text.split(","))
        setattr(values, name, value)


def run_filepath(path: str) -> bool:
    """``BPY_run_filepath``: True when the script ran without an exception."""
    saved = sys.modules.get("__main__")
    main = types.ModuleType("__main__")
    main.__dict__.update(__name__="__main__", __file__=path, __builtins__=builtins)
    sys.modules["__main__"] = main
    try:
        with open(path, "rb") as f:
            code = compile(f.read(), path, "exec")
        exec(code, main.__dict__)
        return True
    except SystemExit as exc:              # PyErr_Print -> handle_system_exit -> Py_Exit
        _finish(_system_exit_code(exc))
    except BaseException:                  # PyErr_Print: the traceback, then go on
        traceback.print_exc()
        return False
    finally:
        sys.modules["__main__"] = saved
    return False


def main() -> None:
    argv = sys.argv[1:]
    k = argv.index("blender")
    own, blender_argv = argv[:k], argv[k:]
    extension, prefs = None, []
    i = 0
    while i < len(own):
        if own[i] == "--extension":
            extension, i = own[i + 1], i + 2
        elif own[i] == "--pref":
            prefs.append(own[i + 1])
            i += 2
        else:
            raise SystemExit(f"fake_blender: unknown option {own[i]}")
    del sys.path[0]                         # Blender does not put any script folder on sys.path
    import bpy
    if extension:
        _enable_extension(extension, prefs)
    sys.argv = list(blender_argv)           # Blender's sys.argv: its whole command line
    exit_code_on_error = 0
    i = 1
    while i < len(blender_argv):
        arg = blender_argv[i]
        if arg == "--":
            break
        if arg in ("-b", "--background"):
            i += 1
        elif arg in ("-S", "--scene"):
            bpy.context.window.scene = bpy.data.scenes[blender_argv[i + 1]]
            i += 2
        elif arg == "--python-exit-code":
            exit_code_on_error = int(blender_argv[i + 1])
            i += 2
        elif arg == "--python-expr":
            try:
                exec(compile(blender_argv[i + 1], "<blender string>", "exec"),
                     {"__name__": "__main__", "__builtins__": builtins})
            except SystemExit as exc:
                _finish(_system_exit_code(exc))
            except BaseException:
                traceback.print_exc()
            i += 2
        elif arg in ("--python", "-P"):
            path = os.path.abspath(blender_argv[i + 1])
            if not run_filepath(path) and exit_code_on_error:
                print(f"\nError: script failed, file: '{blender_argv[i + 1]}', exiting.",
                      file=sys.stderr)
                _finish(exit_code_on_error)
            i += 2
        elif not arg.startswith("-"):
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(arg))
            i += 1
        else:
            raise SystemExit(f"fake_blender: argument {arg} is not emulated")
    _finish(0)                              # background Blender: all arguments done, exit 0


if __name__ == "__main__":
    main()
