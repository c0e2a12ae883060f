"""The mesh backend shades the mesh as Cycles does: flat faces flat, smooth ones interpolated.

Cycles renders each pixel's world-space shading normal (Geometry > Normal as emission, one sample
at the pixel centre, linear EXR); the mesh backend traces the same triangles, with Blender's
corner normals (loop_triangles.split_normals) for the smooth object.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytest.importorskip("embreex")

from core.backends.mesh import MeshBackend, instance_mesh  # noqa: E402
from core.compare.uvsphere import normal_angle_bound  # noqa: E402
from core.render.camera import ray_grid  # noqa: E402
from core.scene import Camera  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.embreex, pytest.mark.cycles]

W, H = 64, 48


def normal_material():
    mat = bpy.data.materials.new("normal")
    if mat.node_tree is None:  # Blender < 5 makes node trees on request only
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    geo = nodes.new("ShaderNodeNewGeometry")
    mad = nodes.new("ShaderNodeVectorMath")
    mad.operation = "MULTIPLY_ADD"
    mad.inputs[1].default_value = (0.5, 0.5, 0.5)
    mad.inputs[2].default_value = (0.5, 0.5, 0.5)
    emit = nodes.new("ShaderNodeEmission")
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(geo.outputs["Normal"], mad.inputs[0])
    links.new(mad.outputs["Vector"], emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def extract(obj):
    """World vertices, loop triangles and world corner normals of a mesh object (in bulk)."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    tri = np.empty(len(mesh.loop_triangles) * 3, np.int64)
    mesh.loop_triangles.foreach_get("vertices", tri)
    split = np.empty(len(mesh.loop_triangles) * 9, np.float32)
    mesh.loop_triangles.foreach_get("split_normals", split)
    v, t, _, n = instance_mesh(
        co.reshape(-1, 3), tri.reshape(-1, 3), np.array(obj.matrix_world), split.reshape(-1, 3, 3)
    )
    return v, t, n


def test_flat_and_smooth_normals_match_cycles(tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    mat = normal_material()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=10, ring_count=6, location=(-1.1, 0, 0))
    flat = bpy.context.active_object
    bpy.ops.object.shade_flat()
    flat.scale = (-1.0, 0.9, 1.1)  # mirrored: Blender still shows outward normals
    flat.rotation_euler = (0.2, 0.0, 0.4)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=10, ring_count=6, location=(1.1, 0, 0))
    smooth = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    smooth.rotation_euler = (0.3, 0.5, 0.1)
    smooth.scale = (1.0, 0.8, 1.2)
    for obj in (flat, smooth):
        obj.data.materials.append(mat)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.0, -7.0, 1.0)
    cam.rotation_euler = (math.radians(82), 0, 0)
    scene.world = bpy.data.worlds.new("black")
    scene.world.color = (0, 0, 0)
    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.film_transparent = True
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_mode = "RGBA"
    r.image_settings.color_depth = "32"
    r.filepath = str(tmp_path / "normals.exr")
    bpy.context.view_layer.update()
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(tmp_path / "normals.exr"))
    px = np.empty(W * H * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(H, W, 4)[::-1]  # Blender's rows start at the bottom
    cycles_normal = px[..., :3] * 2 - 1
    covered = px[..., 3] > 0.5

    vf, tf, _ = extract(flat)  # flat: the backend's own face normals, from the winding
    vs, ts, ns = extract(smooth)
    backend = MeshBackend(
        np.concatenate([vf, vs]),
        np.concatenate([tf, ts + len(vf)]),
        objects=np.repeat([0, 1], [len(tf), len(ts)]),
        corner_normals=np.concatenate([_face_corners(vf, tf), ns]),
    )
    assert (np.einsum("tj,tj->t", _face_corners(vf, tf)[:, 0], vf[tf[:, 0]] - vf.mean(0)) > 0).all()
    c = cam.data
    camera = Camera(matrix_world=np.array(cam.matrix_world), lens=c.lens, resolution_x=W,
                    resolution_y=H, clip_start=c.clip_start, clip_end=c.clip_end)  # fmt: skip
    hits = backend.nearest_grid(ray_grid(camera), camera.clip_start, camera.clip_end)
    ours = hits.normal.reshape(H, W, 3)
    obj = hits.object.reshape(H, W)
    hit = hits.hit.reshape(H, W)

    np.testing.assert_array_equal(hit, covered)
    cos = np.einsum("hwk,hwk->hw", ours, cycles_normal)
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    for k in (0, 1):
        mine = hit & (obj == k)
        assert mine.sum() > 150
        # Measured: at most 0.033 degrees (float32 in Cycles); a pixel centre within a rounding
        # error of a face edge could land on the neighbouring face (flat: a different normal).
        assert np.median(angle[mine]) < 0.01
        assert np.mean(angle[mine] < 0.1) > 0.99
    # Flat faces really are flat here, and smooth ones really are not.
    assert np.degrees(normal_angle_bound(10, 6)) > 5
    assert len(np.unique(np.round(ours[hit & (obj == 0)], 4), axis=0)) < 60
    assert len(np.unique(np.round(ours[hit & (obj == 1)], 4), axis=0)) > 300


def _face_corners(v, t):
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.repeat(n[:, None, :], 3, axis=1)
