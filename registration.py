"""Register/unregister of the add-on's UI packages (``operators``, ``panels``), all or nothing.

A UI module exposes ``classes`` (a tuple registered in order; PropertyGroups first) and may
define ``register()``/``unregister()`` hooks for anything else (Scene properties, menus,
handlers). Hooks run after the classes are registered and before they are unregistered.
Registration is all-or-nothing: a failure unregisters what was registered, because bpy 4.5
hangs at exit if an Operator or Panel class stays registered.
"""

from __future__ import annotations

import importlib
import logging

import bpy

log = logging.getLogger(__name__)


def load_modules(package: str, names: tuple[str, ...]) -> list:
    """Import the listed submodules of ``package`` (relative names)."""
    return [importlib.import_module(f".{name}", package) for name in names]


def _unregister_module(module) -> None:
    hook = getattr(module, "unregister", None)
    if hook is not None:
        try:
            hook()
        except Exception:  # keep going: every class must still be unregistered
            log.exception("unregister hook of %s failed", module.__name__)
    for cls in reversed(getattr(module, "classes", ())):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)


def register_modules(modules: list) -> None:
    done = []
    try:
        for module in modules:
            done.append(module)
            for cls in getattr(module, "classes", ()):
                bpy.utils.register_class(cls)
            hook = getattr(module, "register", None)
            if hook is not None:
                hook()
    except Exception:
        for module in reversed(done):
            _unregister_module(module)
        raise


def unregister_modules(modules: list) -> None:
    for module in reversed(modules):
        _unregister_module(module)
