"""The compiled grid traversal (core.kernels.grid_traverse) against brute force and numpy.

Arbitrary rays (their own origins and directions: world light, AO, random rays) walk the
uniform grid in the kernel. Its answers must be brute force's, bit for bit: the same index for
every ray and the same t (0 ulp), and occlusion exactly where brute force finds a hit; and the
numpy traversal of the same grid (kernels switched off) must agree with both.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from ray_scenes import intervals, log_uniform, overlapping_spheres  # noqa: E402

from core.kernels import grid_traverse, loader  # noqa: E402
from core.kernels.grid_traverse import traverse_compiled  # noqa: E402
from core.trace.grid import Grid  # noqa: E402
from core.trace.intersect import from_grid, intersect_spheres, occluded_spheres  # noqa: E402
from core.trace.rays import prepare  # noqa: E402


def random_rays(rng, n, box=12.0):
    """n rays from points in and around the box in random directions of lengths 1e-2..1e2, a
    tenth of them along an axis or in an axis plane (zero components: the DDA's inf steps)."""
    o = rng.uniform(-box, box, (n, 3))
    d = rng.normal(size=(n, 3)) * log_uniform(rng, 1e-2, 1e2, n)[:, None]
    k = n // 20
    d[:k, 1:] = 0.0  # along x
    d[k : 2 * k, 2] = 0.0  # in the xy plane
    return o, d


def compiled(o, d, c, r, t_min, t_max, occlusion, workers=None):
    """The kernel's answer through a grid of its own, asserting that it applied."""
    rays, c, r = prepare(o, d, c, r, t_min, t_max)
    grid = Grid.build(c, r)
    if occlusion:
        blocked = np.zeros(len(rays), dtype=bool)
        assert traverse_compiled(grid, rays, c, r, None, None, blocked, workers)
        return blocked
    t = np.full(len(rays), np.inf)
    index = np.full(len(rays), -1, dtype=np.int64)
    assert traverse_compiled(grid, rays, c, r, t, index, None, workers)
    return t, index


def numpy_grid(o, d, c, r, t_min, t_max, occlusion):
    loader.switch_off(True)
    try:
        f = occluded_spheres if occlusion else intersect_spheres
        return f(o, d, c, r, t_min, t_max, method="grid")
    finally:
        loader.switch_off(False)


def brute(o, d, c, r, t_min, t_max):
    return intersect_spheres(o, d, c, r, t_min, t_max, method="brute")


def assert_same(o, d, c, r, t_min, t_max, min_hits=0.1):
    """Kernel == brute force == numpy grid, nearest and occlusion, bit for bit."""
    tb, ib = brute(o, d, c, r, t_min, t_max)
    assert (ib >= 0).mean() >= min_hits  # the test exercises hits
    t, i = compiled(o, d, c, r, t_min, t_max, occlusion=False)
    np.testing.assert_array_equal(i, ib)
    np.testing.assert_array_equal(t, tb)
    np.testing.assert_array_equal(compiled(o, d, c, r, t_min, t_max, occlusion=True), ib >= 0)
    tn, inn = numpy_grid(o, d, c, r, t_min, t_max, occlusion=False)
    np.testing.assert_array_equal(inn, ib)
    np.testing.assert_array_equal(tn, tb)
    np.testing.assert_array_equal(numpy_grid(o, d, c, r, t_min, t_max, True), ib >= 0)


def test_random_rays_through_overlapping_spheres():
    """Overlapping, nested and duplicated spheres (ties: the smaller index), rays from inside
    and outside them, per-ray intervals (some behind the origin, some empty)."""
    rng = np.random.default_rng(11)
    c, r = overlapping_spheres(rng, 3000, np.float64)
    o, d = random_rays(rng, 30_000)
    t_min, t_max = intervals(rng, len(o), np.float64)
    assert_same(o, d, c, r, t_min, t_max)


def test_scalar_intervals_and_big_spheres():
    """Spheres much larger than the rest (tested by every ray, outside the cells) and one
    interval for all rays."""
    rng = np.random.default_rng(12)
    c = rng.uniform(-10, 10, (2000, 3))
    r = rng.uniform(0.05, 0.3, 2000)
    r[[5, 700, 1999]] = (6.0, 9.0, 6.0)  # > BIG_RADIUS × the median
    c[1999] = c[5]  # and a duplicate of one of them
    o, d = random_rays(rng, 20_000)
    assert_same(o, d, c, r, 0.0, np.inf)
    assert_same(o, d, c, r, 0.5, 20.0)


def test_origins_inside_spheres_hit_the_far_side():
    rng = np.random.default_rng(13)
    c = rng.uniform(-5, 5, (200, 3))
    r = np.full(200, 0.4)
    o = c[:100] + rng.uniform(-0.2, 0.2, (100, 3))
    d = rng.normal(size=(100, 3))
    t, i = compiled(o, d, c, r, 0.0, np.inf, occlusion=False)
    tb, ib = brute(o, d, c, r, 0.0, np.inf)
    np.testing.assert_array_equal(i, ib)
    np.testing.assert_array_equal(t, tb)
    assert (i >= 0).all()


def test_invalid_rays_miss():
    """NaN origins, zero or infinite directions and empty intervals miss, in both queries."""
    rng = np.random.default_rng(14)
    c = rng.uniform(-5, 5, (100, 3))
    r = np.full(100, 1.0)
    o = np.zeros((5, 3))
    d = np.ones((5, 3))
    o[0, 1] = np.nan
    d[1] = 0.0
    d[2, 0] = np.inf
    t_min = np.array([0.0, 0.0, 0.0, 3.0, 0.0])
    t_max = np.array([np.inf, np.inf, np.inf, 3.0, np.nan])
    t, i = compiled(o, d, c, r, t_min, t_max, occlusion=False)
    assert (i == -1).all() and np.isinf(t).all()
    assert not compiled(o, d, c, r, t_min, t_max, occlusion=True).any()


def test_rays_along_grid_faces():
    """Rays that start on the grid's cell faces and run along them (0·inf in the slab test)."""
    c = np.array(
        [[float(x), float(y), float(z)] for x in range(6) for y in range(6) for z in range(6)]
    )
    r = np.full(len(c), 0.3)
    grid = Grid.build(c, r)
    face = grid.lo + grid.cell * 2  # a cell corner
    o = np.array([face, face, face, grid.lo, grid.lo + grid.cell * grid.res])
    d = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0], [1.0, 0, 0], [-1.0, -1.0, 0]])
    tb, ib = brute(o, d, c, r, 0.0, np.inf)
    rays, cc, rr = prepare(o, d, c, r, 0.0, np.inf)
    t = np.full(len(o), np.inf)
    i = np.full(len(o), -1, dtype=np.int64)
    assert traverse_compiled(grid, rays, cc, rr, t, i, None)
    np.testing.assert_array_equal(i, ib)
    np.testing.assert_array_equal(t, tb)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(17, 400),
    box=st.floats(0.5, 1e4),
    rmax=st.floats(0.01, 2.0),
)
def test_property_random_scenes(seed, m, box, rmax):
    """Any scene size, scale and sphere density: the kernel is brute force."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-box, box, (m, 3))
    r = log_uniform(rng, rmax * box / 100, rmax * box / 10, m)
    o, d = random_rays(rng, 500, box=1.2 * box)
    t_min, t_max = intervals(rng, len(o), np.float64)
    t_min, t_max = t_min * box, t_max * box
    tb, ib = brute(o, d, c, r, t_min, t_max)
    t, i = compiled(o, d, c, r, t_min, t_max, occlusion=False)
    np.testing.assert_array_equal(i, ib)
    np.testing.assert_array_equal(t, tb)
    np.testing.assert_array_equal(compiled(o, d, c, r, t_min, t_max, True), ib >= 0)


def test_any_number_of_workers_gives_the_same_answer():
    rng = np.random.default_rng(15)
    c, r = overlapping_spheres(rng, 1000, np.float64)
    o, d = random_rays(rng, 40_000)
    one = compiled(o, d, c, r, 0.0, np.inf, occlusion=False, workers=1)
    three = compiled(o, d, c, r, 0.0, np.inf, occlusion=False, workers=3)
    np.testing.assert_array_equal(one[0], three[0])
    np.testing.assert_array_equal(one[1], three[1])


def test_declines_what_it_does_not_trace():
    """float32 data, data outside the unscaled formulas' safe range, kernels switched off:
    False and nothing written (the numpy path answers)."""
    rng = np.random.default_rng(16)
    c = rng.uniform(-5, 5, (100, 3))
    r = np.full(100, 0.5)
    o, d = random_rays(rng, 50)
    cases = [
        prepare(*(a.astype(np.float32) for a in (o, d, c, r)), 0.0, 1.0),
        prepare(o, d, c, np.full(100, 1e-200), 0.0, np.inf),  # scaled formulas
    ]
    for rays, cc, rr in cases:
        t = np.full(len(rays), np.inf, dtype=rays.origins.dtype)
        i = np.full(len(rays), -1, dtype=np.int64)
        assert not traverse_compiled(Grid.build(cc, rr), rays, cc, rr, t, i, None)
        assert np.isinf(t).all() and (i == -1).all()
    rays, cc, rr = prepare(o, d, c, r, 0.0, np.inf)
    loader.switch_off(True)
    try:
        blocked = np.zeros(len(rays), dtype=bool)
        assert not traverse_compiled(Grid.build(cc, rr), rays, cc, rr, None, None, blocked)
    finally:
        loader.switch_off(False)


def test_kept_grid_answers_as_a_fresh_one():
    """core.trace.intersect.from_grid with a grid built once equals intersect_spheres."""
    rng = np.random.default_rng(17)
    c, r = overlapping_spheres(rng, 500, np.float64)
    grid = Grid.build(c, r)
    for _ in range(3):
        o, d = random_rays(rng, 5000)
        t_min, t_max = intervals(rng, len(o), np.float64)
        tk, ik = from_grid(grid, o, d, c, r, t_min, t_max, occlusion=False)
        tb, ib = brute(o, d, c, r, t_min, t_max)
        np.testing.assert_array_equal(ik, ib)
        np.testing.assert_array_equal(tk, tb)
        blocked = from_grid(grid, o, d, c, r, t_min, t_max, occlusion=True)
        np.testing.assert_array_equal(blocked, ib >= 0)


def test_equal_hits_go_to_the_smaller_index():
    """A big sphere (tested by every ray, before the cells) and a small one inside it touching
    it where the ray enters: both roots are exactly 12, and the smaller index must win."""
    rng = np.random.default_rng(18)
    c = np.concatenate([rng.uniform(-6, 6, (60, 3)), [[0.0, 0.0, 7.5], [0.0, 0.0, 0.0]]])
    r = np.concatenate([np.full(60, 0.3), [0.5, 8.0]])
    order = np.array([61, *range(3), 60, *range(3, 60)])  # the small one at index 4
    c, r = c[order][::-1].copy(), r[order][::-1].copy()  # big at 61, small at 57
    o = np.array([[0.0, 0.0, 20.0]])
    d = np.array([[0.0, 0.0, -1.0]])
    t, i = compiled(o, d, c, r, 0.0, np.inf, occlusion=False)
    tb, ib = brute(o, d, c, r, 0.0, np.inf)
    assert tb[0] == 12.0 and ib[0] == 57
    assert (t[0], i[0]) == (12.0, 57)


def test_many_rays_walk_in_z_order_with_the_same_answers(monkeypatch):
    """From SORTED_RAYS rays on, over a grid that outgrows the caches, the kernel walks them in
    the Z-order of their origins (a stable permutation of all rays, non-finite origins
    included); every answer stays brute force's."""
    rng = np.random.default_rng(11)
    n = grid_traverse.SORTED_RAYS + 3001
    o, d = random_rays(rng, n)
    o[:3, 0] = [np.nan, np.inf, -np.inf]  # clipped into the order; they never hit
    c = rng.uniform(-12, 12, (600, 3))
    r = rng.uniform(0.2, 1.5, 600)
    assert_same(o, d, c, r, 0.0, np.inf, min_hits=0.3)
    grid = Grid.build(c, r)
    assert grid_traverse.grid_bytes(grid) < grid_traverse.SORTED_BYTES  # small: not sorted
    assert len(grid_traverse.ray_order(loader.kernels(), grid, np.ascontiguousarray(o), n, 2)) == 0
    monkeypatch.setattr(grid_traverse, "SORTED_BYTES", 0)  # as if the grid outgrew the caches
    assert_same(o, d, c, r, 0.0, np.inf, min_hits=0.3)
    order = grid_traverse.ray_order(loader.kernels(), grid, np.ascontiguousarray(o), n, 2)
    np.testing.assert_array_equal(np.sort(order), np.arange(n))
    assert not np.array_equal(order, np.arange(n))  # an order of its own
    assert len(grid_traverse.ray_order(loader.kernels(), grid, o[:100], 100, 2)) == 0
    same = np.repeat(o[:1], n, axis=0)  # one origin for all (camera rays): the order kept
    kept = grid_traverse.ray_order(loader.kernels(), grid, same, n, 2)
    np.testing.assert_array_equal(kept, np.arange(n))


@pytest.mark.parametrize("bits", [30, 17, 8, 3])
def test_the_z_order_is_numpys_stable_sort(bits):
    """key_order (a radix sort that skips passes whose digit all keys share) gives the order of
    np.argsort(kind="stable"): ties keep their rays' order."""
    rng = np.random.default_rng(bits)
    kern = loader.kernels().grid
    for n in (0, 1, 7, 5000, 300_000):
        keys = rng.integers(0, 1 << bits, n).astype(np.int64)
        keys[::5] = keys[:1] if n else keys[::5]  # many ties
        order = np.empty(n, np.int64)
        kern.key_order(keys, order)
        np.testing.assert_array_equal(order, np.argsort(keys, kind="stable"))
