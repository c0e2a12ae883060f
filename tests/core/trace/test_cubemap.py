"""Kept cube maps (core.trace.cubefaces.sphere_grids + core.trace.intersect.from_point) and the
analytic backend's use of them: the same answers as brute force, bit for bit, for any rays from the
map's point (rays off the grids included), and the usual strategies for rays from elsewhere."""

from __future__ import annotations

import numpy as np
import pytest
from ray_scenes import EYES, intervals, overlapping_spheres, shared_origin_rays

from core.backends import analytic
from core.trace.cubefaces import grid_cells, ring_heads, ring_slots, sphere_grids
from core.trace.cubemap import CubeMap
from core.trace.intersect import from_point, intersect_spheres, occluded_spheres
from core.trace.raygrid import RayGrid


def kept_map(eye, c, r, cells=512):
    c64, r64 = c.astype(np.float64), r.astype(np.float64)
    return CubeMap(np.asarray(eye, np.float64), c64, r64, *sphere_grids(eye, c64, r64, cells))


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
    assert len(cube.grids) == 1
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
    monkeypatch.setenv("ANALYTIC_SPHERES_KERNELS", "off")  # the numpy camera path keeps a map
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


@pytest.mark.parametrize("kind", ("point", "spot", "area"))
def test_soft_shadows_through_a_light_ball_map_are_the_same_pixels(monkeypatch, kind):
    """Lights with a size: their shadow rays start on the light, within its ball, and go
    through the ball's kept cube map; the pixels equal those of the plain paths, with one
    sphere (nearly) touching the light and one inside its ball."""
    from core.render import render
    from core.scene import (
        AreaLight,
        Camera,
        PointLight,
        RenderSettings,
        Scene,
        Spheres,
        SpotLight,
        World,
    )

    rng = np.random.default_rng(4)
    c = rng.uniform([-5, -3, -3], [5, 3, 3], (300, 3))
    r = rng.uniform(0.15, 0.6, 300)
    light = np.eye(4)
    light[:3, 3] = (1.0, 2.0, 6.0)
    c[0], r[0] = (1.0, 2.0, 4.79), 0.2  # 0.01 below the light's ball
    c[1], r[1] = (1.3, 2.0, 6.0), 0.1  # inside the ball (and a point light's sphere)
    make = {
        "point": lambda: PointLight(light, energy=800.0, radius=1.0),
        "spot": lambda: SpotLight(light, energy=800.0, radius=0.8, spot_size=2.5),
        "area": lambda: AreaLight(light, energy=800.0, shape="RECTANGLE", size=1.5, size_y=0.7),
    }
    cam = np.eye(4)
    cam[:3, 3] = (0.0, 0.0, 16.0)
    scene = Scene(
        Camera(cam, lens=35, resolution_x=120, resolution_y=68),
        Spheres(c, r, rng.uniform(0.2, 0.9, (300, 3))),
        lights=[make[kind]()],
        world=World((0.05, 0.05, 0.05)),
    )
    settings = RenderSettings(samples=1, shadows=True, light_samples=4, tile_size=64)
    monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", 10**9)
    plain = render(scene, settings)
    unshadowed = render(scene, RenderSettings(samples=1, shadows=False, tile_size=64))
    shadowed = unshadowed.combined[..., 0] > plain.combined[..., 0] + 1e-3
    assert shadowed.mean() > 0.02
    monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", 64)
    backend = analytic.AnalyticBackend.from_scene(scene)
    kept = render(scene, settings, workers=2, backend=backend)
    assert np.array_equal(plain.combined, kept.combined)
    assert [key[3] > 0 for key in backend._maps] == [True]  # one ball map, used


