"""The "New court": FIBA line geometry, basket, cameras, and renders of a drawn play."""

from __future__ import annotations

import math
import os
from pathlib import Path

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO.parent / "shared" / "specs" / "examples" / "screen_and_shoot.json"


@pytest.fixture()
def court(mg):
    module = mg("blender_io.court")
    module.build_court(bpy.context.scene)
    bpy.context.view_layer.update()
    return module


def _verts(obj) -> np.ndarray:
    """World-space vertex positions of a mesh object."""
    co = np.zeros(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def test_court_collection_holds_every_part(court):
    coll = bpy.data.collections[court.COLLECTION_NAME]
    parts = {o[court.PART_PROP] for o in coll.objects}
    for part in ("floor", "three_point_line", "key", "free_throw_circle", "restricted_area",
                 "halfcourt_line", "baseline", "sidelines", "backboard", "rim", "pole",
                 "top_camera", "broadcast_camera"):
        assert part in parts, part
    assert coll.name in bpy.context.scene.collection.children
    count = len(coll.objects)
    court.build_court(bpy.context.scene)            # rebuilding replaces, never duplicates
    assert len(bpy.data.collections[court.COLLECTION_NAME].objects) == count
    assert len([o for o in bpy.data.objects if o.name.startswith("Rim")]) == 2   # rim + bracket


def test_rim_is_a_torus_at_3_05(court, engine):
    rim = court.court_object("rim")
    v = _verts(rim)
    centre = v.mean(axis=0)
    assert centre[2] == pytest.approx(3.05, abs=1e-6)
    assert centre[:2] == pytest.approx((0.0, 0.0), abs=1e-6)
    r = np.linalg.norm(v[:, :2], axis=1)
    assert r.min() == pytest.approx(0.225, abs=1e-3)          # 45 cm inner diameter
    assert np.ptp(v[:, 2]) < 0.03                             # a ring, not a disc
    board = _verts(court.court_object("backboard"))
    assert board[:, 1].max() == pytest.approx(engine.tactics.court.BACKBOARD_Y, abs=1e-6)
    rim_back = v[:, 1].min() + 2 * 0.009                      # inner edge nearest the board
    assert rim_back - board[:, 1].max() == pytest.approx(0.15, abs=2e-3)   # FIBA 15 cm gap
    assert board[:, 2].min() == pytest.approx(2.90, abs=1e-6)


def test_three_point_line_radius_and_straight_parts(court):
    v = _verts(court.court_object("three_point_line"))
    assert np.all(v[:, 2] > 0.0)                              # above the floor
    r = np.linalg.norm(v[:, :2], axis=1)
    arc = v[:, 1] > 1.45
    assert r[arc].max() == pytest.approx(6.75, abs=2e-3)      # outer edge of the line
    assert r[arc].min() == pytest.approx(6.70, abs=2e-3)      # 5 cm wide
    straight = v[:, 1] < 1.38
    assert np.abs(v[straight, 0]).max() == pytest.approx(6.60, abs=1e-3)
    assert np.abs(v[straight, 0]).min() == pytest.approx(6.55, abs=1e-3)
    # the straight parts run from the baseline up to where they meet the arc (~2.99 m)
    assert v[:, 1].min() == pytest.approx(-1.575, abs=1e-3)
    corner = math.sqrt(6.75 ** 2 - 6.6 ** 2)
    on_side = np.abs(np.abs(v[:, 0]) - 6.6) < 1e-3
    assert v[on_side, 1].max() == pytest.approx(corner, abs=0.03)


def test_key_free_throw_restricted_and_boundary(court):
    key = _verts(court.court_object("key"))
    assert np.abs(key[:, 0]).max() == pytest.approx(2.45, abs=1e-3)
    assert key[:, 1].max() == pytest.approx(4.225, abs=1e-3)
    ft = _verts(court.court_object("free_throw_circle"))
    assert np.linalg.norm(ft[:, :2] - [0.0, 4.2], axis=1).max() == pytest.approx(1.8, abs=0.03)
    ra = _verts(court.court_object("restricted_area"))
    arc = ra[:, 1] > 0.01
    assert np.linalg.norm(ra[arc, :2], axis=1).min() == pytest.approx(1.25, abs=2e-3)
    half = _verts(court.court_object("halfcourt_line"))
    assert half[:, 1].min() == pytest.approx(12.40, abs=1e-3)
    assert half[:, 1].max() == pytest.approx(12.45, abs=1e-3)
    side = _verts(court.court_object("sidelines"))
    assert np.abs(side[:, 0]).min() == pytest.approx(7.5, abs=1e-3)
    base = _verts(court.court_object("baseline"))
    assert base[:, 1].max() == pytest.approx(-1.575, abs=1e-3)


def test_cameras_frame_the_court(court):
    scene = bpy.context.scene
    top = bpy.data.objects[court.TOP_CAMERA_NAME]
    assert top.data.type == 'ORTHO'
    down = top.matrix_world.to_3x3() @ Vector((0, 0, -1))
    assert down.z == pytest.approx(-1.0, abs=1e-6)
    corners = [(-7.5, -1.575), (7.5, -1.575), (7.5, 12.425), (-7.5, 12.425)]
    for x, y in corners:
        uv = world_to_camera_view(scene, top, Vector((x, y, 0.0)))
        assert 0.0 <= uv.x <= 1.0 and 0.0 <= uv.y <= 1.0, (x, y, uv)
    rim_uv = world_to_camera_view(scene, top, Vector((0, 0, 0)))
    assert rim_uv.y > 0.8                       # basket at the top of the board
    bc = bpy.data.objects[court.BROADCAST_CAMERA_NAME]
    assert bc.data.type == 'PERSP'
    for p in ((0, 0, 3.05), (0, 4.225, 0), (-6.6, -1.575, 0), (6.6, -1.575, 0)):
        uv = world_to_camera_view(scene, bc, Vector(p))
        assert 0.0 < uv.x < 1.0 and 0.0 < uv.y < 1.0 and uv.z > 0, (p, uv)


def _render(scene, camera, path: Path) -> np.ndarray:
    scene.camera = camera
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(path))
    px = np.array(img.pixels[:]).reshape(img.size[1], img.size[0], 4)
    bpy.data.images.remove(img)
    return px


