"""Every strategy of ``intersect_spheres`` / ``occluded_spheres`` against brute force.

* "grid" (arbitrary rays) returns EXACTLY brute force's (t, index): same bits, same tie winner.
* "point" (rays sharing one origin) and "parallel" (one direction), and "auto" on such rays:
  the contract allows t within BUNDLE_ULP = 2 ulp of max(|o - c|, r) (U, as in
  test_intersect_accuracy) with the index exact; measured: bit-identical (they evaluate the same
  per-pair arithmetic on their candidate pairs), so that is asserted (EXACT). A bundle path that
  moves to its own arithmetic (as trace_grid's tiles do) leaves EXACT and is held to BUNDLE_ULP.
* occluded_spheres == (intersect_spheres index >= 0) for every method and interval.
* workers = 1, 2, 3 give identical results; float32 and float64 (and mixed, strided, integer
  inputs); scalar and (N,) t_min / t_max, negative t_min, narrow windows far along the ray;
  300k rays in many chunks; scenes with overlapping, duplicated (ties: smaller index wins),
  nested, concentric, coplanar, colinear and widely spread spheres, a sphere holding the shared
  origin, spheres behind it and crossing its planes, radii from 1e-4 to 1e3 mixed, scenes scaled
  to 2^±600 / 2^±70; nearly-shared origins / directions must not be taken for bundles; near
  ties of two spheres on either side of a grid cell boundary (white-box).
* core.trace.intersect.trace_grid (the camera's tiled path, its own arithmetic): indices as brute
  force except where rounding may decide, t within test_intersect_accuracy's bounds of the exact
  roots.
"""

from __future__ import annotations

import numpy as np
import pytest
from ray_scenes import EYES, intervals, log_uniform, overlapping_spheres, shared_origin_rays

from core.trace.intersect import intersect_spheres, occluded_spheres

METHODS = ("brute", "grid", "point", "parallel", "auto")
BUNDLE_ULP = 2.0
DTYPES = (np.float64, np.float32)


def random_rays(rng, n, dtype, box=15.0, centers=None):
    """Origins uniform in [-box, box]³ (some inside spheres), directions of lengths 1e-2..1e2;
    with ``centers`` given, half the rays aim at one of them (so that most of those hit)."""
    o = rng.uniform(-box, box, (n, 3))
    d = rng.normal(size=(n, 3))
    if centers is not None:
        k = n // 2
        d[:k] = centers[rng.integers(0, len(centers), k)] + 0.5 * d[:k] - o[:k]
    d *= log_uniform(rng, 1e-2, 1e2, n)[:, None]
    return o.astype(dtype), d.astype(dtype)


def norms(v):
    """Row lengths of (N, 3) v without overflow or underflow (hypot)."""
    return np.hypot(np.hypot(v[:, 0], v[:, 1]), v[:, 2])