def test_kept_maps_merge_ellipsoids_as_the_plain_path(monkeypatch):
    from core.scene import Ellipsoids, Spheres

    rng = np.random.default_rng(9)
    c, r = overlapping_spheres(rng, 200, np.float64)
    m = np.tile(np.eye(4), (20, 1, 1))
    m[:, :3, :3] *= rng.uniform(0.3, 1.5, (20, 1, 3))  # axis-aligned stretches
    m[:, :3, 3] = rng.uniform(-8, 8, (20, 3))
    backend = analytic.AnalyticBackend(Spheres(c, r), Ellipsoids(m))
    eye = np.array([0.5, -30.0, 1.0])
    o = np.tile(eye, (3000, 1))
    d = rng.uniform(-9, 9, (3000, 3)) - eye
    grid = RayGrid(
        eye, np.zeros(3), np.zeros(3), -eye, np.eye(3)[0] * 0.2, np.eye(3)[2] * 0.2, 90, 70
    )
    results = []
    for threshold in (10**9, 50):
        monkeypatch.setattr(analytic, "POINT_MAP_SPHERES", threshold)
        monkeypatch.setattr(analytic, "CAMERA_MAP_SPHERES", threshold)
        view = (
            analytic.AnalyticBackend(Spheres(c, r), Ellipsoids(m)) if threshold < 100 else backend
        )
        hits = view.nearest(o, d, 0.0, np.inf)
        grid_hits = view.nearest_grid(grid, 0.1, 1e3)
        results.append((hits.primitive, hits.t, grid_hits.primitive, view.occluded(o, d, 0.0, 0.9)))
    (p0, t0, g0, b0), (p1, t1, g1, b1) = results
    assert (p0 >= 200).any() and (p0 < 200).any()  # ellipsoids and spheres are both seen
    assert np.array_equal(p0, p1) and np.array_equal(t0, t1) and np.array_equal(b0, b1)
    assert (g0 != g1).mean() < 1e-3  # trace_grid's own arithmetic vs the exact roots


def test_float32_pairs_see_the_bits_brute_force_sees_far_from_small_spheres():
    """Far, tiny spheres in float32 (coordinates 2^30 apart): the same bits as brute force."""
    rng = np.random.default_rng(4)
    c = (rng.normal(size=(300, 3)) * 1e-3).astype(np.float32)
    r = rng.uniform(2e-4, 2e-3, 300).astype(np.float32)
    eye = np.array([1.0e6, 2.5e5, -3.0e5], np.float32)
    o = np.tile(eye, (5000, 1))
    d = (c[rng.integers(0, 300, 5000)] + rng.normal(size=(5000, 3)).astype(np.float32) * 1e-3) - o
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    t, i = intersect_spheres(o, d, c, r, method="point")
    assert (ib >= 0).any()
    assert np.array_equal(i, ib) and np.array_equal(t, tb)


def test_shared_origin_rays_with_whole_steps_of_invalid_rays():
    """Cache-sized steps holding no valid ray at all (zero directions) leave the grids intact."""
    from core.trace.threads import CACHE_RAYS

    rng = np.random.default_rng(8)
    c, r = overlapping_spheres(rng, 100, np.float64)
    o, d = shared_origin_rays(rng, [0.5, -30.0, 1.0], 3 * CACHE_RAYS, np.float64)
    d[: CACHE_RAYS + 100] = 0.0  # the first step (and then some) has no valid ray
    for workers in (1, 2):
        t, i = intersect_spheres(o, d, c, r, method="point", workers=workers)
        tb, ib = intersect_spheres(o, d, c, r, method="grid")
        assert np.array_equal(i, ib) and np.array_equal(t, tb)
    assert (ib[CACHE_RAYS + 100 :] >= 0).any() and (ib[: CACHE_RAYS + 100] == -1).all()


