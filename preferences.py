"""Add-on preferences (*Edit > Preferences > Add-ons > Motion Grammar*): the defaults every
synthesis and every batch render starts from.

- **Synthesis**: tempering chains, time limit, seed. A scene's Synthesis panel shows them
  under *Use preferences* (on by default); unticking it, or setting one of the scene's own
  values (in the panel or from Python), makes that scene override them, starting from the
  current preference values. ``synthesis_settings`` is the one place that decides which
  values a run gets: the operator and ``batch_render.py`` both call it.
- **Batch render**: engine, resolution, samples: what ``batch_render.py`` uses when its
  ``--engine`` / ``--resolution`` / ``--samples`` flags are absent (command-line flags always
  win; ``--seed`` / ``--time-limit`` / ``--chains`` likewise over the synthesis values).

``bl_idname`` is the add-on's root package (``__package__`` here): ``bl_ext.<repo>.motion_grammar``
for an installed extension. ``batch_render.py`` imports its own copy of the code under another
name, so it finds the enabled extension's preferences by the extension id
(``find_addon_preferences``). Nothing here runs at import time except class creation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import bpy

EXTENSION_ID = "motion_grammar"      # blender_manifest.toml ``id``
ADDON_MODULE = __package__           # the root package this module belongs to

# Built-in defaults: the preferences' defaults, and what runs get when no preferences exist
# (the add-on's code imported without being enabled, e.g. batch_render.py in a bare bpy).
DEFAULT_CHAINS = 4
DEFAULT_TIME_LIMIT = 10.0
DEFAULT_SEED = 0
DEFAULT_ENGINE = "workbench"
DEFAULT_RESOLUTION = (640, 360)
DEFAULT_SAMPLES = 0                  # 0: the engine's default (FXAA / 16 samples)

ENGINE_ITEMS = [
    ('workbench', "Workbench", "Fast solid shading (FXAA unless samples are given)"),
    ('eevee', "EEVEE", "Real-time engine (16 samples by default)"),
    ('cycles', "Cycles", "Path tracer on the CPU (16 samples by default)"),
]


def chains_property(**extra):
    return bpy.props.IntProperty(name="Chains", default=DEFAULT_CHAINS, min=1, max=16,
                                 description="Parallel tempering chains (one process each)",
                                 **extra)


def time_limit_property(**extra):
    return bpy.props.FloatProperty(name="Time limit", default=DEFAULT_TIME_LIMIT, min=0.5,
                                   max=600.0, unit='TIME_ABSOLUTE', subtype='TIME_ABSOLUTE',
                                   description="Seconds the sampler may run", **extra)


def seed_property(**extra):
    return bpy.props.IntProperty(name="Seed", default=DEFAULT_SEED, min=0,
                                 description="Random seed of the sampler", **extra)


class MOTIONGRAMMAR_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_MODULE

    chains: chains_property()
    time_limit: time_limit_property()
    seed: seed_property()
    batch_engine: bpy.props.EnumProperty(
        name="Engine", items=ENGINE_ITEMS, default=DEFAULT_ENGINE,
        description="Render engine of batch_render.py when --engine is not given")
    batch_resolution: bpy.props.IntVectorProperty(
        name="Resolution", size=2, default=DEFAULT_RESOLUTION, min=16, max=8192,
        description="Width and height of batch_render.py when --resolution is not given")
    batch_samples: bpy.props.IntProperty(
        name="Samples", default=DEFAULT_SAMPLES, min=0, max=4096,
        description="Render samples of batch_render.py when --samples is not given "
                    "(0: the engine's default)")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        col = layout.column(heading="Synthesis", align=True)
        col.label(text="Synthesis defaults (a scene can override them in its Synthesis panel)")
        col.prop(self, "chains")
        col.prop(self, "time_limit")
        col.prop(self, "seed")
        col = layout.column(align=True)
        col.label(text="batch_render.py defaults (its command-line flags win)")
        col.prop(self, "batch_engine")
        col.prop(self, "batch_resolution")
        col.prop(self, "batch_samples")


classes = (MOTIONGRAMMAR_AP_preferences,)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)


# ----------------------------------------------------------------------------- look-ups
def addon_preferences(context=None):
    """This add-on's preferences, or None when it is not enabled under this module name."""
    prefs = (context or bpy.context).preferences
    addon = prefs.addons.get(ADDON_MODULE) if prefs is not None else None
    return getattr(addon, "preferences", None) if addon is not None else None


def find_addon_preferences(preferences=None):
    """The preferences of whichever enabled add-on is this extension (any repository:
    ``bl_ext.user_default.motion_grammar``, ``bl_ext.<dev>.motion_grammar``, or a legacy
    ``motion_grammar`` add-on), or None. For code that imported the add-on under another
    name (``batch_render.py``)."""
    preferences = preferences if preferences is not None else bpy.context.preferences
    for addon in preferences.addons:
        module = addon.module
        if module == EXTENSION_ID or module.endswith("." + EXTENSION_ID):
            prefs = getattr(addon, "preferences", None)
            if prefs is not None and hasattr(prefs, "chains"):
                return prefs
    return None


@dataclass(frozen=True)
class SynthesisSettings:
    """The sampler settings a run gets, and where they came from."""

    chains: int
    time_limit: float
    seed: int
    source: str          # "preferences" | "scene" | "built-in"

    def describe(self) -> str:
        return (f"{self.chains} chain{'s' if self.chains != 1 else ''}, "
                f"{self.time_limit:g} s, seed {self.seed} ({self.source})")


def synthesis_settings(scene_props: Any = None, prefs: Any = None) -> SynthesisSettings:
    """Chains, time limit and seed for a run: the scene's own values when it overrides the
    preferences (``scene_props.use_preferences`` off), else the preferences, else the
    built-in defaults (no preferences: the add-on is not enabled)."""
    if scene_props is not None and not getattr(scene_props, "use_preferences", True):
        return SynthesisSettings(int(scene_props.chains), float(scene_props.time_limit),
                                 int(scene_props.seed), "scene")
    if prefs is not None:
        return SynthesisSettings(int(prefs.chains), float(prefs.time_limit), int(prefs.seed),
                                 "preferences")
    return SynthesisSettings(DEFAULT_CHAINS, DEFAULT_TIME_LIMIT, DEFAULT_SEED, "built-in")


@dataclass(frozen=True)
class BatchRenderDefaults:
    engine: str
    resolution: tuple[int, int]
    samples: int | None          # None: the engine's default


def batch_render_defaults(prefs: Any = None) -> BatchRenderDefaults:
    """Engine, resolution and samples for batch renders from the preferences (or built-in)."""
    if prefs is None:
        return BatchRenderDefaults(DEFAULT_ENGINE, DEFAULT_RESOLUTION, None)
    samples = int(prefs.batch_samples)
    resolution = tuple(int(v) for v in prefs.batch_resolution)
    return BatchRenderDefaults(str(prefs.batch_engine), resolution,
                               samples if samples > 0 else None)
