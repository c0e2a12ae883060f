"""trace_grid's tiled pinhole path (core.trace.bundle) against brute force on the materialised
rays."""

import numpy as np
import pytest

from core.trace.bundle import TILE_H, TILE_W
from core.trace.intersect import intersect_spheres, trace_grid
from core.trace.raygrid import RayGrid


def pinhole(eye, target, width, height, fov=0.8):
    """A pinhole RayGrid at eye looking at target (+Z up), rays through pixel centres."""
    eye = np.asarray(eye, float)
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    px = 2 * np.tan(fov / 2) / width
    d0 = fwd - right * px * (width / 2 - 0.5) + up * px * (height / 2 - 0.5)
    return RayGrid(eye, np.zeros(3), np.zeros(3), d0, right * px, -up * px, width, height)


def brute(grid, centers, radii, t_min=0.0, t_max=np.inf):
    o, d = grid.rays()
    dtype = np.asarray(centers).dtype
    t, i = intersect_spheres(
        o.astype(dtype), d.astype(dtype), centers, radii, t_min, t_max, method="brute"
    )
    return t.reshape(grid.height, grid.width), i.reshape(grid.height, grid.width)


def random_spheres(rng, m, box=10.0):
    return rng.uniform(-box, box, (m, 3)), rng.uniform(0.1, 1.5, m)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_matches_brute_force_on_an_odd_sized_view(dtype):
    rng = np.random.default_rng(3)
    c, r = random_spheres(rng, 400)
    # Width and height not multiples of the tile, camera outside the box.
    grid = pinhole([4, -35, 9], [0, 0, 0], 8 * TILE_W + 5, 5 * TILE_H + 3)
    c, r = c.astype(dtype), r.astype(dtype)
    t, i = trace_grid(grid, c, r)
    tb, ib = brute(grid, c, r)
    assert t.dtype == dtype and i.dtype == np.int64 and t.shape == (grid.height, grid.width)
    assert (ib >= 0).mean() > 0.3  # a real test: many pixels hit
    assert np.array_equal(i, ib)
    hit = ib >= 0
    rel = np.abs(t[hit] - tb[hit]) / tb[hit]
    assert rel.max() < (5e-6 if dtype == np.float32 else 1e-12)
    assert np.isinf(t[~hit]).all()


def test_eye_inside_spheres_and_spheres_across_the_camera_plane():
    rng = np.random.default_rng(4)
    c, r = random_spheres(rng, 300)
    grid = pinhole([0.3, -0.2, 0.1], [5, 3, 1], 70, 45, fov=1.6)
    # The eye sits inside spheres 300 and 301; 302 straddles the plane through the eye.
    c = np.vstack([c, [[0.3, -0.2, 0.1], [1.0, -0.5, 0.0], [-3.0, -1.0, 0.0]]])
    r = np.concatenate([r, [0.5, 2.0, 2.5]])
    t, i = trace_grid(grid, c, r)
    tb, ib = brute(grid, c, r)
    assert np.array_equal(i, ib)
    assert np.allclose(t, tb, rtol=1e-12)
    # Every ray leaves through the far side of the small sphere around the eye, at distance r.
    assert (ib == 300).all()
    _, d = grid.rays()
    assert np.allclose(t.ravel() * np.linalg.norm(d, axis=1), 0.5, rtol=1e-12)
    # Without it, the straddling and eye-holding spheres still match brute force.
    t, i = trace_grid(grid, c[:300].tolist() + c[301:].tolist(), np.delete(r, 300))
    tb, ib = brute(grid, np.delete(c, 300, axis=0), np.delete(r, 300))
    assert np.array_equal(i, ib) and np.allclose(t, tb, rtol=1e-12)
    assert {300, 301} & set(np.unique(ib).tolist())  # old 301, 302 are seen


def test_interval_bounds_scalar_and_per_pixel():
    rng = np.random.default_rng(5)
    c, r = random_spheres(rng, 300)
    grid = pinhole([0, -40, 3], [0, 0, 0], 60, 40)
    n = grid.width * grid.height
    for t_min, t_max in [
        (2.0, 45.0),
        (rng.uniform(25, 40, n), np.inf),
        (0.0, rng.uniform(30, 60, n)),
        (rng.uniform(0, 35, (grid.height, grid.width)), 50.0),
    ]:
        t, i = trace_grid(grid, c, r, t_min, t_max)
        tb, ib = brute(
            grid,
            c,
            r,
            np.ravel(t_min) if np.ndim(t_min) else t_min,
            np.ravel(t_max) if np.ndim(t_max) else t_max,
        )
        assert np.array_equal(i, ib)
        assert np.allclose(t, tb, rtol=1e-12)


def test_same_pixels_for_any_number_of_workers_and_overlapping_ties():
    rng = np.random.default_rng(6)
    c, r = random_spheres(rng, 500, box=6.0)
    c = np.vstack([c, c[:50]])  # exact duplicates: equal t, the smaller index must win
    r = np.concatenate([r, r[:50]])
    grid = pinhole([2, -30, 4], [0, 0, 0], 90, 50)
    one = trace_grid(grid, c, r, workers=1)
    for w in (2, 3):
        other = trace_grid(grid, c, r, workers=w)
        assert np.array_equal(one[0], other[0]) and np.array_equal(one[1], other[1])
    assert one[1].max() < 500  # duplicates never win
    tb, ib = brute(grid, c, r)
    assert np.array_equal(one[1], ib)


def test_empty_scene_and_orthographic_grid():
    grid = pinhole([0, -10, 0], [0, 0, 0], 20, 10)
    t, i = trace_grid(grid, np.zeros((0, 3)), np.zeros(0))
    assert np.isinf(t).all() and (i == -1).all() and t.shape == (10, 20)
    ortho = RayGrid(
        np.array([-2.0, -10, 1]),
        np.array([0.2, 0, 0]),
        np.array([0, 0, -0.2]),
        np.array([0, 1.0, 0]),
        np.zeros(3),
        np.zeros(3),
        20,
        10,
    )
    c, r = np.array([[0.0, 0, 0]]), np.array([1.0])
    t, i = trace_grid(ortho, c, r)
    tb, ib = brute(ortho, c, r)
    assert np.array_equal(i, ib) and (ib >= 0).any() and np.allclose(t, tb)


def test_bad_spheres_raise():
    grid = pinhole([0, -10, 0], [0, 0, 0], 8, 8)
    with pytest.raises(ValueError, match="sphere 0"):
        trace_grid(grid, np.zeros((1, 3)), np.array([-1.0]))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_dense_tiles_with_long_runs_and_duplicates(dtype):
    """Hundreds of spheres per tile (the long-run reduction) and exact duplicates (ties)."""
    rng = np.random.default_rng(9)
    c, r = rng.uniform(-3, 3, (3000, 3)), rng.uniform(0.05, 0.3, 3000)
    c, r = np.vstack([c, c[:300]]), np.r_[r, r[:300]]
    grid = pinhole([0, -30, 0], [0, 0, 0], 96, 64, fov=0.3)
    c, r = c.astype(dtype), r.astype(dtype)
    t, i = trace_grid(grid, c, r)
    tb, ib = brute(grid, c, r)
    assert np.array_equal(i, ib) and i.max() < 3000  # a duplicate never beats its original
    hit = ib >= 0
    assert hit.mean() > 0.5
    assert np.allclose(t[hit], tb[hit], rtol=5e-6 if dtype == np.float32 else 1e-12)
