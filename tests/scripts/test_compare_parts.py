"""compare.py's building blocks: UV-sphere stand-ins of the primitives (core.compare.comparison,
checked against core's own references) and the UV tessellation read from an object's mesh (the rule
of core.detect.uvtopology; the hybrid backend is core.backends.combined.CombinedBackend, tested in
core)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import core.compare.uvsphere
from core.compare.comparison import StandIns
from core.scene import Ellipsoids, Spheres

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]


def uv_meshes(spheres, ellipsoids, segments, rings, smooth):
    return StandIns.uv_spheres(spheres, ellipsoids, segments, rings, "exact" if smooth else None)


def test_uv_meshes_of_spheres_equal_core_uv_spheres():
    rng = np.random.default_rng(0)
    centers, radii = rng.normal(size=(5, 3)), rng.uniform(0.5, 2, 5)
    meshes = uv_meshes(Spheres(centers, radii), Ellipsoids.empty(), [12] * 5, [6] * 5, False)
    v, t, sphere = core.compare.uvsphere.uv_spheres(centers, radii, 12, 6)
    np.testing.assert_array_equal(meshes.vertices, v)
    np.testing.assert_array_equal(meshes.triangles, t)
    np.testing.assert_array_equal(meshes.primitive, sphere)
    assert meshes.corner_normals is None


def test_uv_meshes_mixed_tessellations_and_ellipsoids_lie_on_their_surfaces():
    spheres = Spheres([[0, 0, 0], [5, 0, 0]], [1.0, 2.0])
    m = np.diag([1.0, 2.0, 0.5, 1.0])
    m[:3, 3] = (0, 5, 0)
    ellipsoids = Ellipsoids([m])
    meshes = uv_meshes(spheres, ellipsoids, [8, 16, 32], [4, 8, 16], True)
    counts = np.bincount(meshes.primitive)
    np.testing.assert_array_equal(counts, [2 * 8 * 3, 2 * 16 * 7, 2 * 32 * 15])
    for p, (c, r) in enumerate([((0, 0, 0), 1.0), ((5, 0, 0), 2.0)]):
        corners = meshes.vertices[meshes.triangles[meshes.primitive == p]]
        np.testing.assert_allclose(np.linalg.norm(corners - c, axis=-1), r, rtol=1e-12)
    corners = meshes.vertices[meshes.triangles[meshes.primitive == 2]]
    local = (corners - (0, 5, 0)) / (1.0, 2.0, 0.5)
    np.testing.assert_allclose(np.linalg.norm(local, axis=-1), 1.0, rtol=1e-12)
    # smooth normals: the ellipsoid's exact normals (gradient of the implicit function)
    normals = meshes.corner_normals[meshes.primitive == 2]
    gradient = local / (1.0, 2.0, 0.5)
    gradient /= np.linalg.norm(gradient, axis=-1, keepdims=True)
    np.testing.assert_allclose(normals, gradient, atol=1e-12)
    assert meshes.segments.tolist() == [8, 16] and meshes.rings.tolist() == [4, 8]


def test_smooth_blender_normals_of_spheres_are_blenders_vertex_normals():
    spheres = Spheres([[0, 0, 0], [3, 0, 0]], [1.0, 0.5])
    meshes = StandIns.uv_spheres(spheres, Ellipsoids.empty(), 12, 6, "blender")
    _, unit_t = core.compare.uvsphere.unit_uv_sphere(12, 6)
    expected = core.compare.uvsphere.uv_sphere_vertex_normals(12, 6)[unit_t]
    np.testing.assert_array_equal(meshes.corner_normals, np.tile(expected, (2, 1, 1)))


def test_tessellation_is_read_from_blender_uv_and_not_ico_spheres():
    bpy = pytest.importorskip("bpy")
    import bmesh

    from blender_scripts import project

    package = project.load_project()
    read_mesh = importlib.import_module(f"{package.__name__}.extract.mesh_source").read_mesh

    def uv_tessellation(mesh):
        return package.core.detect.uvtopology.uv_tessellation(read_mesh(mesh))

    def mesh(make):
        m = bpy.data.meshes.new("probe")
        bm = bmesh.new()
        make(bm)
        bm.to_mesh(m)
        bm.free()
        return m

    for s, r in [(3, 2), (8, 4), (32, 16), (7, 13)]:
        uv = mesh(
            lambda bm, s=s, r=r: bmesh.ops.create_uvsphere(bm, u_segments=s, v_segments=r, radius=1)
        )
        assert uv_tessellation(uv) == (s, r)
    for subdivisions in (1, 2, 3):
        ico = mesh(
            lambda bm, n=subdivisions: bmesh.ops.create_icosphere(bm, subdivisions=n, radius=1)
        )
        assert uv_tessellation(ico) is None
    assert uv_tessellation(mesh(lambda bm: bmesh.ops.create_cube(bm, size=1))) is None
