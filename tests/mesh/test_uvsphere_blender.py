"""core.compare.uvsphere makes exactly the mesh Blender's UV sphere primitive makes (real bpy)."""

import numpy as np
import pytest

from core.compare.uvsphere import (
    unit_uv_sphere,
    uv_sphere_counts,
    uv_sphere_vertex_normals,
    uv_spheres,
)

pytestmark = pytest.mark.bpy

bpy = pytest.importorskip("bpy")


def blender_uv_sphere(segments, rings, radius):
    """Vertices (V, 3), polygons (list of tuples) and loop triangles (T, 3) of Blender's sphere."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius)
    mesh = bpy.context.active_object.data
    vertices = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", vertices)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    polygons = [tuple(p.vertices) for p in mesh.polygons]
    return vertices.reshape(-1, 3).astype(np.float64), polygons, tris.reshape(-1, 3)


def canonical(triangles):
    """Each triangle rotated so its smallest index comes first (keeps the winding), as a set."""
    t = np.asarray(triangles)
    shift = np.argmin(t, axis=1)
    rolled = np.stack([t[np.arange(len(t)), (shift + i) % 3] for i in range(3)], axis=1)
    return set(map(tuple, rolled.tolist()))


@pytest.mark.parametrize(
    ("segments", "rings", "radius"), [(3, 3, 1.0), (8, 4, 2.5), (7, 5, 0.3), (32, 16, 1.0)]
)
def test_vertices_and_triangles_match_blender(segments, rings, radius):
    bl_v, bl_polys, bl_tris = blender_uv_sphere(segments, rings, radius)
    ours_v, ours_t, _ = uv_spheres(np.zeros((1, 3)), np.array([radius]), segments, rings)
    n_v, n_t = uv_sphere_counts(segments, rings)
    assert len(bl_v) == len(ours_v) == n_v
    assert len(bl_tris) == len(ours_t) == n_t
    assert len(bl_polys) == segments * rings

    # Match every Blender vertex to our nearest one: a bijection, within float32 rounding.
    dist = np.linalg.norm(bl_v[:, None, :] - ours_v[None, :, :], axis=-1)
    ours_of_blender = np.argmin(dist, axis=1)
    assert np.unique(ours_of_blender).size == n_v
    assert dist[np.arange(n_v), ours_of_blender].max() < 2e-6 * radius  # float32 spin rounding

    # Same triangles with the same winding and the same quad diagonals.
    assert canonical(ours_of_blender[bl_tris]) == canonical(ours_t)


def test_winding_is_outward_like_blender():
    v, t = unit_uv_sphere(12, 6)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), (a + b + c) / 3)
    assert (outward > 0).all()


@pytest.mark.parametrize(("segments", "rings"), [(8, 4), (7, 5), (32, 16)])
def test_smooth_vertex_normals_match_blender(segments, rings):
    bl_v, _, bl_tris = blender_uv_sphere(segments, rings, 1.0)
    bpy.ops.object.shade_smooth()
    mesh = bpy.context.active_object.data
    mesh.calc_loop_triangles()
    split = np.empty(len(mesh.loop_triangles) * 9, dtype=np.float32)
    mesh.loop_triangles.foreach_get("split_normals", split)
    split = split.reshape(-1, 3, 3).astype(np.float64)
    ours_v, _, _ = uv_spheres(np.zeros((1, 3)), np.ones(1), segments, rings)
    dist = np.linalg.norm(bl_v[:, None, :] - ours_v[None, :, :], axis=-1)
    ours_of_blender = np.argmin(dist, axis=1)
    normals = uv_sphere_vertex_normals(segments, rings)
    np.testing.assert_allclose(normals[ours_of_blender[bl_tris]], split, atol=1e-5)  # float32
    radial = uv_sphere_vertex_normals(segments, rings, blender=False)
    off = np.degrees(
        np.arccos(np.clip(np.einsum("tkj,tkj->tk", radial[ours_of_blender[bl_tris]], split), -1, 1))
    )
    assert off.max() > 0.1  # Blender's smooth normals are not the radial ones
