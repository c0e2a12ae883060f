"""core.detect.spherefit: which meshes are spheres, fitted from their vertices (numpy meshes)."""

import numpy as np
import pytest
from mesh_arrays import cube, hemisphere, icosahedron, merged, octahedron, polygon_mesh, uv_sphere

from core.detect.spherefit import (
    MeshArrays,
    connected_components,
    content_key,
    detect_spheres,
    enclosing_spheres,
    fit_spheres,
)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def moved(m: MeshArrays, rotation, offset) -> MeshArrays:
    return MeshArrays(m.vertices @ rotation.T + offset, m.edges, m.loop_vertex, m.loop_edge,
                      m.loop_start, m.loop_total)  # fmt: skip


@pytest.mark.parametrize("segments,rings", [(8, 4), (12, 6), (32, 16), (7, 5)])
def test_a_rotated_uv_sphere_gives_back_its_centre_and_radius(segments, rings):
    rng = np.random.default_rng(segments)
    center, radius = rng.uniform(-5, 5, 3), rng.uniform(0.1, 3)
    mesh = moved(uv_sphere(segments, rings, radius), random_rotation(rng), center)
    fit = detect_spheres(mesh, 1e-4)
    assert fit.ok and fit.reason == ""
    np.testing.assert_allclose(fit.centers, [center], atol=1e-12 * (1 + abs(center).max()))
    np.testing.assert_allclose(fit.radii, [radius], rtol=1e-12)


def test_a_sphere_far_from_the_origin_keeps_its_precision():
    center = np.array([1e5, -2e5, 3e5])
    fit = detect_spheres(uv_sphere(32, 16, 0.01, center), 1e-4)
    assert fit.ok
    np.testing.assert_allclose(fit.centers[0], center, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.radii, [0.01], rtol=1e-6)


def test_points_on_several_spheres_fit_each_exactly():
    rng = np.random.default_rng(1)
    centers, radii = rng.uniform(-10, 10, (3, 3)), rng.uniform(0.5, 2, 3)
    labels = np.repeat(np.arange(3), 50)
    direction = rng.normal(size=(150, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    points = centers[labels] + radii[labels, None] * direction
    got_c, got_r = fit_spheres(points, labels, 3)
    np.testing.assert_allclose(got_c, centers, atol=1e-10)
    np.testing.assert_allclose(got_r, radii, rtol=1e-12)


def test_disjoint_spheres_are_separate_components_and_separate_spheres():
    mesh = merged(uv_sphere(8, 4, 1.0), uv_sphere(12, 6, 2.0, (10, 0, 0)))
    labels = connected_components(len(mesh.vertices), mesh.edges)
    np.testing.assert_array_equal(np.bincount(labels), [26, 62])
    fit = detect_spheres(mesh, 1e-4)
    assert fit.ok
    np.testing.assert_allclose(fit.centers, [[0, 0, 0], [10, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(fit.radii, [1.0, 2.0], rtol=1e-12)


def test_an_icosahedron_is_a_sphere():
    fit = detect_spheres(icosahedron(), 1e-4)
    assert fit.ok
    np.testing.assert_allclose(fit.radii, [1.0], rtol=1e-12)


@pytest.mark.parametrize(
    "mesh,reason",
    [
        (hemisphere(), "not a closed surface"),
        (cube(), "faces too coarse"),
        (octahedron(), "faces too coarse"),
        (uv_sphere(4, 3), "faces too coarse"),
    ],
    ids=["hemisphere", "cube", "octahedron", "uv4x3"],
)
def test_meshes_with_vertices_on_a_sphere_that_are_no_sphere_are_rejected(mesh, reason):
    fit = detect_spheres(mesh, 1e-4)
    assert not fit.ok and reason in fit.reason


def test_a_double_layered_sphere_is_rejected():
    one = uv_sphere(16, 8)
    fit = detect_spheres(merged(one, one), 1e-4)
    assert not fit.ok and "enclose" in fit.reason  # the solid angle sums to 8 pi


def test_an_inside_out_sphere_is_still_one():
    m = uv_sphere(16, 8)
    faces = [
        m.loop_vertex[s : s + t][::-1] for s, t in zip(m.loop_start, m.loop_total, strict=True)
    ]
    flipped = polygon_mesh(
        m.vertices, [[f for f in faces if len(f) == 3], [f for f in faces if len(f) == 4]]
    )
    assert detect_spheres(flipped, 1e-4).ok  # |solid angle| = 4 pi


def test_vertices_off_the_sphere_beyond_the_tolerance_are_rejected():
    m = uv_sphere(16, 8)
    bumped = m.vertices.copy()
    bumped[5] *= 1.01
    off = MeshArrays(bumped, m.edges, m.loop_vertex, m.loop_edge, m.loop_start, m.loop_total)
    assert not detect_spheres(off, 1e-4).ok and "off the sphere" in detect_spheres(off, 1e-4).reason
    assert detect_spheres(off, 0.05).ok


def test_too_few_vertices():
    point = MeshArrays(np.zeros((1, 3)), np.zeros((0, 2), np.int32), *(np.zeros(0, np.int32),) * 4)
    assert detect_spheres(point, 1e-4).reason == "only 1 vertices"
    assert enclosing_spheres(point).reason == "all vertices in one point"


def test_enclosing_spheres_of_a_cube_touch_its_corners():
    fit = enclosing_spheres(cube(0.5))
    assert fit.ok
    np.testing.assert_allclose(fit.centers, [[0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(fit.radii, [np.sqrt(3) / 2], rtol=1e-12)


def test_content_key_is_equal_for_copies_only():
    a, b = uv_sphere(16, 8), uv_sphere(16, 8)
    assert content_key(a) == content_key(b)
    assert content_key(a) != content_key(uv_sphere(16, 8, 1.5))
    assert content_key(a) != content_key(uv_sphere(12, 8))
