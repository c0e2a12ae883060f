"""UV sphere arrays and the theory bounds of DESIGN.md, checked on the generated geometry."""

import numpy as np
import pytest

from core.compare.uvsphere import (
    depth_error_bound,
    inscribed_ratio,
    normal_angle_bound,
    radial_gap_bound,
    unit_uv_sphere,
    uv_sphere_counts,
    uv_sphere_vertex_normals,
    uv_spheres,
)

SIZES = [(3, 3), (8, 4), (12, 7), (32, 16)]


def test_counts_and_blender_limits():
    assert uv_sphere_counts(32, 16) == (32 * 15 + 2, 2 * 32 * 15)
    v, t = unit_uv_sphere(32, 16)
    assert v.shape == (482, 3) and t.shape == (960, 3) and t.dtype == np.int64
    for bad in [(2, 4), (8, 2), (8.0, 4), (True, 4)]:
        with pytest.raises(ValueError, match="segments|rings"):
            unit_uv_sphere(*bad)


@pytest.mark.parametrize(("segments", "rings"), SIZES)
def test_mesh_is_closed_and_on_the_sphere(segments, rings):
    v, t = unit_uv_sphere(segments, rings)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    # Closed, consistently oriented 2-manifold: every directed edge appears once, reversed once.
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    directed = set(map(tuple, edges.tolist()))
    assert len(directed) == len(edges)
    assert all((b, a) in directed for a, b in directed)
    # Euler characteristic of a sphere.
    assert len(v) - len(directed) // 2 + len(t) == 2


def test_stacked_spheres_and_validation():
    centers = np.array([[0.0, 0, 0], [5, -1, 2]])
    radii = np.array([1.0, 0.25])
    v, t, s = uv_spheres(centers, radii, 8, 4, dtype=np.float32)
    nv, nt = uv_sphere_counts(8, 4)
    assert v.dtype == np.float32 and v.shape == (2 * nv, 3) and t.shape == (2 * nt, 3)
    assert (s[:nt] == 0).all() and (s[nt:] == 1).all()
    assert (t[nt:] >= nv).all() and (t[:nt] < nv).all()
    dist = np.linalg.norm(v[t[nt:]].astype(float) - centers[1], axis=-1)
    np.testing.assert_allclose(dist, 0.25, rtol=1e-6)
    normals = uv_sphere_vertex_normals(8, 4, count=2, blender=False)
    np.testing.assert_allclose(normals[nv:] * 0.25 + centers[1], v[nv:], atol=1e-6)
    with pytest.raises(ValueError, match="sphere 1"):
        uv_spheres(centers, np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="radii"):
        uv_spheres(centers, np.ones(3))


def test_bound_values_quoted_in_the_design():
    assert radial_gap_bound(32, 16) == pytest.approx(0.0096, abs=5e-5)
    assert radial_gap_bound(64, 32) == pytest.approx(0.0024, abs=5e-5)
    assert np.degrees(normal_angle_bound(32, 16)) == pytest.approx(7.9, abs=0.05)


@pytest.mark.parametrize(("segments", "rings"), SIZES)
def test_every_face_plane_is_at_least_h_min_from_the_centre(segments, rings):
    v, t = unit_uv_sphere(segments, rings)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    plane_distance = np.einsum("ij,ij->i", n, a)
    assert (plane_distance > 0).all()  # outward winding
    h = inscribed_ratio(segments, rings)
    assert plane_distance.min() >= h * (1 - 1e-12)
    # The bound is a real bound, not a vague one: within the spacing of the rings of the truth.
    assert plane_distance.min() - h < 1.0 - np.cos(np.pi / rings)


@pytest.mark.parametrize(("segments", "rings"), SIZES)
def test_face_normals_stay_within_the_angle_bound(segments, rings):
    v, t = unit_uv_sphere(segments, rings)
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(3), size=len(t))
    p = np.einsum("ik,ikj->ij", w, v[t])
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", n, p / np.linalg.norm(p, axis=1, keepdims=True))
    assert np.arccos(np.clip(cos, -1, 1)).max() <= normal_angle_bound(segments, rings) + 1e-12


def test_depth_error_bound_is_the_gap_between_the_two_balls():
    r, h = 2.0, 2.0 * inscribed_ratio(8, 4)
    b = np.linspace(0, h * 0.999, 50)
    expected = np.sqrt(r * r - b * b) - np.sqrt(h * h - b * b)
    np.testing.assert_allclose(depth_error_bound(b, r, 8, 4), expected, rtol=1e-9)
    beyond = depth_error_bound(np.array([h * 1.0001, 2.0, 2.5]), r, 8, 4)
    assert beyond[0] == pytest.approx(2 * np.sqrt(r * r - (h * 1.0001) ** 2))
    assert beyond[1] == 0.0 and np.isnan(beyond[2])
