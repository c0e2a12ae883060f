"""core.render.camera against Blender's own projection
(bpy_extras.object_utils.world_to_camera_view)."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

from core.render.camera import normalized_view  # noqa: E402
from core.scene import Camera  # noqa: E402

pytestmark = pytest.mark.bpy

CASES = [
    dict(type="PERSP", lens=50, sensor_fit="AUTO", res=(64, 48, 100), aspect=(1, 1)),
    dict(type="PERSP", lens=35, sensor_fit="AUTO", res=(40, 90, 100), aspect=(1, 1)),
    dict(type="PERSP", lens=24, sensor_fit="VERTICAL", res=(80, 50, 50), aspect=(2, 1)),
    dict(
        type="PERSP",
        lens=85,
        sensor_fit="HORIZONTAL",
        res=(30, 60, 100),
        aspect=(1, 3),
        shift=(0.3, -0.2),
    ),
    dict(
        type="ORTHO",
        ortho_scale=7.5,
        sensor_fit="AUTO",
        res=(64, 48, 100),
        aspect=(1, 1),
        shift=(-0.1, 0.25),
    ),
    dict(type="ORTHO", ortho_scale=3.0, sensor_fit="VERTICAL", res=(50, 70, 200), aspect=(1, 2)),
]


def camera_from_bpy(obj, scene) -> Camera:
    c, r = obj.data, scene.render
    return Camera(
        matrix_world=np.array(obj.matrix_world),
        type=c.type,
        lens=c.lens,
        sensor_width=c.sensor_width,
        sensor_height=c.sensor_height,
        sensor_fit=c.sensor_fit,
        ortho_scale=c.ortho_scale,
        shift_x=c.shift_x,
        shift_y=c.shift_y,
        clip_start=c.clip_start,
        clip_end=c.clip_end,
        resolution_x=r.resolution_x,
        resolution_y=r.resolution_y,
        resolution_percentage=r.resolution_percentage,
        pixel_aspect_x=r.pixel_aspect_x,
        pixel_aspect_y=r.pixel_aspect_y,
    )


@pytest.mark.parametrize("case", CASES)
def test_projection_matches_world_to_camera_view(case):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    data = bpy.data.cameras.new("cam")
    data.type = case["type"]
    data.lens = case.get("lens", 50)
    data.ortho_scale = case.get("ortho_scale", 6)
    data.sensor_fit = case["sensor_fit"]
    data.sensor_width, data.sensor_height = 36, 20
    data.shift_x, data.shift_y = case.get("shift", (0, 0))
    obj = bpy.data.objects.new("cam", data)
    scene.collection.objects.link(obj)
    obj.location = (1.0, -7.0, 2.5)
    obj.rotation_euler = (math.radians(70), math.radians(5), math.radians(20))
    obj.scale = (1.0, 2.0, 0.5)  # Blender ignores camera scale
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = case[
        "res"
    ]
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = case["aspect"]
    bpy.context.view_layer.update()
    rng = np.random.default_rng(1)
    z = rng.uniform(0.5, 10, 200)
    spread = 0.8 * data.ortho_scale if data.type == "ORTHO" else 0.8 * z
    local = np.stack([rng.uniform(-1, 1, 200) * spread, rng.uniform(-1, 1, 200) * spread, -z], 1)
    rotation = np.array(obj.matrix_world.to_3x3().normalized())
    points = local @ rotation.T + np.array(obj.matrix_world.translation)
    ours = normalized_view(camera_from_bpy(obj, scene), points)
    theirs = np.array([tuple(world_to_camera_view(scene, obj, Vector(p))) for p in points])
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=2e-5)
    inside = np.all((ours[:, :2] > 0) & (ours[:, :2] < 1), axis=1)
    assert 0.1 < inside.mean() < 0.95  # points inside and outside the frame
