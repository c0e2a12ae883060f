"""The compiled cube-map queries (core.kernels.cubemap_query) against the numpy rounds of
core.trace.cubemap.CubeMap and brute force (core.trace.brute).

Every answer is compared bit for bit: the same sphere index for every ray, the same t (0 ulp),
the same blocked flags, for rays from the map's point and from within its reach, with scalar
and per-ray intervals, t_max before the hit, origins inside spheres, tangent rays, duplicate
spheres (ties: the smaller index), rays into empty cells and off the grids, invalid rays; and
a whole frame with hard and soft shadows is the same pixels with the kernel on and off. A spy
checks that the kernel, not the numpy fallback, gave the answers it should give.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from ray_scenes import EYES, intervals, overlapping_spheres, shared_origin_rays  # noqa: E402

from core.backends import analytic  # noqa: E402
from core.kernels import cubemap_query, loader  # noqa: E402
from core.trace import cubemap  # noqa: E402
from core.trace.cubemap import CubeMap  # noqa: E402
from core.trace.intersect import from_point, intersect_spheres  # noqa: E402
from core.trace.rays import prepare  # noqa: E402


@pytest.fixture
def answered(monkeypatch):
    """The outcomes (True: the kernel answered) of the compiled-path attempts made with the
    kernels on, in order."""
    seen = []

    def spy(*args, **kwargs):
        done = cubemap_query.trace_compiled(*args, **kwargs)
        if loader.mode() == "auto":
            seen.append(done)
        return done

    monkeypatch.setattr(cubemap, "trace_compiled", spy)
    return seen


def both_paths(monkeypatch, cube, o, d, t_min=0.0, t_max=np.inf, workers=None):
    """{"auto": ..., "off": ...}: ((t, index), blocked) of from_point through ``cube`` with the
    kernels on and off."""
    out = {}
    for mode in ("auto", "off"):
        monkeypatch.setenv(loader.MODE_VARIABLE, mode)
        near = from_point(cube, o, d, t_min, t_max, occlusion=False, workers=workers)
        blocked = from_point(cube, o, d, t_min, t_max, occlusion=True, workers=workers)
        out[mode] = (near, blocked)
    monkeypatch.setenv(loader.MODE_VARIABLE, "auto")
    return out


def assert_exact(monkeypatch, cube, c, r, o, d, t_min=0.0, t_max=np.inf, workers=None):
    """Kernel == numpy rounds == brute force, bit for bit; returns brute force's index."""
    tb, ib = intersect_spheres(o, d, c, r, t_min, t_max, method="brute")
    out = both_paths(monkeypatch, cube, o, d, t_min, t_max, workers)
    for mode, ((t, i), blocked) in out.items():
        bad = np.flatnonzero(i != ib)
        assert len(bad) == 0, f"{mode}: rays {bad[:5]}: {i[bad[:5]]}, brute {ib[bad[:5]]}"
        assert t.dtype == tb.dtype and np.array_equal(t, tb), mode
        assert np.array_equal(blocked, ib >= 0), mode
    return ib


