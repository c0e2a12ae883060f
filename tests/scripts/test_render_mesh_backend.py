"""render.py --backend mesh traces the objects' own triangles (the add-on's Mesh backend), not
UV spheres regenerated from the fitted centre / radius; --tessellation SxR is the override."""

from __future__ import annotations

import numpy as np
import pytest
from exr import read_exr
from script_helpers import add_front_camera

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

bpy = pytest.importorskip("bpy")
pytest.importorskip("embreex")


SIZE = 33
HALF = 18.0 / 50.0  # image-plane half-size at distance 1 (36 mm sensor, 50 mm lens)


def save_ico_blend(path):
    """An ico sphere (2 subdivisions, radius 1) at the origin seen from (0, -10, 0) along +Y.
    Returns its world triangles (T, 3, 3)."""
    import bmesh

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("Ico")
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=2, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()
    scene.collection.objects.link(bpy.data.objects.new("Ico", mesh))
    mesh.calc_loop_triangles()
    co = np.array([v.co[:] for v in mesh.vertices])
    tris = co[np.array([t.vertices[:] for t in mesh.loop_triangles])]
    add_front_camera(scene)
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return tris


def triangle_depth(tris: np.ndarray) -> np.ndarray:
    """(H, W) depth along the camera axis of the pixel-centre rays' nearest triangle hit
    (Moller-Trumbore over all triangles, computed here); inf where they miss."""
    px = 2 * HALF / SIZE
    u = -HALF + (np.arange(SIZE) + 0.5) * px
    v = HALF - (np.arange(SIZE) + 0.5) * px
    uu, vv = np.meshgrid(u, v)
    d = np.stack([uu, np.ones_like(uu), vv], -1).reshape(-1, 1, 3)  # forward component 1
    o = np.array([0.0, -10.0, 0.0])
    a, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ntk,tk->nt", p, e1)
    s = o - a
    with np.errstate(divide="ignore", invalid="ignore"):
        b1 = np.einsum("ntk,tk->nt", p, s) / det
        q = np.cross(s, e1)
        b2 = np.einsum("ntk,ntk->nt", np.broadcast_to(d, p.shape), q[None]) / det
        t = np.einsum("tk,tk->t", q, e2)[None] / det
        hit = (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > 0)
    return np.where(hit, t, np.inf).min(axis=1).reshape(SIZE, SIZE)


def test_mesh_backend_traces_the_ico_spheres_own_triangles(script, tmp_path):
    blend = tmp_path / "ico.blend"
    tris = save_ico_blend(blend)
    out = tmp_path / "mesh.exr"
    result = script("render.py", blend, "-o", out, "--passes", "depth", "--backend", "mesh")
    assert result.returncode == 0, result.stderr
    depth = read_exr(out)["ViewLayer.Depth.Z"]
    expected = triangle_depth(tris)
    hit = np.isfinite(expected)
    assert hit.sum() > 50
    np.testing.assert_array_equal(depth < 1e9, hit)
    np.testing.assert_allclose(depth[hit], expected[hit], rtol=1e-5)
    # The override really is a UV sphere: 8 x 4 differs from the ico sphere's triangles.
    out8 = tmp_path / "uv8.exr"
    result = script(
        "render.py", blend, "-o", out8, "--passes", "depth", "--backend", "mesh",
        "--tessellation", "8x4",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    uv8 = read_exr(out8)["ViewLayer.Depth.Z"]
    assert np.abs(uv8[hit & (uv8 < 1e9)] - expected[hit & (uv8 < 1e9)]).max() > 1e-2