def ulp_units(o, d, c, r, index):
    """U / |d| for each ray's hit sphere (1 where the ray missed), float64 (N,)."""
    j = np.maximum(index, 0)
    f = o.astype(np.float64) - c[j].astype(np.float64)
    scale = np.maximum(norms(f), r[j].astype(np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.finfo(o.dtype).eps * scale / norms(d.astype(np.float64))
    return np.where(index >= 0, u, 1.0)


EXACT = METHODS  # bit-identical to brute force; others: index exact, t within BUNDLE_ULP
WORST = {}  # method -> largest t difference from brute force seen, in U (for the report)


def assert_matches_brute(o, d, c, r, methods, t_min=0.0, t_max=np.inf, **kw):
    """Run each method and brute force (once) on the same rays and compare.

    Methods in EXACT: t and index bit-identical; others: index identical, t within BUNDLE_ULP.
    All: occluded_spheres == (index >= 0).
    """
    tb, ib = intersect_spheres(o, d, c, r, t_min, t_max, method="brute", **kw)
    hit = ib >= 0
    for method in (methods,) if isinstance(methods, str) else methods:
        t, i = intersect_spheres(o, d, c, r, t_min, t_max, method=method, **kw)
        assert t.dtype == o.dtype and i.dtype == np.int64
        wrong = np.flatnonzero(i != ib)
        k = wrong[0] if len(wrong) else 0
        assert len(wrong) == 0, (
            f"{method}: {len(wrong)} of {len(i)} rays differ in index, e.g. ray {k}: "
            f"o={o[k]!r} d={d[k]!r} -> {i[k]} t={t[k]!r}, brute {ib[k]} t={tb[k]!r}"
        )
        assert np.array_equal(np.isinf(t), ~hit)
        err = np.abs(t[hit].astype(np.float64) - tb[hit]) / ulp_units(o, d, c, r, ib)[hit]
        worst = float(err.max()) if len(err) else 0.0
        WORST[method] = max(WORST.get(method, 0.0), worst)
        if method in EXACT:
            assert np.array_equal(t, tb), f"{method}: t differs from brute force by {worst:.3g} U"
        else:
            assert worst <= BUNDLE_ULP, f"{method}: t differs from brute force by {worst:.3g} U"
        blocked = occluded_spheres(o, d, c, r, t_min, t_max, method=method, **kw)
        assert np.array_equal(blocked, hit), f"{method}: occluded != (index >= 0)"


# ---- arbitrary rays: the grid ------------------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("m", [17, 200, 1000])
def test_grid_is_identical_to_brute_force(dtype, m):
    rng = np.random.default_rng(m)
    c, r = overlapping_spheres(rng, m, dtype)
    o, d = random_rays(rng, 3000 if m < 1000 else 1500, dtype, centers=c)
    assert_matches_brute(o, d, c, r, ("grid", "auto"))
    t_min, t_max = intervals(rng, len(o), dtype)
    assert_matches_brute(o, d, c, r, ("grid", "auto"), t_min=t_min, t_max=t_max)
    assert_matches_brute(o, d, c, r, "grid", t_min=np.float32(0.5), t_max=7.0)
    assert (intersect_spheres(o, d, c, r)[1] >= 0).mean() > 0.2  # the scene is not empty


def huge_and_tiny_spheres(rng, dtype):
    """400 spheres of radii 1e-4..10 in [-50, 50]³ plus 6 of radii 1e2..1e3 around the box."""
    c, r = overlapping_spheres(rng, 400, np.float64, box=50.0, rmin=1e-4, rmax=10.0)
    big_c = rng.normal(size=(6, 3))
    big_r = log_uniform(rng, 1e2, 1e3, 6)
    big_c *= ((big_r + rng.uniform(0, 60, 6)) / np.linalg.norm(big_c, axis=1))[:, None]
    order = rng.permutation(406)
    return np.r_[c, big_c][order].astype(dtype), np.r_[r, big_r][order].astype(dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_grid_with_huge_and_tiny_radii_mixed(dtype):
    """Radii 1e-4..1e3 in one scene; some rays start next to tiny spheres and aim at them."""
    rng = np.random.default_rng(3)
    c, r = huge_and_tiny_spheres(rng, dtype)
    o, d = random_rays(rng, 3000, dtype, box=80.0)
    small = np.flatnonzero(r < 1e-2)[:50]
    k = len(small)
    o[:k] = (c[small] + 2 * r[small, None] * rng.normal(size=(k, 3))).astype(dtype)
    d[:k] = (c[small] + 0.5 * r[small, None] * rng.normal(size=(k, 3)) - o[:k]).astype(dtype)
    assert_matches_brute(o, d, c, r, "grid")
    t_min, t_max = intervals(rng, len(o), dtype)
    assert_matches_brute(o, d, c, r, "grid", t_min=t_min, t_max=t_max * 50)
    _, ib = intersect_spheres(o, d, c, r, method="brute")
    assert (r[ib[ib >= 0]] < 1e-2).sum() > 5  # tiny spheres really are hit
    assert (r[ib[ib >= 0]] > 1e2).sum() > 5  # and huge ones


@pytest.mark.parametrize("dtype", DTYPES)
def test_grid_with_rays_outside_and_inside_the_scene_bounds(dtype):
    """Rays starting far outside the grid, passing by it, or starting inside a big sphere."""
    rng = np.random.default_rng(4)
    c, r = overlapping_spheres(rng, 300, dtype)
    o, d = random_rays(rng, 3000, dtype, box=1e3)
    d[: len(o) // 2] = (rng.uniform(-12, 12, (len(o) // 2, 3)) - o[: len(o) // 2]).astype(dtype)
    c[0], r[0] = 0, 1e3 if dtype == np.float64 else 5e2  # one sphere containing everything
    assert_matches_brute(o, d, c, r, "grid")
    assert_matches_brute(o, d, c, r, "grid", t_min=1.0, t_max=1e4)


def test_bad_rays_inside_a_bundle_still_miss():
    """NaN origins, zero / infinite directions and empty intervals miss in every method (the
    bundle methods given rays with their structure, apart from the bad ones)."""
    rng = np.random.default_rng(5)
    c, r = overlapping_spheres(rng, 100, np.float64)
    eye = np.array([0.5, -20.0, 1.0])
    d = rng.normal(size=(500, 3)) + [0, 3, 0]
    o = np.tile(eye, (500, 1))
    d[0] = 0
    d[1] = [np.inf, 0, 0]
    d[2] = [np.nan, 1, 0]
    t_max = np.full(500, np.inf)
    t_max[3] = 0.0
    for method in ("brute", "grid", "point", "auto"):
        t, i = intersect_spheres(o, d, c, r, 0.0, t_max, method=method)
        assert (i[:4] == -1).all() and np.isinf(t[:4]).all(), method
    assert_matches_brute(o, d, c, r, ("grid", "point", "auto"), t_max=t_max)
    # the same along one direction: bad origins / intervals among parallel rays
    o2, d2 = parallel_rays(rng, [0.0, 1.0, 0.0], 500, np.float64, plane=True)
    o2[0] = [np.nan, 0, 0]
    o2[1] = [0, -np.inf, 0]
    for method in ("brute", "grid", "parallel", "auto"):
        t, i = intersect_spheres(o2, d2, c, r, 0.0, t_max, method=method)
        assert (i[[0, 1, 3]] == -1).all(), method
    assert_matches_brute(o2, d2, c, r, ("grid", "parallel", "auto"), t_max=t_max)


# ---- rays sharing one origin ("point") -----------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("eye", list(EYES), ids=list(EYES))
def test_point_and_auto_match_brute_force_on_a_shared_origin(dtype, eye):
    rng = np.random.default_rng(len(eye))
    c, r = overlapping_spheres(rng, 300, dtype)
    o, d = shared_origin_rays(rng, EYES[eye], 3000, dtype)
    assert_matches_brute(o, d, c, r, ("point", "auto", "grid"))
    t_min, t_max = intervals(rng, len(o), dtype, negative=False)
    assert_matches_brute(o, d, c, r, ("point", "auto", "grid"), t_min=t_min, t_max=t_max)


@pytest.mark.parametrize("dtype", DTYPES)
def test_point_bundle_special_spheres(dtype):
    """Around the shared origin: a sphere containing it, spheres centred on it, spheres behind
    every view direction, spheres straddling the three coordinate planes through it (the cube
    map's face boundaries) and the diagonals, radii 1e-4..1e3 mixed."""
    rng = np.random.default_rng(7)
    eye = np.array([1.0, 2.0, 3.0])
    c, r = overlapping_spheres(rng, 200, np.float64, box=20.0, rmin=1e-4, rmax=50.0)
    c[0], r[0] = eye + [0.3, -0.2, 0.1], 1.0  # contains the origin
    c[1], r[1] = eye, 0.5  # centred on it
    c[2], r[2] = eye, 1e3  # huge, centred on it
    axes = np.eye(3)
    for k in range(3):  # straddling each plane through the eye, at several distances
        for s, dist in enumerate((0.5, 4.0, 30.0)):
            j = 3 + 3 * k + s
            c[j] = eye + dist * (axes[(k + 1) % 3] + 0.01 * axes[k])
            r[j] = 0.2 * dist
    diag = np.array([[1, 1, 1], [-1, 1, 1], [1, -1, -1], [1, 1, -1.0]]) / np.sqrt(3)
    c[12:16], r[12:16] = eye + 6 * diag, 1.5  # on cube-map corners
    c[16:20], r[16:20] = eye + 1e-3 * diag, 2e-4  # tiny, right next to the eye
    c, r = c.astype(dtype), r.astype(dtype)
    o, d = shared_origin_rays(rng, eye, 4000, dtype)
    d[:200] = (c[rng.integers(0, 20, 200)] - eye + 0.3 * rng.normal(size=(200, 3))).astype(dtype)
    d[200:260] = (c[16:20].repeat(15, 0) - eye).astype(dtype)  # at the tiny spheres
    # the huge sphere 2 hides everything beyond 1e3: test with and without it
    assert_matches_brute(o, d, c, r, ("point", "auto"))
    assert_matches_brute(o, d, c[3:], r[3:], ("point", "auto"))
    assert_matches_brute(o, d, c[3:], r[3:], ("point", "auto"), t_min=1e-4, t_max=20.0)


@pytest.mark.parametrize("method", METHODS)
def test_negative_t_min_counts_roots_behind_the_origin(method):
    """A hit counts when t_min < t < t_max, also for t < 0: with t_min = -10 a sphere 5 behind
    the shared origin is hit at t = -6 (its near side going backwards, i.e. the smaller root
    above t_min) by every strategy. 20 spheres so that "auto" does not fall back to brute."""
    rng = np.random.default_rng(14)
    c = rng.uniform(-10, 10, (20, 3))
    c[0] = [0, 0, 5]
    r = np.ones(20)
    if method == "parallel":
        o = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0, 0.0]])
        d = np.tile([0, 0, -1.0], (3, 1))
    else:
        o = np.zeros((3, 3))
        d = np.array([[0, 0, -1], [0.04, 0, -1], [0, 0, -1.0]])
    t_min = np.array([-10.0, -10.0, 0.0])
    t, i = intersect_spheres(o, d, c, r, t_min, method=method)
    assert i[0] == 0 and t[0] == -6.0
    assert i[1] == 0 and -6.1 < t[1] < -5.9
    assert i[2] == -1  # the same roots with t_min = 0: behind the origin, discarded
    assert occluded_spheres(o, d, c, r, t_min, method=method).tolist() == [True, True, False]


@pytest.mark.parametrize("dtype", DTYPES)
def test_point_light_shadow_rays(dtype):
    """Shadow rays FROM a point light TO surface points, t in (1e-4, 1 - 1e-4): auto detects the
    shared origin; occlusion and nearest hits equal brute force."""
    rng = np.random.default_rng(8)
    c, r = overlapping_spheres(rng, 250, dtype)
    light = np.array([4.0, 30.0, -6.0])
    # surface points on the spheres (those facing the light and those not)
    j = rng.integers(0, len(r), 5000)
    n = rng.normal(size=(5000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    p = c[j].astype(np.float64) + r[j, None].astype(np.float64) * n
    o = np.tile(light, (len(p), 1)).astype(dtype)
    d = (p - light).astype(dtype)
    eps = 1e-4
    assert_matches_brute(o, d, c, r, ("point", "auto"), t_min=eps, t_max=1 - eps)
    blocked = occluded_spheres(o, d, c, r, eps, 1 - eps)
    assert 0.2 < blocked.mean() < 0.95  # a real mix of lit and shadowed points


# ---- rays sharing one direction ("parallel") --------------------------------------------------


def parallel_rays(rng, direction, n, dtype, plane=False):
    """n rays along ``direction``: origins random in a box, or (plane=True) on a grid in the
    plane through (0, 0, -30)·dir perpendicular to it (an orthographic camera)."""
    direction = np.asarray(direction, np.float64)
    if plane:
        u = np.cross(direction, [0.3, 0.5, 0.7])
        u /= np.linalg.norm(u)
        v = np.cross(direction, u) / np.linalg.norm(direction)
        a, b = rng.uniform(-14, 14, (2, n))
        o = -30 * direction / np.linalg.norm(direction) + a[:, None] * u + b[:, None] * v
    else:
        o = rng.uniform(-15, 15, (n, 3))
    return o.astype(dtype), np.tile(direction, (n, 1)).astype(dtype)


DIRECTIONS = {
    "+z": [0.0, 0.0, 1.0],
    "-x-scaled": [-2.5, 0.0, 0.0],
    "oblique": [0.3, -0.8, 0.52],
    "sun-tiny": [1e-3, 2e-3, -3e-3],
}


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("direction", list(DIRECTIONS), ids=list(DIRECTIONS))
def test_parallel_and_auto_match_brute_force_on_a_shared_direction(dtype, direction):
    rng = np.random.default_rng(len(direction))
    c, r = overlapping_spheres(rng, 300, dtype)
    c[0], r[0] = 0.0, 40.0  # the plane camera starts inside this one
    for plane in (False, True):
        o, d = parallel_rays(rng, DIRECTIONS[direction], 3000, dtype, plane=plane)
        assert_matches_brute(o, d, c, r, ("parallel", "auto", "grid"))
        t_min, t_max = intervals(rng, len(o), dtype)
        methods = ("parallel", "auto", "grid")
        assert_matches_brute(o, d, c[1:], r[1:], methods, t_min=t_min, t_max=t_max)


@pytest.mark.parametrize("dtype", DTYPES)
def test_parallel_bundle_special_spheres(dtype):
    """Spheres behind the origins' plane, crossing it, holding origins; radii 1e-4..1e3."""
    rng = np.random.default_rng(9)
    direction = np.array([0.0, 0.6, 0.8])
    c, r = overlapping_spheres(rng, 300, np.float64, box=20.0, rmin=1e-4, rmax=1e3)
    r[r > 30] = 30
    c[:20] = rng.uniform(-10, 10, (20, 3)) - 40 * direction  # behind the plane
    c[20:40] = rng.uniform(-10, 10, (20, 3)) - 30 * direction  # crossing it
    r[20:40] = 2.0
    c, r = c.astype(dtype), r.astype(dtype)
    o, d = parallel_rays(rng, direction, 4000, dtype, plane=True)
    tiny = np.flatnonzero(r < 1e-2)[:40]
    # some origins 3 r before tiny spheres, so that their rays hit them first
    o[: len(tiny)] = (
        c[tiny]
        - 3 * r[tiny, None] * direction
        + 0.3 * r[tiny, None] * rng.normal(size=(len(tiny), 3))
    ).astype(dtype)
    assert_matches_brute(o, d, c, r, ("parallel", "auto"))
    assert_matches_brute(o, d, c, r, ("parallel", "auto"), t_min=-5.0, t_max=25.0)
    _, ib = intersect_spheres(o, d, c, r, method="brute")
    assert (r[ib[ib >= 0]] < 1e-2).any()


def test_sun_shadow_rays_from_surface_points():
    """Sun shadows: rays from surface points towards the sun (one direction), t in (1e-6, inf)."""
    rng = np.random.default_rng(10)
    c, r = overlapping_spheres(rng, 250, np.float64)
    j = rng.integers(0, len(r), 5000)
    n = rng.normal(size=(5000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    o = c[j] + r[j, None] * n * (1 + 1e-9)
    sun = np.tile([0.2, 0.4, 0.9], (len(o), 1))
    assert_matches_brute(o, sun, c, r, ("parallel", "auto", "grid"), t_min=1e-6)
    assert 0.05 < occluded_spheres(o, sun, c, r, 1e-6).mean() < 0.9


# ---- workers, small and empty scenes, chunking -------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_identical_results_for_any_number_of_workers(method):
    rng = np.random.default_rng(11)
    c, r = overlapping_spheres(rng, 300, np.float64)
    if method == "point":
        o, d = shared_origin_rays(rng, [0.5, -25, 2], 6000, np.float64)
    elif method == "parallel":
        o, d = parallel_rays(rng, [0.1, 1.0, -0.2], 6000, np.float64, plane=True)
    else:
        o, d = random_rays(rng, 2000 if method == "brute" else 6000, np.float64, centers=c)
    t_min, t_max = intervals(rng, len(o), np.float64)
    results = [
        intersect_spheres(o, d, c, r, t_min, t_max, workers=w, method=method) for w in (1, 2, 3)
    ]
    occl = [occluded_spheres(o, d, c, r, t_min, t_max, workers=w, method=method) for w in (1, 2, 3)]
    for (t, i), b in zip(results[1:], occl[1:], strict=True):
        assert np.array_equal(t, results[0][0]) and np.array_equal(i, results[0][1])
        assert np.array_equal(b, occl[0])
    assert np.array_equal(occl[0], results[0][1] >= 0)


@pytest.mark.parametrize("method", METHODS)
def test_small_and_empty_scenes(method):
    """M <= 16 (auto's brute-force range), M = 1, M = 0 and N = 0 behave in every method."""
    rng = np.random.default_rng(12)
    for m in (1, 5, 16, 17):
        c, r = overlapping_spheres(rng, m, np.float64) if m > 1 else (np.zeros((1, 3)), [2.0])
        c, r = np.asarray(c), np.asarray(r, float)
        if method == "parallel":
            o, d = parallel_rays(rng, [0.2, 0.1, 1.0], 500, np.float64, plane=True)
        else:
            o, d = shared_origin_rays(rng, [0, 0, -20], 500, np.float64)
        assert_matches_brute(o, d, c, r, method)
    t, i = intersect_spheres(o, d, np.zeros((0, 3)), np.zeros(0), method=method)
    assert np.isinf(t).all() and (i == -1).all()
    assert not occluded_spheres(o, d, np.zeros((0, 3)), np.zeros(0), method=method).any()
    t, i = intersect_spheres(np.zeros((0, 3)), np.zeros((0, 3)), c, r, method=method)
    assert t.shape == (0,) and i.shape == (0,) and i.dtype == np.int64


def test_unknown_method_is_a_value_error():
    with pytest.raises(ValueError, match="method"):
        intersect_spheres(np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 3)), [1.0], method="x")


def test_large_ray_counts_in_many_chunks_match_brute_force():
    """300k arbitrary rays × 50 spheres (57 brute-force blocks, 10 grid chunks), and 100k rays
    from one point / along one direction (auto's bundle paths, in chunks too)."""
    rng = np.random.default_rng(13)
    n = 300_000
    c, r = overlapping_spheres(rng, 50, np.float32)
    o, d = random_rays(rng, n, np.float32, centers=c)
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    t, i = intersect_spheres(o, d, c, r)  # auto: the grid
    assert np.array_equal(t, tb) and np.array_equal(i, ib)
    assert (ib >= 0).mean() > 0.2
    assert np.array_equal(occluded_spheres(o, d, c, r), ib >= 0)
    o, d = shared_origin_rays(rng, [0.5, -30.0, 1.0], n // 3, np.float32)
    assert_matches_brute(o, d, c, r, "auto")
    o, d = parallel_rays(rng, [0.0, 1.0, 0.0], n // 3, np.float32, plane=True)
    assert_matches_brute(o, d, c, r, "auto", t_min=1.0, t_max=100.0)


# ---- the camera pixel grid (core.trace.intersect.trace_grid) ----------------------------

CAMERAS = {
    "outside": ([0.5, -30.0, 2.0], [0.0, 1.0, 0.05]),
    "inside-the-box": ([0.3, 0.2, 0.1], [0.2, 1.0, -0.3]),
    "looking-down": ([1.0, 2.0, 40.0], [0.01, 0.02, -1.0]),
    "dense": ([0.5, -30.0, 2.0], [0.0, 1.0, 0.05]),  # 2500 small spheres: long tile lists
}


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("camera", list(CAMERAS), ids=list(CAMERAS))
@pytest.mark.parametrize("per_pixel", [False, True], ids=["t-scalar", "t-per-pixel"])
def test_camera_grid_matches_brute_force_and_the_exact_roots(dtype, camera, per_pixel):
    """trace_grid's tiled pinhole path (its own arithmetic: per-tile polynomials) against brute
    force on the materialised rays and against mpmath: indices equal except where the ray is
    within test_intersect_accuracy's tangency margin of one of the two spheres, or one of their
    roots within the error bound of t_min / t_max; t within that file's bounds (COND_ULP ·
    conditioning, T_ULP when not grazing) of the exact root. Scalar or per-pixel intervals."""
    from reference import COND_ULP, T_ULP, ambiguous, conditioning, error_in_ulp, exact_pairs

    from core.trace.intersect import trace_grid
    from core.trace.raygrid import RayGrid

    rng = np.random.default_rng(15)
    if camera == "dense":
        c, r = overlapping_spheres(rng, 2500, dtype, rmin=0.05, rmax=0.6)
    else:
        c, r = overlapping_spheres(rng, 300, dtype)
    eye, fwd = (np.array(v) for v in CAMERAS[camera])
    right = np.cross(fwd, [0.0, 0.0, 1.0] if abs(fwd[2]) < 0.9 else [1.0, 0.0, 0.0])
    up = np.cross(right, fwd)
    w, h = 45, 29
    right *= 0.02 / np.linalg.norm(right)
    up *= 0.02 / np.linalg.norm(up)
    zero = np.zeros(3)
    grid = RayGrid(eye, zero, zero, fwd - w / 2 * right - h / 2 * up, right, up, w, h)
    t_min, t_max = 0.0, np.inf
    if per_pixel:
        t_min = rng.uniform(0, 3, h * w).astype(dtype)
        t_max = (t_min + rng.uniform(1, 60, h * w)).astype(dtype)
        t_max[rng.random(h * w) < 0.2] = np.inf
    t, i = trace_grid(grid, c, r, t_min, t_max)
    assert t.shape == (h, w) and t.dtype == dtype and i.dtype == np.int64
    t, i = t.ravel(), i.ravel()
    o, d = grid.rays()
    c64, r64 = c.astype(np.float64), r.astype(np.float64)
    tb, ib = intersect_spheres(o, d, c64, r64, t_min, t_max, method="brute")
    assert (ib >= 0).mean() > 0.3
    lo = np.broadcast_to(np.asarray(t_min, np.float64), t.shape)
    hi = np.broadcast_to(np.asarray(t_max, np.float64), t.shape)

    def excused(k, j):
        """Pixels k (with sphere j[k] >= 0) whose answer may flip under rounding."""
        ref = exact_pairs(o[k], d[k], c[j[k]], r[j[k]])
        tol = COND_ULP * conditioning(ref, r64[j[k]], dtype) * np.finfo(dtype).eps
        tol *= ref["scale"] / ref["dlen"]
        near = np.zeros(len(k), dtype=bool)
        for root in (ref["t0"], ref["t1"]):
            for bound in (lo[k], hi[k]):
                with np.errstate(invalid="ignore"):
                    near |= np.abs(root - bound) <= tol
        return k[ambiguous(ref, r64[j[k]], dtype) | near]

    differ = np.flatnonzero(i != ib)
    for j in (i, ib):  # a differing pixel must be excused for one of the two spheres
        differ = np.setdiff1d(differ, excused(differ[j[differ] >= 0], j))
    assert len(differ) == 0, (
        f"pixels {differ[:5]}: trace_grid {i[differ[:5]]} t={t[differ[:5]]}, "
        f"brute {ib[differ[:5]]} t={tb[differ[:5]]}"
    )
    hit = np.flatnonzero(i >= 0)
    ref = exact_pairs(o[hit], d[hit], c[i[hit]], r[i[hit]])
    ok = ~ambiguous(ref, r64[i[hit]], dtype)
    err = error_in_ulp(t[hit], ref, dtype)
    # (a hit on the far root, t_min having cut the near one, compares with t1)
    err_far = np.abs(t[hit] - ref["t1"]) * ref["dlen"] / (np.finfo(dtype).eps * ref["scale"])
    far = per_pixel & (ref["t0"] <= lo[hit])
    err = np.where(far, err_far, err)
    assert (err[ok] <= COND_ULP * conditioning(ref, r64[i[hit]], dtype)[ok]).all()
    plain = ok & (ref["half_chord"] >= 0.5 * r64[i[hit]])
    assert plain.sum() > 0.3 * len(hit) and err[plain].max() <= T_ULP


# ---- adversarial bundles ------------------------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
def test_nearly_shared_origins_and_directions_are_not_mistaken_for_bundles(dtype):
    """Origins (directions) differing from the first by 1 ulp in one ray: "auto" may not treat
    them as one bundle unless its answer still equals brute force exactly."""
    rng = np.random.default_rng(16)
    c, r = overlapping_spheres(rng, 200, dtype)
    o, d = shared_origin_rays(rng, [0.5, -25.0, 2.0], 2000, dtype)
    o[7] = np.nextafter(o[7], np.inf)
    o[8] = o[8] + 1e-3 * np.abs(o[8])
    assert_matches_brute(o, d, c, r, "auto")
    o, d = parallel_rays(rng, [0.1, 1.0, -0.2], 2000, dtype, plane=True)
    d[7] = np.nextafter(d[7], np.inf)
    d[8] = d[8] * [1, 1 + 1e-3, 1]
    assert_matches_brute(o, d, c, r, "auto")


@pytest.mark.parametrize("dtype", DTYPES)
def test_point_bundle_along_cube_map_edges_and_from_a_surface_point(dtype):
    """Directions exactly along the axes, the cube map's face edges and corners; the shared
    origin on a sphere's surface (shadow rays leaving a surface point, t_min = 1e-4), far from
    the scene, or with every sphere behind it."""
    rng = np.random.default_rng(17)
    c, r = overlapping_spheres(rng, 300, dtype)
    signs = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).reshape(3, -1).T
    special = signs[np.abs(signs).sum(axis=1) > 0].astype(np.float64)  # 26 directions
    surface = c[5].astype(np.float64) + r[5] * np.array([0.0, 0.6, 0.8])
    for eye in (surface, [0.0, 0.0, 0.0], [1e4, -2e4, 3e3], [0.0, 0.0, 80.0]):
        eye = np.asarray(eye, np.float64)
        o, d = shared_origin_rays(rng, eye, 3000, dtype)
        d[: len(special)] = special
        d[len(special) : 600] = (c[rng.integers(0, len(c), 600 - len(special))] - eye).astype(dtype)
        assert_matches_brute(o, d, c, r, ("point", "auto"), t_min=1e-4)
    behind = c.astype(np.float64) - [0, 0, 100.0]
    o, d = shared_origin_rays(rng, [0.0, 0.0, 0.0], 2000, dtype)
    d[:, 2] = np.abs(d[:, 2])  # all rays look up, all spheres are below
    assert_matches_brute(o, d, behind.astype(dtype), r, ("point", "auto"))
    assert (intersect_spheres(o, d, behind.astype(dtype), r, method="point")[1] == -1).all()


@pytest.mark.parametrize("dtype", DTYPES)
def test_parallel_bundle_with_widely_spread_origins_and_many_tiny_spheres(dtype):
    """Origins spread over ±1e4 across the beam, 1500 spheres of radius 1e-3..1e-1 in a 200 box;
    half the rays start at a point just before a sphere so that tiny spheres are hit."""
    rng = np.random.default_rng(18)
    c, r = overlapping_spheres(rng, 1500, dtype, box=100.0, rmin=1e-3, rmax=1e-1)
    direction = np.array([0.3, -0.4, 0.866])
    o, d = parallel_rays(rng, direction, 1600, dtype)
    o[:100] *= 700
    j = rng.integers(0, len(c), 800)
    o[800:] = (c[j] - 2 * direction + 0.7 * r[j, None] * rng.normal(size=(800, 3))).astype(dtype)
    assert_matches_brute(o, d, c, r, ("parallel", "auto", "grid"))
    assert (intersect_spheres(o, d, c, r)[1] >= 0).mean() > 0.3


def degenerate_scenes(rng):
    """Scenes that stretch a uniform grid or a binning: name -> (centers, radii), float64."""
    m = 60
    flat = rng.uniform(-10, 10, (m, 3))
    flat[:, 2] = 1.5  # all centres in one plane: zero extent along z
    line = np.zeros((m, 3))
    line[:, 0] = np.linspace(-20, 20, m)  # colinear
    spread = rng.uniform(-1e6, 1e6, (m, 3))
    spread[:20] = rng.uniform(-1, 1, (20, 3))  # a small cluster inside a huge, empty box
    return {
        "concentric": (np.zeros((m, 3)), np.linspace(0.1, 30, m)),
        "identical": (np.tile([1.0, -2.0, 0.5], (m, 1)), np.full(m, 2.0)),
        "flat": (flat, np.full(m, 0.7)),
        "colinear": (line, np.full(m, 0.4)),
        "spread": (spread, np.r_[np.full(20, 0.05), np.full(m - 20, 1e3)]),
    }


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("scene", ["concentric", "identical", "flat", "colinear", "spread"])
def test_degenerate_scenes_in_every_method(dtype, scene):
    rng = np.random.default_rng(19)
    c, r = (x.astype(dtype) for x in degenerate_scenes(rng)[scene])
    o, d = random_rays(rng, 1500, dtype, box=25.0, centers=c)
    assert_matches_brute(o, d, c, r, ("grid", "auto"))
    t_min, t_max = intervals(rng, len(o), dtype)
    assert_matches_brute(o, d, c, r, "grid", t_min=t_min, t_max=t_max)
    o, d = shared_origin_rays(rng, [0.3, -0.2, 40.0], 1500, dtype)
    d[:500] = (c[rng.integers(0, len(c), 500)] - o[:500]).astype(dtype)
    assert_matches_brute(o, d, c, r, ("point", "auto", "grid"))
    o, d = parallel_rays(rng, [0.0, 0.2, -1.0], 1500, dtype, plane=True)
    assert_matches_brute(o, d, c, r, ("parallel", "auto", "grid"), t_min=-100.0)


@pytest.mark.parametrize("method", METHODS)
def test_one_and_two_rays(method):
    """N = 1 (trivially one origin and one direction) and N = 2 in every method."""
    rng = np.random.default_rng(20)
    c, r = overlapping_spheres(rng, 40, np.float64)
    for o, d in (
        ([[0.0, -30, 0]], [[0.0, 1, 0]]),
        ([[0.0, -30, 0], [0.0, -30, 0]], [[0.0, 1, 0], [0.1, 1, 0.1]]),
        ([[0.0, -30, 0], [1.0, -30, 0]], [[0.0, 1, 0], [0.0, 1, 0]]),
        ([[0.0, 0, 0]], [[0.0, 0, 1]]),
    ):
        o, d = np.array(o), np.array(d)
        if method == "point" and not (o == o[0]).all():
            continue
        if method == "parallel" and not (d == d[0]).all():
            continue
        assert_matches_brute(o, d, c, r, method)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("sign", [1, -1], ids=["huge", "tiny"])
def test_strategies_on_scenes_at_the_ends_of_the_float_range(dtype, sign):
    """Scenes scaled by 2^±600 (float64) / 2^±70 (float32), where the solver switches to its
    overflow-safe formulas: every strategy still equals brute force."""
    rng = np.random.default_rng(21)
    s = 2.0 ** (sign * (600 if dtype == np.float64 else 70))
    c, r = overlapping_spheres(rng, 200, np.float64)
    c, r = (c * s).astype(dtype), (r * s).astype(dtype)
    o, d = random_rays(rng, 1500, np.float64, centers=c / s)
    assert_matches_brute((o * s).astype(dtype), d.astype(dtype), c, r, ("grid", "auto"))
    o, d = shared_origin_rays(rng, [0.5, -25.0, 2.0], 1500, np.float64)
    assert_matches_brute((o * s).astype(dtype), d.astype(dtype), c, r, ("point", "auto"))
    o, d = parallel_rays(rng, [0.1, 1.0, -0.2], 1500, np.float64, plane=True)
    assert_matches_brute((o * s).astype(dtype), d.astype(dtype), c, r, ("parallel", "auto"))
    assert (intersect_spheres((o * s).astype(dtype), d.astype(dtype), c, r)[1] >= 0).any()


@pytest.mark.parametrize("method", METHODS)
def test_mixed_dtypes_strided_and_integer_inputs(method):
    """float32 rays with float64 spheres promote to float64 and equal the all-float64 answer;
    float64 t bounds with float32 data keep float32; strided views, Fortran order and integer
    arrays are accepted and give the same answer as clean float64 copies."""
    rng = np.random.default_rng(22)
    c, r = overlapping_spheres(rng, 60, np.float64)
    if method == "parallel":
        o, d = parallel_rays(rng, [0.0, 1.0, 0.0], 800, np.float64, plane=True)
    else:
        o, d = shared_origin_rays(rng, [0.5, -25.0, 2.0], 800, np.float64)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    t, i = intersect_spheres(o32, d32, c, r, method=method)
    assert t.dtype == np.float64
    t64, i64 = intersect_spheres(o32.astype(np.float64), d32.astype(np.float64), c, r)
    assert np.array_equal(t, t64) and np.array_equal(i, i64)
    t_min, t_max = intervals(rng, len(o), np.float64, negative=False)
    c32, r32 = c.astype(np.float32), r.astype(np.float32)
    t, i = intersect_spheres(o32, d32, c32, r32, t_min, t_max, method=method)
    assert t.dtype == np.float32
    tb, ib = intersect_spheres(
        o32, d32, c32, r32, t_min.astype(np.float32), t_max.astype(np.float32), method="brute"
    )
    assert np.array_equal(t, tb) and np.array_equal(i, ib)
    wide = np.zeros((len(o), 6))
    wide[:, ::2] = o  # a strided view
    t, i = intersect_spheres(wide[:, ::2], np.asfortranarray(d), c, r, method=method)
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    assert np.array_equal(t, tb) and np.array_equal(i, ib)
    ci, ri = np.round(c).astype(np.int64), np.maximum(np.round(r), 1).astype(np.int32)
    t, i = intersect_spheres(o, d, ci, ri, method=method)
    tb, ib = intersect_spheres(o, d, ci.astype(float), ri.astype(float), method="brute")
    assert t.dtype == np.float64 and np.array_equal(t, tb) and np.array_equal(i, ib)


@pytest.mark.parametrize("dtype", DTYPES)
def test_narrow_windows_far_along_the_ray(dtype):
    """Rays from far outside the scene with a narrow (t_min, t_max) window around where they
    cross it: traversal and binning must start at t_min, not at the origin, and stop at t_max."""
    rng = np.random.default_rng(23)
    c, r = overlapping_spheres(rng, 400, dtype, rmin=0.05, rmax=4.0)
    n = 2000
    o = rng.uniform(-60, 60, (n, 3))
    target = rng.uniform(-10, 10, (n, 3))
    d = (target - o) * rng.uniform(0.01, 1, (n, 1))
    reach = np.linalg.norm(target - o, axis=1) / np.linalg.norm(d, axis=1)  # t at the target
    t_min = (reach * rng.uniform(0.5, 1.5, n)).astype(dtype)
    t_max = (t_min + reach * rng.uniform(0, 0.3, n)).astype(dtype)
    o, d = o.astype(dtype), d.astype(dtype)
    assert_matches_brute(o, d, c, r, ("grid", "auto"), t_min=t_min, t_max=t_max)
    eye = np.tile(o[0], (n, 1))
    assert_matches_brute(eye, d, c, r, ("point", "auto"), t_min=t_min, t_max=t_max)
    sun = np.tile(d[0], (n, 1))
    assert_matches_brute(o, sun, c, r, ("parallel", "auto"), t_min=t_min, t_max=t_max)
    assert (intersect_spheres(o, d, c, r, t_min, t_max)[1] >= 0).mean() > 0.1


@pytest.mark.parametrize("dtype", DTYPES)
def test_grid_near_ties_across_a_cell_boundary(dtype):
    """White-box (uses the grid's cell boundaries): a ray from far away (float32: 3e3..1e5;
    float64: 3e11..3e12) along +x hits two spheres whose poles lie 2e-6..5e-5 before and
    3e-5..5e-5 after a cell boundary x = b, i.e. within the rounding of t (ulp(t) is 2.4e-4 ..
    8e-3), so their computed t tie or swap. The smaller-index sphere is the one beyond the
    boundary (its box, padding included, is not in the first cell). The grid must not stop in
    the first cell on the other sphere's hit: brute force's answer is the contract (equal t:
    the smaller index).
    """
    from core.trace.grid import Grid

    rng = np.random.default_rng(0)
    bg_c, bg_r = rng.uniform(-10, 10, (17, 3)), np.ones(17)
    dists = [3e3, 1e4, 3e4, 1e5] if dtype == np.float32 else [3e11, 1e12, 3e12]
    grid = Grid.build(np.r_[np.zeros((2, 3)), bg_c].astype(dtype), np.r_[0.3, 0.3, bg_r])
    bad = []
    ties = 0
    for k in range(1, int(grid.res[0])):
        b = grid.lo[0] + k * grid.cell[0]  # a cell boundary x = b
        for dist in dists:
            for _ in range(25):
                y0, z0 = grid.lo[1:] + grid.cell[1:] * (rng.integers(0, grid.res[1:]) + 0.5)
                e1, e2 = rng.uniform(2e-6, 5e-5), rng.uniform(3e-5, 5e-5)
                beyond = [b + e2 + 0.3, y0, z0]  # index 0: pole (and box) beyond b
                before = [b - e1 + 0.3, y0, z0]  # index 1: pole before b, in the first cell
                c = np.vstack([beyond, before, bg_c]).astype(dtype)
                r = np.r_[0.3, 0.3, bg_r].astype(dtype)
                o = np.array([[b - dist, y0, z0]], dtype)
                d = np.array([[1, 0, 0]], dtype)
                tb, ib = intersect_spheres(o, d, c, r, method="brute")
                tg, ig = intersect_spheres(o, d, c, r, method="grid")
                ties += ib[0] == 0
                if not (ib[0] == ig[0] and tb[0] == tg[0]):
                    bad.append((o[0].tolist(), c[:2].tolist(), ib[0], tb[0], ig[0], tg[0]))
    assert ties > 20  # the construction really produces ties / swaps
    assert not bad, f"{len(bad)} cases, e.g. o, c[:2], brute (i, t), grid (i, t) = {bad[0]}"


@pytest.mark.parametrize("half", (0.0046, 0.05, 0.3))
def test_rays_within_a_cone_take_a_drifting_parallel_bundle_with_brute_force_answers(half):
    """from_cone (shadow rays towards a sun with an angle): brute force's t and index bit for
    bit, for directions within the cone, with and without t_max; a ray outside the cone sends
    the set down the usual paths (the same answers)."""
    from core.lights import cone_directions
    from core.trace.intersect import from_cone

    rng = np.random.default_rng(21)
    c, r = overlapping_spheres(rng, 600, np.float64)
    u = np.array([0.3, -0.2, 0.93]) / np.linalg.norm([0.3, -0.2, 0.93])
    n = 20000
    o = rng.uniform(-12, 12, (n, 3))
    d = cone_directions(u, np.cos(half), rng.random((n, 2))) * rng.uniform(0.5, 3, (n, 1))
    for t_max in (np.inf, rng.uniform(1, 20, n)):
        tb, ib = intersect_spheres(o, d, c, r, 0.0, t_max, method="brute")
        t, i = from_cone(o, d, c, r, 0.0, t_max, u, half * (1 + 1e-9), occlusion=False, workers=2)
        assert np.array_equal(i, ib) and np.array_equal(t, tb)
        blocked = from_cone(o, d, c, r, 0.0, t_max, u, half * (1 + 1e-9), occlusion=True)
        assert np.array_equal(blocked, ib >= 0)
    assert 0.1 < (ib >= 0).mean() < 0.9
    d[5] = -u  # outside the cone
    tb, ib = intersect_spheres(o, d, c, r, method="brute")
    t, i = from_cone(o, d, c, r, 0.0, np.inf, u, half, occlusion=False)
    assert np.array_equal(i, ib) and np.array_equal(t, tb)