def ball_origins(rng, eye, reach, n):
    """n points within reach of eye (the first 50 on the ball's surface)."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    o = np.asarray(eye) + u * reach * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    o[:50] = np.asarray(eye) + u[:50] * reach
    return o


@pytest.mark.parametrize("eye", list(EYES), ids=list(EYES))
def test_rays_from_the_point_nearest_and_occlusion(monkeypatch, answered, eye):
    rng = np.random.default_rng(21)
    c, r = overlapping_spheres(rng, 400, np.float64)  # duplicates and nested spheres included
    cube = CubeMap.around(EYES[eye], c, r, 1024)
    o, d = shared_origin_rays(rng, EYES[eye], 6000, np.float64)
    for t_min, t_max in ((0.0, np.inf), intervals(rng, len(o), np.float64, negative=False)):
        ib = assert_exact(monkeypatch, cube, c, r, o, d, t_min, t_max)
        assert (ib < 0).any() and (ib >= 0).mean() > 0.1
    assert answered and all(answered)
    # ties: the duplicates (the last tenth, at larger indices) never win
    assert ib.max() < 360


@pytest.mark.parametrize("reach", [0.3, 2.0])
def test_rays_from_within_reach(monkeypatch, answered, reach):
    rng = np.random.default_rng(22)
    c, r = overlapping_spheres(rng, 500, np.float64)
    eye = np.array([0.5, -30.0, 2.0]) if reach < 1 else np.array([3.0, 1.0, -2.0])
    cube = CubeMap.around(eye, c, r, 4096, reach * (1 + 1e-9))
    n = 8000
    o = ball_origins(rng, eye, reach, n)
    d = rng.uniform(-10, 10, (n, 3)) - o
    d[n // 2 :] = rng.normal(size=(n - n // 2, 3))
    for t_min, t_max in ((0.0, np.inf), (0.0, rng.uniform(0.2, 1.5, n)), (0.5, 1.0)):
        ib = assert_exact(monkeypatch, cube, c, r, o, d, t_min, t_max, workers=2)
        assert 0.05 < (ib >= 0).mean() < 0.99
    one = np.broadcast_to(o[100], o.shape)  # all from one point of the ball (a broadcast)
    assert_exact(monkeypatch, cube, c, r, one, d)
    assert answered and all(answered)


def test_whether_origins_lie_within_reach_is_decided_as_numpy_decides_it(monkeypatch):
    """CubeMap.holds_origins through the kernel (the largest squared distance, the same bits)
    and through numpy: the same verdict for origins on, just inside and just outside the ball,
    invalid rays ignored, broadcast origins too."""
    rng = np.random.default_rng(29)
    c, r = overlapping_spheres(rng, 100, np.float64)
    eye = np.array([0.3, -7.0, 2.0])
    reach = 0.7
    cube = CubeMap.around(eye, c, r, 512, reach)
    u = rng.normal(size=(3000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    verdicts = []
    for scale in (1.0, 1 - 1e-15, 1 + 1e-15, 0.5, 2.0):
        o = eye + u * (reach * scale)
        ok = rng.random(len(o)) < 0.9
        for origins in (o, np.broadcast_to(o[0], o.shape)):
            got = {}
            for mode in ("auto", "off"):
                monkeypatch.setenv(loader.MODE_VARIABLE, mode)
                got[mode] = cube.holds_origins(origins, ok)
            assert got["auto"] == got["off"]
            verdicts.append(got["auto"])
        far = o.copy()
        far[~ok] = eye + 10.0  # invalid rays do not count
        assert cube.holds_origins(far, ok) == verdicts[-2]
    assert True in verdicts and False in verdicts
    monkeypatch.setenv(loader.MODE_VARIABLE, "auto")
    assert cubemap_query.farthest_compiled(o, ok, eye) is not None


def test_t_max_just_before_and_after_the_hit(monkeypatch, answered):
    rng = np.random.default_rng(23)
    c, r = overlapping_spheres(rng, 300, np.float64)
    eye = np.array(EYES["outside"])
    cube = CubeMap.around(eye, c, r, 1024)
    o, d = shared_origin_rays(rng, eye, 4000, np.float64)
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    hit = np.isfinite(tb)
    for t_max in (np.where(hit, tb, 1.0), np.where(hit, np.nextafter(tb, np.inf), 1.0)):
        assert_exact(monkeypatch, cube, c, r, o, d, 0.0, t_max)
    t_min = np.where(hit, tb, 0.0)  # the hit itself excluded: the next root or sphere
    assert_exact(monkeypatch, cube, c, r, o, d, t_min, np.inf)
    assert all(answered)


def test_origins_inside_spheres_and_tangent_rays(monkeypatch, answered):
    rng = np.random.default_rng(24)
    c = rng.uniform(-8, 8, (300, 3))
    r = rng.uniform(0.2, 1.5, 300)
    eye = np.array([0.3, -0.2, 0.1])
    c = np.vstack([c, [eye, eye + [0.4, 0, 0], eye + [0, 5, 0]]])  # two hold the eye
    r = np.concatenate([r, [0.5, 2.0, 1.0]])
    cube = CubeMap.around(eye, c, r, 2048)
    o, d = shared_origin_rays(rng, eye, 3000, np.float64)
    ib = assert_exact(monkeypatch, cube, c, r, o, d)
    assert (ib == 300).all()  # every ray leaves through the far side of the sphere around it
    keep = np.r_[0:300, 302]  # tangent rays: directions to points on silhouettes of others
    cube = CubeMap.around(eye, c[keep], r[keep], 2048)
    g = c[keep][:, None, :] - eye
    side = np.cross(g, rng.normal(size=(len(keep), 20, 3)))
    side /= np.linalg.norm(side, axis=2, keepdims=True)
    dist = np.linalg.norm(g, axis=2, keepdims=True)
    rr = r[keep][:, None, None]
    tangent = g * (1 - (rr / dist) ** 2) + side * rr * np.sqrt(1 - (rr / dist) ** 2)
    d = tangent.reshape(-1, 3)
    o = np.tile(eye, (len(d), 1))
    ib = assert_exact(monkeypatch, cube, c[keep], r[keep], o, d)
    assert (ib >= 0).any() and (ib < 0).any()
    assert all(answered)


def test_empty_cells_rays_off_the_grids_and_invalid_rays(monkeypatch, answered):
    rng = np.random.default_rng(25)
    c = rng.uniform(-2, 2, (200, 3)) + [0.0, 30.0, 0.0]  # all on the +y face seen from 0
    r = rng.uniform(0.02, 0.1, 200)  # sparse: most cells empty
    eye = np.zeros(3)
    cube = CubeMap.around(eye, c, r, 16384)
    assert len(cube.grids) == 1 and cube.rotation is None
    assert (np.diff(cube.start) == 0).mean() > 0.3
    n = 5000
    d = c[rng.integers(0, 200, n)] + rng.normal(0, 0.05, (n, 3))
    d[:200] = rng.normal(size=(200, 3))  # all around: off the grid
    d[200:210] = [0, 0, 0]
    d[210:215] = [np.nan, 1, 0]
    d[215:220] = [np.inf, 1, 0]
    d[220:225] = c[:5] * 2.0**-1000  # tiny: valid, its length from scaled norms
    o = np.zeros((n, 3))
    o[230:235] = np.nan  # invalid rays do not count for the shared origin
    t_min, t_max = np.zeros(n), np.full(n, np.inf)
    t_min[240:245] = np.nan
    t_max[245:250] = 0.0  # empty intervals
    ib = assert_exact(monkeypatch, cube, c, r, o, d, t_min, t_max)
    assert (ib[200:220] == -1).all() and (ib[230:235] == -1).all() and (ib[240:250] == -1).all()
    assert (ib[220:225] >= 0).any() and 0.2 < (ib >= 0).mean() < 0.8
    assert all(answered)


def test_same_answers_for_any_number_of_workers(monkeypatch):
    rng = np.random.default_rng(26)
    c, r = overlapping_spheres(rng, 300, np.float64)
    cube = CubeMap.around(EYES["in-the-box"], c, r, 1024)
    o, d = shared_origin_rays(rng, EYES["in-the-box"], 50000, np.float64)
    one = from_point(cube, o, d, occlusion=False, workers=1)
    for w in (2, 3):
        other = from_point(cube, o, d, occlusion=False, workers=w)
        assert np.array_equal(one[0], other[0]) and np.array_equal(one[1], other[1])


def test_declines_where_numpy_must_answer(monkeypatch, answered):
    """float32 rays, scaled data and t_min < 0: the numpy path, with brute force's answers."""
    rng = np.random.default_rng(27)
    c, r = overlapping_spheres(rng, 200, np.float64)
    eye = EYES["outside"]
    c32, r32 = c.astype(np.float32), r.astype(np.float32)
    cube = CubeMap.around(eye, c32, r32, 512)  # a map for float32 queries
    o, d = shared_origin_rays(rng, eye, 2000, np.float32)
    rays, _, _ = prepare(o, d, cube.centers, cube.radii, 0.0, np.inf, sphere_extent=cube.extent)
    assert rays.origins.dtype == np.float32
    assert not cubemap_query.trace_compiled(cube, rays, None, None, np.zeros(len(o), bool))
    ib = assert_exact(monkeypatch, cube, c32, r32, o, d)
    assert (ib >= 0).any()
    cube = CubeMap.around(eye, c, r, 512)
    o, d = o.astype(np.float64), d.astype(np.float64)
    rays, _, _ = prepare(o, d, cube.centers, cube.radii, -1.0, np.inf, sphere_extent=cube.extent)
    assert not cubemap_query.trace_compiled(cube, rays, None, None, np.zeros(len(o), bool))
    tiny = CubeMap.around(eye, c * 1e-300, r * 1e-300, 512)  # below safe_range: scaled
    rays, _, _ = prepare(o, d, tiny.centers, tiny.radii, 0.0, np.inf, sphere_extent=tiny.extent)
    assert rays.scaled
    assert not cubemap_query.trace_compiled(tiny, rays, None, None, np.zeros(len(o), bool))
    assert_exact(monkeypatch, tiny, c * 1e-300, r * 1e-300, o, d)
    monkeypatch.setenv(loader.MODE_VARIABLE, "off")
    rays, _, _ = prepare(o, d, cube.centers, cube.radii, 0.0, np.inf, sphere_extent=cube.extent)
    assert not cubemap_query.trace_compiled(cube, rays, None, None, np.zeros(len(o), bool))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 80),
    reach=st.sampled_from([0.0, 0.0, 0.1, 1.5]),
    cells=st.sampled_from([1, 64, 4096]),
    per_ray=st.booleans(),
)
def test_random_scenes_match_brute_force(seed, m, reach, cells, per_ray):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-5, 5, (m, 3))
    r = np.exp(rng.uniform(np.log(0.01), np.log(3.0), m))
    dup = rng.random(m) < 0.2  # duplicates: ties to the smaller index
    c[dup], r[dup] = c[0], r[0]
    eye = rng.uniform(-6, 6, 3)
    cube = CubeMap.around(eye, c, r, cells, reach)
    n = 600
    o = ball_origins(rng, eye, reach, n) if reach else np.tile(eye, (n, 1))
    d = np.where(rng.random((n, 1)) < 0.6, c[rng.integers(0, m, n)] - o, rng.normal(size=(n, 3)))
    d *= np.exp(rng.uniform(-4, 4, n))[:, None]
    t_min, t_max = intervals(rng, n, np.float64, negative=False) if per_ray else (0.0, np.inf)
    tb, ib = intersect_spheres(o, d, c, r, t_min, t_max, method="brute")
    seen = []
    extent = cube.extent
    for occlusion in (False, True):
        rays, _, _ = prepare(o, d, cube.centers, cube.radii, t_min, t_max, sphere_extent=extent)
        if occlusion:
            blocked = np.zeros(n, bool)
            seen.append(cubemap_query.trace_compiled(cube, rays, None, None, blocked))
            assert np.array_equal(blocked, ib >= 0)
        else:
            t, i = np.full(n, np.inf), np.full(n, -1, np.int64)
            seen.append(cubemap_query.trace_compiled(cube, rays, t, i, None))
            assert np.array_equal(i, ib) and np.array_equal(t, tb)
    assert all(seen)