def test_rays_in_a_corner_of_the_spheres_get_finer_cells_and_the_same_answers():
    """The point strategy sizes its cells for where a sample of the rays lies: a narrow bundle
    into a wide cloud gets more cells than its ray count alone asks for, with brute force's
    answers for every ray (those outside the sample's box included)."""
    from core.trace.cubemap import CubeMap
    from core.trace.rays import prepare, shared_origin

    rng = np.random.default_rng(12)
    c = rng.uniform([-40, 30, -40], [40, 90, 40], (3000, 3))
    r = rng.uniform(0.2, 1.0, 3000)
    o = np.zeros((20000, 3))
    d = np.column_stack([rng.normal(0, 0.03, 20000), np.ones(20000), rng.normal(0, 0.03, 20000)])
    d[:50] = rng.uniform(-0.6, 0.6, (50, 3)) + [0, 1, 0]  # a few rays far off the bundle
    rays, cc, rr = prepare(o, d, c, r, 0.0, np.inf)
    shared_origin(rays)
    cube = CubeMap.for_rays(rays, cc, rr)
    cells = sum(g.nx * g.ny for g in cube.grids)
    assert cells > 4 * 20000 // 64
    t, i = intersect_spheres(o, d, c, r, method="point")
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    assert np.array_equal(i, ib) and np.array_equal(t, tb)
    assert (ib[:50] >= 0).any() and (ib[50:] >= 0).any()


@pytest.mark.parametrize("dtype", (np.float64, np.float32))
def test_ring_slots_find_the_cells_of_grid_cells(dtype):
    """The one-face lookup (ring slots) and the general one (cell ids) agree on every direction
    not within rounding of a cell border: on the grid, off it, on the other side of the eye,
    zero and non-finite directions (these land on the ring: no candidates)."""
    rng = np.random.default_rng(5)
    c, r = overlapping_spheres(rng, 300, np.float64)
    eye = np.asarray(EYES["outside"])
    cube = kept_map(eye, c, r)
    (grid,) = cube.grids
    d = rng.normal(size=(20000, 3))
    d[:10000] = rng.uniform(-10, 10, (10000, 3)) - eye
    d[:5] = [[0, 0, 0], [np.nan, 1, 0], [np.inf, 0, 0], [0, -np.inf, 0], [0, -1e-300, 0]]
    d = d.astype(dtype)
    ok = np.isfinite(d).all(axis=1) & (np.abs(d).max(axis=1) > 0)
    head = np.arange(grid.nx * grid.ny + 1, dtype=np.int32)  # each cell its own id; -1 row
    head[-1] = -1
    via_ring = ring_heads(grid, head)[ring_slots(grid, d)]
    via_cells = head[grid_cells([grid], d, ok)]
    k = grid.face // 2
    along = d[:, k].astype(np.float64) * grid.sign
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d[:, (k + 1) % 3] / along - grid.u0) / grid.du
        v = (d[:, (k + 2) % 3] / along - grid.v0) / grid.dv
        border = (np.abs(u - np.round(u)) < 1e-6) | (np.abs(v - np.round(v)) < 1e-6)
    assert np.array_equal(via_ring[~border], via_cells[~border])
    assert (via_cells[:5] == -1).all() and (via_ring[:5] == -1).all()
    assert (via_cells >= 0).sum() > 5000 and (via_cells < 0).sum() > 5000


