"""Kept cube maps (core.cubemap.sphere_grids + core.intersect.from_point) and the analytic
backend's use of them: the same answers as brute force, bit for bit, for any rays from the map's
point (rays off the grids included), and the usual strategies for rays from elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from core import analytic
from core.bundle import RayGrid
from core.cubemap import CubeMap, sphere_grids
from core.intersect import from_point, intersect_spheres, occluded_spheres
from tests.core.test_intersect_strategies import (
    EYES,
    intervals,
    overlapping_spheres,
    shared_origin_rays,
)


def kept_map(eye, c, r, cells=512):
    c64, r64 = c.astype(np.float64), r.astype(np.float64)
    return CubeMap(np.asarray(eye, np.float64), c64, r64, sphere_grids(eye, c64, r64, cells))


@pytest.mark.parametrize("dtype", (np.float64, np.float32))
@pytest.mark.parametrize("eye", list(EYES), ids=list(EYES))
def test_a_kept_map_answers_like_brute_force(dtype, eye):
    rng = np.random.default_rng(11)
    c, r = overlapping_spheres(rng, 400, np.float64)
    cube = kept_map(EYES[eye], c, r)
    o, d = shared_origin_rays(rng, EYES[eye], 4000, dtype)
    for t_min, t_max in ((0.0, np.inf), intervals(rng, len(o), dtype, negative=False)):
        tb, ib = intersect_spheres(o, d, c, r, t_min, t_max, method="brute")
        t, i = from_point(cube, o, d, t_min, t_max, occlusion=False)
        assert np.array_equal(i, ib) and np.array_equal(t, tb)
        blocked = from_point(cube, o, d, t_min, t_max, occlusion=True, workers=2)
        assert np.array_equal(blocked, ib >= 0)
    assert (ib < 0).any() and (ib >= 0).any()


def test_rays_off_the_grids_miss_and_other_origins_take_the_usual_path():
    rng = np.random.default_rng(3)
    c = rng.uniform(-2, 2, (200, 3)) + [0.0, 30.0, 0.0]  # all on the +y face seen from 0
    r = rng.uniform(0.1, 0.5, 200)
    cube = kept_map([0.0, 0.0, 0.0], c, r)
    assert [g.face for g in cube.grids] == [3]
    o = np.zeros((6, 3))
    d = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0.9], [0, 1, 0], [0.01, 1, 0.02]])
    t, i = from_point(cube, o, d.astype(float), occlusion=False)
    tb, ib = intersect_spheres(o, d.astype(float), c, r, method="brute")
    assert np.array_equal(i, ib) and np.array_equal(t, tb)
    assert (i[:4] == -1).all()
    # Rays from elsewhere (and negative t_min) are answered all the same.
    o2 = rng.uniform(-1, 1, (500, 3))
    d2 = c[rng.integers(0, 200, 500)] - o2
    for t_min in (0.0, -1.0):
        t, i = from_point(cube, o2, d2, t_min, occlusion=False)
        tb, ib = intersect_spheres(o2, d2, c, r, t_min, method="brute")
        assert np.array_equal(i, ib) and np.array_equal(t, tb)
        assert np.array_equal(
            from_point(cube, o2, d2, t_min, occlusion=True),
            occluded_spheres(o2, d2, c, r, t_min, method="brute"),
        )


def test_the_backend_keeps_one_map_per_point_and_matches_brute_force(monkeypatch):
    monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", 50)
    monkeypatch.setattr(analytic, "CAMERA_MAP_SPHERES", 50)
    from core.scene import Spheres

    rng = np.random.default_rng(5)
    c, r = overlapping_spheres(rng, 300, np.float64)
    backend = analytic.AnalyticBackend(Spheres(c, r))
    assert backend.point_maps
    eye = np.array([1.0, -35.0, 2.0])
    grid = RayGrid(
        eye,
        np.zeros(3),
        np.zeros(3),
        -eye + [-8.0, 0.0, -5.0],
        np.array([0.1, 0.0, 0.0]),
        np.array([0.0, 0.0, 0.08]),
        160,
        120,
    )
    hits = backend.restricted(np.arange(10)).nearest_grid(grid, 0.5, 1e4)  # a culling hint
    o, d = grid.rays()
    tb, ib = intersect_spheres(o, d, c, r, 0.5, 1e4, method="brute")
    assert np.array_equal(hits.primitive, ib) and np.array_equal(hits.t[ib >= 0], tb[ib >= 0])
    light = np.array([20.0, -10.0, 30.0])
    ends = hits.position[ib >= 0]
    lo = np.broadcast_to(light, ends.shape)
    blocked = backend.occluded(lo, ends - light, 0.0, 1.0 - 1e-9)
    assert np.array_equal(blocked, occluded_spheres(lo, ends - light, c, r, 0.0, 1.0 - 1e-9))
    assert blocked.any() and not blocked.all()
    backend.nearest_grid(grid, 0.5, 1e4)
    assert len(backend._maps) == 2  # the eye's and the light's, built once each


@pytest.mark.parametrize("light_at", ([4.0, 8.0, 12.0], [0.0, 0.0, 0.5]), ids=("outside", "inside"))
def test_renders_are_the_same_pixels_with_and_without_kept_maps(monkeypatch, light_at):
    from core.render import render
    from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, World

    rng = np.random.default_rng(2)
    c = rng.uniform([-5, -3, -3], [5, 3, 3], (300, 3))
    r = rng.uniform(0.15, 0.6, 300)
    cam = np.eye(4)
    cam[:3, 3] = (0.0, 0.0, 16.0)
    light = np.eye(4)
    light[:3, 3] = light_at
    scene = Scene(
        Camera(cam, lens=35, resolution_x=160, resolution_y=90),
        Spheres(c, r, rng.uniform(0.2, 0.9, (300, 3))),
        lights=[PointLight(light, energy=500.0)],
        world=World((0.05, 0.05, 0.05)),
    )
    settings = RenderSettings(samples=2, shadows=True, tile_size=64)
    monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", 10**9)
    monkeypatch.setattr(analytic, "CAMERA_MAP_SPHERES", 10**9)
    plain = render(scene, settings)
    unshadowed = render(scene, RenderSettings(samples=2, shadows=False, tile_size=64))
    assert (unshadowed.combined[..., 0] > plain.combined[..., 0] + 1e-3).mean() > 0.02
    monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", 64)
    shadows_kept = render(scene, settings, workers=2)
    assert np.array_equal(plain.combined, shadows_kept.combined)
    monkeypatch.setattr(analytic, "CAMERA_MAP_SPHERES", 64)
    all_kept = render(scene, settings)
    assert np.array_equal(plain.sphere_id, all_kept.sphere_id)
    lit = plain.sphere_id >= 0
    assert 0.2 < lit.mean() < 0.95
    assert np.allclose(plain.combined, all_kept.combined, rtol=1e-6, atol=1e-7)
    assert np.allclose(plain.depth[lit], all_kept.depth[lit], rtol=1e-6)
