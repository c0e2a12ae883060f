"""The mesh backend alone sees the same silhouette as Cycles renders of the same mesh (real bpy)."""

import math

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.embreex, pytest.mark.cycles]

bpy = pytest.importorskip("bpy")
pytest.importorskip("embreex")
image = pytest.importorskip("matplotlib.image")

from core.backends.mesh import MeshBackend  # noqa: E402
from core.render.camera import ray_grid  # noqa: E402
from core.scene import Camera  # noqa: E402


def world_triangles(obj):
    """(vertices (V, 3) world, loop triangles (T, 3)) of a mesh object, read in bulk."""
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    m = np.array(obj.matrix_world)
    v = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return v, tri.reshape(-1, 3)


def test_mesh_backend_silhouette_matches_cycles(tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=8, ring_count=4, radius=1.0, location=(0, 0, 0))
    coarse = bpy.context.active_object
    coarse.rotation_euler = (0.4, 0.2, 0.3)
    coarse.scale = (1.0, 1.3, 0.8)
    bpy.ops.mesh.primitive_uv_sphere_add(
        segments=24, ring_count=12, radius=0.6, location=(1.7, 0.4, 0.5)
    )
    second = bpy.context.active_object
    cam_data = bpy.data.cameras.new("cam")
    cam_data.lens = 40
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.6, -6.0, 1.2)
    cam.rotation_euler = (math.radians(82), 0, math.radians(4))
    render = scene.render
    render.engine = "CYCLES"
    render.resolution_x, render.resolution_y, render.resolution_percentage = 80, 60, 100
    render.film_transparent = True
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    scene.cycles.device = "CPU"
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "RGBA"
    render.filepath = str(tmp_path / "cycles.png")
    bpy.context.view_layer.update()
    bpy.ops.render.render(write_still=True)
    alpha = image.imread(tmp_path / "cycles.png")[..., 3]  # rows top-first
    cycles_cover = alpha > 0.5

    v1, t1 = world_triangles(coarse)
    v2, t2 = world_triangles(second)
    backend = MeshBackend.from_meshes([(v1, t1), (v2, t2)])
    c = cam.data
    camera = Camera(
        matrix_world=np.array(cam.matrix_world), lens=c.lens, sensor_width=c.sensor_width,
        sensor_height=c.sensor_height, sensor_fit=c.sensor_fit, clip_start=c.clip_start,
        clip_end=c.clip_end, resolution_x=80, resolution_y=60,
    )  # fmt: skip
    grid = ray_grid(camera)
    hits = backend.nearest_grid(grid, camera.clip_start, camera.clip_end)
    ours = hits.hit.reshape(60, 80)

    assert 400 < ours.sum() < 3000
    differ = ours != cycles_cover
    # Any disagreement is a pixel whose centre lies on the silhouette edge: one of its
    # 4-neighbours is on the other side in our own image.
    pad = np.pad(ours, 1, mode="edge")
    edge = (pad[:-2, 1:-1] != ours) | (pad[2:, 1:-1] != ours)
    edge |= (pad[1:-1, :-2] != ours) | (pad[1:-1, 2:] != ours)
    assert not (differ & ~edge).any()
    assert differ.sum() <= 0.01 * ours.sum()  # measured: 0 of 808
    # The objects come out where Cycles put them: the 8x4 sphere is object 0, the other 1.
    obj = hits.object.reshape(60, 80)
    assert (obj[ours] >= 0).all() and set(np.unique(obj[ours])) == {0, 1}