@pytest.mark.parametrize(
    "eye,reach", [((0.5, -30, 2), 0.3), ((0, 0, 0), 0.5), ((3, 1, -2), 2.0)], ids=str
)
def test_a_ball_map_answers_like_brute_force_for_rays_from_its_ball(eye, reach):
    """Rays from anywhere within reach of the map's point (on the ball's surface too), in all
    directions, with and without t_max: brute force's t and index bit for bit; a ray set with
    an origin outside the ball takes the usual paths (the same answers again)."""
    rng = np.random.default_rng(12)
    c, r = overlapping_spheres(rng, 500, np.float64)
    eye = np.asarray(eye, np.float64)
    cube = CubeMap.around(eye, c, r, 4096, reach * (1 + 1e-9))
    n = 12000
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    o = eye + u * reach * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    o[:50] = eye + u[:50] * reach  # on the surface
    d = rng.uniform(-10, 10, (n, 3)) - o
    d[n // 2 :] = rng.normal(size=(n - n // 2, 3))
    assert cube.holds_origins(o, np.ones(n, bool))
    for t_max in (np.inf, rng.uniform(0.2, 1.5, n)):
        tb, ib = intersect_spheres(o, d, c, r, 0.0, t_max, method="brute")
        t, i = from_point(cube, o, d, 0.0, t_max, occlusion=False, workers=2)
        assert np.array_equal(i, ib) and np.array_equal(t, tb)
        blocked = from_point(cube, o, d, 0.0, t_max, occlusion=True)
        assert np.array_equal(blocked, ib >= 0)
    assert 0.1 < (ib >= 0).mean() < 0.9
    o[7] = eye + u[7] * reach * 1.01  # one origin outside: not the map's rays
    assert not cube.holds_origins(o, np.ones(n, bool))
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    t, i = from_point(cube, o, d, occlusion=False)
    assert np.array_equal(i, ib) and np.array_equal(t, tb)


def test_a_sun_with_an_angle_casts_the_same_soft_shadows_through_its_cone_bundle(monkeypatch):
    """Shadow rays towards a sun with an angle go through a parallel bundle that allows for
    their drift (AnalyticBackend.occluded's cone hint): the same pixels as the plain path."""
    from core.render import render
    from core.scene import Camera, RenderSettings, Scene, Spheres, SunLight, World

    rng = np.random.default_rng(6)
    c = rng.uniform([-5, -3, -3], [5, 3, 3], (300, 3))
    r = rng.uniform(0.15, 0.6, 300)
    sun = np.eye(4)
    sun[:3, :3] = [[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]  # tilted
    cam = np.eye(4)
    cam[:3, 3] = (0.0, 0.0, 16.0)
    scene = Scene(
        Camera(cam, lens=35, resolution_x=120, resolution_y=68),
        Spheres(c, r, rng.uniform(0.2, 0.9, (300, 3))),
        lights=[SunLight(sun, energy=3.0, angle=np.radians(8.0))],
        world=World((0.05, 0.05, 0.05)),
    )
    settings = RenderSettings(samples=1, shadows=True, light_samples=4, tile_size=64)
    hinted = render(scene, settings, workers=2)
    unshadowed = render(scene, RenderSettings(samples=1, shadows=False, tile_size=64))
    assert (unshadowed.combined[..., 0] > hinted.combined[..., 0] + 1e-3).mean() > 0.02
    monkeypatch.setattr(analytic.AnalyticBackend, "cone_queries", False)
    plain = render(scene, settings)
    assert np.array_equal(plain.combined, hinted.combined)


@pytest.mark.parametrize("eye", list(EYES), ids=list(EYES))
def test_spheres_marked_unshadowed_are_shaded_by_no_other_sphere(eye):
    """CubeMap.unshadowed: no ray from the map's point to a point of a marked sphere that faces
    the point (lifted off it, as shadow rays are) meets another sphere, by brute force over
    many such points; and sparse scenes do mark spheres (the flags are not all False)."""
    rng = np.random.default_rng(5)
    eye = np.asarray(EYES[eye], np.float64)
    for c, r in (
        overlapping_spheres(rng, 300, np.float64),
        (rng.uniform(-10, 10, (200, 3)), rng.uniform(0.1, 0.6, 200)),
    ):
        cube = CubeMap.around(eye, c, r, 4096)
        free = cube.unshadowed()
        assert free.shape == (len(r),)
        for i in np.flatnonzero(free):
            u = rng.normal(size=(400, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            p = c[i] + r[i] * u
            lit = np.einsum("ij,ij->i", u, eye - p) > 0
            target = p[lit] + 1e-9 * u[lit]  # lifted, as the renderer's shadow rays end
            others = np.delete(np.arange(len(r)), i)
            blocked = occluded_spheres(
                np.broadcast_to(eye, target.shape), target - eye, c[others], r[others], 0.0, 1.0
            )
            assert not blocked.any(), i
    assert free.any()  # the sparse scene
