"""blender_io.compat gives working 4.5/5.0 answers (GP v3 collection, video output, EEVEE id)."""

from __future__ import annotations

from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parents[2]


def test_grease_pencil_collection_makes_v3_objects(mg):
    compat = mg("blender_io.compat")
    gp = compat.grease_pencils().new("Board")
    obj = bpy.data.objects.new("Board", gp)
    bpy.context.scene.collection.objects.link(obj)
    assert obj.type == 'GREASEPENCIL'
    drawing = gp.layers.new("Ink").frames.new(1).drawing
    drawing.add_strokes([3])
    assert len(drawing.strokes) == 1


def test_output_switches(mg):
    compat = mg("blender_io.compat")
    settings = bpy.context.scene.render.image_settings
    compat.set_video_output(settings)
    assert settings.file_format == 'FFMPEG'
    compat.set_image_output(settings)
    assert settings.file_format == 'PNG'
    engine = compat.eevee_engine_id()
    bpy.context.scene.render.engine = engine
    assert bpy.context.scene.render.engine == engine


def test_action_fcurves_reads_layered_actions(mg):
    compat = mg("blender_io.compat")
    action = bpy.data.actions.new("A")
    slot = action.slots.new(id_type='OBJECT', name="Rig")
    bag = compat.action_channelbag(action, slot)
    bag.fcurves.new('pose.bones["Hips"].location', index=2)
    assert [fc.array_index for fc in compat.action_fcurves(action)] == [2]
    assert compat.action_fcurves(bpy.data.actions.new("Empty")) == []


def test_board_labels_are_dark_in_every_engine(mg):
    """The id labels drawn on the board use the one 4.5/5.0 material helper: near black in
    Workbench (diffuse colour) and in EEVEE/Cycles (Principled base colour) alike."""
    gpb = mg("blender_io.grease_pencil")
    mg("blender_io.court").build_court(bpy.context.scene)
    diagram = mg("motion_grammar_addon.tactics").load_diagram(
        REPO / "motion_grammar_addon" / "data" / "plays" / "give_and_go.json")
    gpb.draw_diagram(diagram, bpy.context.scene)
    labels = [o for o in bpy.data.objects if o.type == 'FONT']
    assert len(labels) == len(diagram.players)
    mat = labels[0].data.materials[0]
    assert mat.name == gpb.LABEL_MATERIAL and max(mat.diffuse_color[:3]) < 0.05
    bsdf = next(n for n in mat.node_tree.nodes if n.type == 'BSDF_PRINCIPLED')
    assert max(bsdf.inputs["Base Color"].default_value[:3]) < 0.05