def test_render_court_with_a_drawn_play(court, mg, tmp_path):
    """Workbench renders from both cameras show the court and the red/blue circles."""
    scene = bpy.context.scene
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.resolution_x, scene.render.resolution_y = 480, 270
    scene.display.shading.color_type = 'MATERIAL'
    scene.view_settings.view_transform = 'Standard'
    court.build_court(scene)                            # ortho scale follows the resolution
    out = Path(os.environ.get("MG_RENDER_OUT", tmp_path))
    tag = f"{bpy.app.version[0]}{bpy.app.version[1]}"

    def red_blue(px):
        r, g, b = px[..., 0], px[..., 1], px[..., 2]
        red = (r - g > 0.3) & (r - b > 0.3)             # floor and paint are far less red
        blue = (b - r > 0.25) & (b - g > 0.15) & (b > 0.5)
        return red, blue

    empty = _render(scene, bpy.data.objects[court.TOP_CAMERA_NAME], out / f"court_empty_{tag}.png")
    red, blue = red_blue(empty)
    assert red.sum() == 0 and blue.sum() == 0            # the detector sees no players yet
    assert bpy.ops.motion_grammar.tactics_import(filepath=str(EXAMPLE)) == {'FINISHED'}
    for cam in (court.TOP_CAMERA_NAME, court.BROADCAST_CAMERA_NAME):
        px = _render(scene, bpy.data.objects[cam], out / f"court_{cam.split()[0].lower()}_{tag}.png")
        rgb = px[..., :3]
        assert rgb.std() > 0.05, cam                    # not a blank frame
        red, blue = red_blue(rgb)
        assert red.sum() > 15, f"{cam}: no offense circles visible"
        assert blue.sum() > 3, f"{cam}: no defense circle visible"