@pytest.mark.parametrize("light_radius", [0.0, 0.6], ids=["hard", "soft"])
def test_a_frame_with_shadows_is_the_same_pixels_with_the_kernel_on_and_off(
    monkeypatch, answered, light_radius
):
    from core.render import render
    from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, World

    rng = np.random.default_rng(28)
    c = rng.uniform([-5, -3, -3], [5, 3, 3], (300, 3))
    r = rng.uniform(0.15, 0.6, 300)
    c[0], r[0] = (1.0, 2.0, 5.0), 0.3  # just below the light (inside its ball when soft)
    cam = np.eye(4)
    cam[:3, 3] = (0.0, 0.0, 16.0)
    light = np.eye(4)
    light[:3, 3] = (1.0, 2.0, 6.0)
    scene = Scene(
        Camera(cam, lens=35, resolution_x=160, resolution_y=90),
        Spheres(c, r, rng.uniform(0.2, 0.9, (300, 3))),
        lights=[PointLight(light, energy=500.0, radius=light_radius)],
        world=World((0.05, 0.05, 0.05)),
    )
    settings = RenderSettings(samples=2, shadows=True, light_samples=4, tile_size=64)
    # the shading's own shadow queries (the Lambert tiles' kernel makes them inside itself)
    tile = importlib.import_module("core.render.tile")
    monkeypatch.setattr(tile, "lambert_shading", lambda *args: None)
    on = render(scene, settings, workers=2)
    assert answered and all(answered)
    monkeypatch.setattr(cubemap, "trace_compiled", lambda *args, **kwargs: False)  # numpy
    off = render(scene, settings, workers=2)
    unshadowed = render(scene, RenderSettings(samples=2, shadows=False, tile_size=64))
    assert (unshadowed.combined[..., 0] > off.combined[..., 0] + 1e-3).mean() > 0.02
    assert np.array_equal(on.combined, off.combined)
    assert analytic.POINT_MAP_SPHERES <= 300  # the shadow rays went through a kept map
