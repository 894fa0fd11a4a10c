"""Every sidebar panel's ``draw()`` runs in each state a user meets: empty scene, library
loaded, board drawn, plan applied, a job running, an error shown. Blender never draws panels
headless, so they draw onto ``ui_recording.RecordingLayout``, which checks every call against
Blender's RNA: a typo in a panel (a property, operator, icon or layout call that does not
exist) fails here instead of in a user's sidebar. What each state must show is checked too.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ui_recording import ContextOverride, RecordingLayout, draw_panel  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PLAYS = REPO / "motion_grammar_addon" / "data" / "plays"


@pytest.fixture(scope="module")
def panel_classes(addon, mg):
    """Every registered panel class of the extension, in sidebar order."""
    panels = mg("panels")
    out = []
    for name in panels.MODULES:
        module = mg(f"panels.{name}")
        out.extend(c for c in module.classes if issubclass(c, bpy.types.Panel))
    assert len(out) >= 6
    return out


# panel idname -> the states it was drawn in (filled by draw_all, read by the last test)
DRAWN_IN: dict[str, set[str]] = {}
STATES = ("empty scene", "library loaded", "board drawn", "error shown", "plan applied",
          "job running", "job failed")


def draw_all(panel_classes, context=None, state: str = "") -> dict[str, RecordingLayout]:
    """Draw every panel that polls True; panel idname -> what it drew."""
    context = context or bpy.context
    drawn = {}
    for cls in panel_classes:
        layout = draw_panel(cls, context)
        if layout is not None:
            drawn[cls.bl_idname] = layout
            DRAWN_IN.setdefault(cls.bl_idname, set()).add(state)
    return drawn


def _texts(drawn, idname) -> str:
    return " | ".join(drawn[idname].texts())


@pytest.fixture(scope="module")
def plan(mg, library):
    diagram = mg("motion_grammar_addon.tactics").load_diagram(PLAYS / "pass_and_shoot.json")
    return mg("motion_grammar_addon.synthesis").synthesize(
        diagram, library, "basketball", seed=0, time_limit=10.0, chains=1).plan


def test_recording_layout_catches_typos(addon):
    layout = RecordingLayout(bpy.context)
    scene = bpy.context.scene
    with pytest.raises(AttributeError):
        layout.lable(text="x")                                     # no such layout call
    with pytest.raises(TypeError):
        layout.label(txt="x")                                      # no such keyword
    with pytest.raises(AssertionError, match="no property"):
        layout.prop(scene.motion_grammar_synthesis, "sed")         # no such property
    with pytest.raises(AssertionError, match="not registered"):
        layout.operator("motion_grammar.synthesise")               # no such operator
    with pytest.raises(AttributeError):
        layout.operator("motion_grammar.append_action").termnal = "run"
    with pytest.raises(ValueError, match="icon"):
        layout.label(text="x", icon='PLAYY')
    with pytest.raises(AttributeError):
        layout.enabeld = False
    row = layout.row(align=True)
    row.label(text="fine", icon='PLAY')
    assert layout.texts() == ["fine"]


def test_empty_scene(panel_classes):
    drawn = draw_all(panel_classes, state="empty scene")
    assert {"MOTIONGRAMMAR_PT_library", "MOTIONGRAMMAR_PT_tactics", "MOTIONGRAMMAR_PT_grammar",
            "MOTIONGRAMMAR_PT_synthesis", "MOTIONGRAMMAR_PT_script",
            "MOTIONGRAMMAR_PT_embedding"} <= set(drawn)
    assert "motion_grammar.synthesize" in drawn["MOTIONGRAMMAR_PT_synthesis"].operators()
    assert "Select an armature with NLA strips" in _texts(drawn, "MOTIONGRAMMAR_PT_grammar")
    assert "motion_grammar.tactics_new_court" in drawn["MOTIONGRAMMAR_PT_tactics"].operators()


def test_library_loaded(panel_classes, mg):
    store = mg("blender_io.library_store")
    lib = mg("motion_grammar_addon.library")
    store.load_library_file(bpy.context.scene, lib.default_library_path())
    drawn = draw_all(panel_classes, state="library loaded")
    assert "MOTIONGRAMMAR_PT_library_stats" in drawn and "MOTIONGRAMMAR_PT_library_clip" in drawn
    library_calls = [c for c in drawn["MOTIONGRAMMAR_PT_library"].walk()
                     if c.method == "template_list"]
    assert library_calls, "the clip list is drawn (each clip row by the UI list's draw_item)"
    assert len(drawn["MOTIONGRAMMAR_PT_library"].children) > len(
        bpy.context.scene.motion_grammar_library.clips) // 2


def test_board_drawn_and_error_shown(panel_classes, mg):
    court, gpb = mg("blender_io.court"), mg("blender_io.grease_pencil")
    ops = mg("operators.tactics_ops")
    court.build_court(bpy.context.scene)
    diagram = mg("motion_grammar_addon.tactics").load_diagram(PLAYS / "give_and_go.json")
    gpb.draw_diagram(diagram, bpy.context.scene)
    ops.read_board(bpy.context)
    drawn = draw_all(panel_classes, state="board drawn")
    assert "starts with the ball" in _texts(drawn, "MOTIONGRAMMAR_PT_tactics")
    # an error shown: a shot by a defender, read from the board
    raw = diagram.to_json()
    raw["elements"] = [{"type": "shoot", "player": "D1"}]
    gpb.draw_diagram(mg("motion_grammar_addon.tactics").load_diagram(raw), bpy.context.scene)
    ops.read_board(bpy.context)
    drawn = draw_all(panel_classes, state="error shown")
    text = _texts(drawn, "MOTIONGRAMMAR_PT_tactics")
    assert "problem(s)" in text and "cannot shoot" in text       # the list's rows, drawn
    assert "motion_grammar.tactics_select_stroke" in drawn["MOTIONGRAMMAR_PT_tactics"].operators()


def test_plan_applied(panel_classes, mg, library, plan):
    play = mg("blender_io.play")
    result = play.build_play(plan, library)
    rig = bpy.data.objects[next(iter(result.rigs.values()))]
    scene = bpy.context.scene
    context = ContextOverride(active_object=rig, object=rig)
    drawn = draw_all(panel_classes, context, state="plan applied")
    grammar = _texts(drawn, "MOTIONGRAMMAR_PT_grammar")
    assert f"{rig.name}:" in grammar and "strip(s)" in grammar
    # after Validate and Suggest the panel lists the next actions with Append buttons
    grammar_ops = mg("operators.grammar_ops")
    gp = scene.motion_grammar_grammar
    tokens = mg("blender_io.sequence").action_string(rig)
    gp.checked_object, gp.checked_sequence = rig.name, " ".join(tokens)
    gp.message, gp.valid, gp.complete = "valid so far", True, False
    item = gp.suggestions.add()
    item.name, item.clips = "dribble", 3
    drawn = draw_all(panel_classes, context, state="plan applied")
    assert "motion_grammar.append_action" in drawn["MOTIONGRAMMAR_PT_grammar"].operators()
    assert "valid so far" in _texts(drawn, "MOTIONGRAMMAR_PT_grammar")


def test_jobs_running_and_failed(panel_classes):
    scene = bpy.context.scene
    synthesis, script = scene.motion_grammar_synthesis, scene.motion_grammar_script
    embedding = scene.motion_grammar_embedding
    synthesis.running, synthesis.iteration, synthesis.elapsed = True, 120, 1.5
    script.running, script.status = True, "sampling"
    embedding.running, embedding.stage, embedding.epoch = True, "autoencoder", 3
    drawn = draw_all(panel_classes, state="job running")
    assert "motion_grammar.synthesize_cancel" in drawn["MOTIONGRAMMAR_PT_synthesis"].operators()
    assert "Iteration 120" in _texts(drawn, "MOTIONGRAMMAR_PT_synthesis")
    assert "motion_grammar.script_cancel" in drawn["MOTIONGRAMMAR_PT_script"].operators()
    assert "motion_grammar.cancel_embedding" in \
        drawn["MOTIONGRAMMAR_PT_embedding_train"].operators()
    # ... and after they failed, the error is what the panels show
    synthesis.running, synthesis.status = False, "Failed: the sketch has no players"
    script.running, script.status = False, "Failed: no character found"
    embedding.running, embedding.status = False, "Failed: torch is not installed"
    drawn = draw_all(panel_classes, state="job failed")
    assert "Failed: the sketch has no players" in _texts(drawn, "MOTIONGRAMMAR_PT_synthesis")
    assert "Failed: no character found" in _texts(drawn, "MOTIONGRAMMAR_PT_script")


def test_every_panel_is_drawn_in_the_states(panel_classes):
    """After the states above (this file runs top to bottom): every panel drew in at least
    one of them, and every always-shown panel in every state."""
    seen = set().union(*DRAWN_IN.values()) if DRAWN_IN else set()
    assert seen == set(STATES), f"run the whole file: states drawn so far {sorted(seen)}"
    never = [cls.bl_idname for cls in panel_classes if cls.bl_idname not in DRAWN_IN]
    assert not never, f"panels no state draws: {never}"
    always = {"MOTIONGRAMMAR_PT_library", "MOTIONGRAMMAR_PT_tactics",
              "MOTIONGRAMMAR_PT_synthesis", "MOTIONGRAMMAR_PT_script",
              "MOTIONGRAMMAR_PT_embedding"}
    assert all(DRAWN_IN[name] == set(STATES) for name in always), \
        {name: sorted(set(STATES) - DRAWN_IN[name]) for name in always}
