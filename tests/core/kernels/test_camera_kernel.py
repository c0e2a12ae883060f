"""The compiled camera kernel (core.kernels.camera_grid) against the numpy paths.

* Against brute force on the grid's materialised rays (core.trace.brute, the reference
  arithmetic of core.trace.roots): the same index at every pixel and the same t, bit for bit
  (0 ulp): the kernel evaluates exactly brute force's operations per pair.
* Against core.trace.intersect.trace_grid (the numpy camera path, its own per-tile
  arithmetic): the index equal except at pixels whose answer rounding decides (a ray within
  reference.TANGENCY_ULP of tangency to one of the two spheres, or a root that close to t_min /
  t_max), t within a relative 1e-12 (the bound that path's own tests hold it to).
* Through AnalyticBackend.nearest_grid: the same (t, primitive) as the backend's ``nearest`` on
  the materialised rays, ellipsoids merged, restricted views too.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from ray_scenes import log_uniform, overlapping_spheres  # noqa: E402
from reference import TANGENCY_ULP, ambiguous, eps_of, exact_pairs  # noqa: E402

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.kernels import loader  # noqa: E402
from core.kernels.camera_grid import trace_grid_compiled  # noqa: E402
from core.scene import Ellipsoids, Spheres  # noqa: E402
from core.trace.intersect import intersect_spheres, trace_grid  # noqa: E402
from core.trace.raygrid import RayGrid  # noqa: E402


def pinhole(eye, forward, width, height, pixel=0.02, up=(0.0, 0.0, 1.0)):
    """A pinhole RayGrid at eye looking along forward, pixel: the ray spacing at distance 1."""
    fwd = np.asarray(forward, float)
    right = np.cross(fwd, up)
    right *= pixel / np.linalg.norm(right)
    down = np.cross(fwd, right)
    down *= pixel / np.linalg.norm(down)
    d0 = fwd - (width - 1) / 2 * right - (height - 1) / 2 * down
    zero = np.zeros(3)
    return RayGrid(np.asarray(eye, float), zero, zero, d0, right, down, width, height)


def orthographic(corner, forward, width, height, pixel=0.3, up=(0.0, 0.0, 1.0)):
    """An orthographic RayGrid: origins from ``corner`` across the view, one direction."""
    fwd = np.asarray(forward, float)
    right = np.cross(fwd, up)
    right *= pixel / np.linalg.norm(right)
    down = np.cross(fwd, right)
    down *= pixel / np.linalg.norm(down)
    zero = np.zeros(3)
    return RayGrid(np.asarray(corner, float), right, down, fwd, zero, zero, width, height)


def brute(grid, c, r, t_min=0.0, t_max=np.inf):
    """(t, index) (H, W) of brute force on the materialised rays."""
    o, d = grid.rays()
    lo = np.ravel(t_min) if np.ndim(t_min) else t_min
    hi = np.ravel(t_max) if np.ndim(t_max) else t_max
    t, i = intersect_spheres(o, d, c, r, lo, hi, method="brute")
    return t.reshape(grid.height, grid.width), i.reshape(grid.height, grid.width)


def compiled(grid, c, r, t_min=0.0, t_max=np.inf, workers=None):
    out = trace_grid_compiled(grid, c, r, t_min, t_max, workers=workers)
    assert out is not None, "the kernel declined a grid it should trace"
    return out


def assert_exact(grid, c, r, t_min=0.0, t_max=np.inf, min_hits=0.2):
    """Kernel == brute force, bit for bit; returns the kernel's (t, index)."""
    t, i = compiled(grid, c, r, t_min, t_max)
    tb, ib = brute(grid, c, r, t_min, t_max)
    assert t.shape == (grid.height, grid.width) and t.dtype == np.float64
    assert i.dtype == np.int64
    assert (ib >= 0).mean() >= min_hits
    bad = np.flatnonzero((i != ib).ravel())
    assert len(bad) == 0, (
        f"pixels {bad[:5]}: kernel {i.ravel()[bad[:5]]} brute {ib.ravel()[bad[:5]]}"
    )
    assert np.array_equal(t, tb)
    return t, i


def excused(grid, c, r, pixels, index, t_min, t_max):
    """The pixels (with index[k] >= 0) whose answer may flip under rounding."""
    o, d = grid.rays()
    k = pixels[index[pixels] >= 0]
    j = index[k]
    ref = exact_pairs(o[k], d[k], c[j], r[j])
    tol = TANGENCY_ULP * eps_of(np.float64) * ref["scale"] / ref["dlen"]
    lo = np.broadcast_to(np.ravel(t_min), o[:, 0].shape)[k]
    hi = np.broadcast_to(np.ravel(t_max), o[:, 0].shape)[k]
    near = np.zeros(len(k), dtype=bool)
    for root in (ref["t0"], ref["t1"]):
        for bound in (lo, hi):
            with np.errstate(invalid="ignore"):
                near |= np.abs(root - bound) <= tol
    return k[ambiguous(ref, r[j], np.float64) | near]


def assert_like_numpy_path(grid, c, r, t_min=0.0, t_max=np.inf):
    """Kernel against trace_grid's tiled numpy path (see the module docstring)."""
    t, i = compiled(grid, c, r, t_min, t_max)
    tn, inp = trace_grid(grid, c, r, t_min, t_max)
    t, i, tn, inp = t.ravel(), i.ravel(), tn.ravel(), inp.ravel()
    differ = np.flatnonzero(i != inp)
    for index in (i, inp):
        differ = np.setdiff1d(differ, excused(grid, c, r, differ, index, t_min, t_max))
    assert len(differ) == 0, f"pixels {differ[:5]}: kernel {i[differ[:5]]} numpy {inp[differ[:5]]}"
    same = (i == inp) & (i >= 0)
    assert np.allclose(t[same], tn[same], rtol=1e-12, atol=0)
    assert np.isinf(t[i < 0]).all()


CAMERAS = {  # eye, forward: from test_intersect_strategies' camera grids
    "outside": ([0.5, -30.0, 2.0], [0.0, 1.0, 0.05]),
    "inside-the-box": ([0.3, 0.2, 0.1], [0.2, 1.0, -0.3]),
    "looking-down": ([1.0, 2.0, 40.0], [0.01, 0.02, -1.0]),
}


@pytest.mark.parametrize("camera", list(CAMERAS), ids=list(CAMERAS))
@pytest.mark.parametrize("per_pixel", [False, True], ids=["t-scalar", "t-per-pixel"])
def test_pinhole_matches_brute_force_and_the_numpy_path(camera, per_pixel):
    rng = np.random.default_rng(15)
    c, r = overlapping_spheres(rng, 300, np.float64)  # duplicates and nested spheres included
    w, h = 45, 29
    grid = pinhole(
        *CAMERAS[camera], w, h, up=(1.0, 0, 0) if camera == "looking-down" else (0, 0, 1)
    )
    t_min, t_max = 0.0, np.inf
    if per_pixel:
        t_min = rng.uniform(0, 3, (h, w))
        t_max = t_min + rng.uniform(1, 60, (h, w))
        t_max[rng.random((h, w)) < 0.2] = np.inf
    assert_exact(grid, c, r, t_min, t_max)
    assert_like_numpy_path(grid, c, r, t_min, t_max)


def test_dense_scene_long_tile_lists():
    rng = np.random.default_rng(16)
    c, r = overlapping_spheres(rng, 2500, np.float64, rmin=0.05, rmax=0.6)
    grid = pinhole([0.5, -30.0, 2.0], [0.0, 1.0, 0.05], 120, 70, pixel=0.01)
    assert_exact(grid, c, r)
    assert_like_numpy_path(grid, c, r)


def test_eye_inside_spheres_and_spheres_across_the_camera_plane():
    rng = np.random.default_rng(4)
    c = rng.uniform(-10, 10, (300, 3))
    r = rng.uniform(0.1, 1.5, 300)
    # The eye sits inside spheres 300 and 301; 302 straddles the plane through the eye; 303 is
    # behind the camera.
    eye = np.array([0.3, -0.2, 0.1])
    c = np.vstack([c, [eye, [1.0, -0.5, 0.0], [-3.0, -1.0, 0.0], [-20.0, -12.0, -2.0]]])
    r = np.concatenate([r, [0.5, 2.0, 2.5, 3.0]])
    grid = pinhole(eye, [5.0, 3.2, 0.9], 70, 45, pixel=0.04)
    t, i = assert_exact(grid, c, r)
    assert (i == 300).all()  # every ray leaves through the far side of the sphere around it
    assert_like_numpy_path(grid, c, r)
    keep = np.r_[0:300, 301:304]  # without it: the straddling and eye-holding spheres are seen
    t, i = assert_exact(grid, c[keep], r[keep])
    seen = set(np.unique(i).tolist())
    assert 300 in seen and 302 not in seen  # the other sphere around the eye; not the one behind


def test_clip_start_cuts_spheres_and_clip_end_drops_them():
    rng = np.random.default_rng(7)
    c = rng.uniform(-6, 6, (400, 3))
    r = rng.uniform(0.3, 2.0, 400)
    grid = pinhole([0.0, -12.0, 0.5], [0.0, 1.0, 0.0], 64, 40, pixel=0.03)
    for t_min, t_max in [(9.0, np.inf), (11.5, 14.0), (0.5, 8.0)]:
        t, i = assert_exact(grid, c, r, t_min, t_max, min_hits=0.05)
        hit = i >= 0
        assert (t[hit] > t_min).all() and (t[hit] < t_max).all()
        assert_like_numpy_path(grid, c, r, t_min, t_max)


def test_orthographic_grid_with_spheres_behind_and_across_its_plane():
    rng = np.random.default_rng(8)
    c = rng.uniform(-8, 8, (500, 3))
    r = log_uniform(rng, 0.05, 3.0, 500)
    # origins on the plane y = -4, through the scene: some spheres lie behind, some across it
    grid = orthographic([-9.0, -4.0, 6.0], [0.05, 1.0, -0.1], 60, 44)
    t, i = assert_exact(grid, c, r)
    tb, ib = trace_grid(grid, c, r)  # the numpy path traces materialised rays: bit for bit too
    assert np.array_equal(i, ib) and np.array_equal(t, tb)
    n = grid.width * grid.height
    t_min = rng.uniform(0, 5, n)
    assert_exact(grid, c, r, t_min, t_min + 10, min_hits=0.05)


def test_radii_from_tiny_to_huge_and_far_spheres():
    rng = np.random.default_rng(9)
    c = rng.uniform(-10, 10, (300, 3))
    r = log_uniform(rng, 1e-4, 1e3, 300)
    r[:150] = log_uniform(rng, 1e-4, 1e-1, 150)
    grid = pinhole([0.0, -2000.0, 0.0], [0.0, 1.0, 0.0], 50, 40, pixel=0.0002)
    assert_exact(grid, c, r, min_hits=0.0)
    # radius 1e3 seen from 0.01 above its surface; radius 0.1 at distance 1e7
    big = np.array([[0.0, 0.0, -1000.0], [0.0, 1e7, 0.0]])
    grid = pinhole([0.0, 0.0, 0.01], [0.0, 1.0, -0.05], 64, 48, pixel=0.02)
    assert_exact(grid, big, np.array([1000.0, 0.1]), min_hits=0.3)
    grid = pinhole([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 33, 21, pixel=0.1 / 1e7 / 8)
    t, i = assert_exact(grid, big[1:], np.array([0.1]), min_hits=0.2)
    assert np.allclose(t[i >= 0].min(), 1e7 - 0.1, rtol=1e-15)


def test_outside_the_safe_range_the_kernel_declines():
    grid = pinhole([0.0, -10.0, 0.0], [0.0, 1.0, 0.0], 16, 8)
    c, r = np.array([[0.0, 0.0, 0.0]]), np.array([1e-300])  # numpy's scaled formulas
    assert trace_grid_compiled(grid, c, r) is None
    assert trace_grid_compiled(grid, np.array([[0.0, 0, 0]]), np.array([1.0]), -1.0) is None
    assert trace_grid_compiled(grid, c.astype(np.float32), r.astype(np.float32)) is None
    tilted = RayGrid(
        grid.origin, grid.direction_dx, grid.origin_dy, grid.direction, grid.direction_dx,
        grid.direction_dy, 16, 8,
    )  # fmt: skip
    assert trace_grid_compiled(tilted, np.array([[0.0, 0, 0]]), np.array([1.0])) is None


def test_same_pixels_for_any_number_of_workers_and_ties_to_the_smaller_index():
    rng = np.random.default_rng(6)
    c = rng.uniform(-6, 6, (500, 3))
    r = rng.uniform(0.1, 1.5, 500)
    c, r = np.vstack([c, c[:50]]), np.concatenate([r, r[:50]])  # duplicates: equal t
    grid = pinhole([2.0, -30.0, 4.0], [-0.06, 1.0, -0.13], 90, 50, pixel=0.006)
    one = compiled(grid, c, r, workers=1)
    assert one[1].max() < 500 and (one[1] >= 0).mean() > 0.3  # duplicates never win
    for w in (2, 3):
        other = compiled(grid, c, r, workers=w)
        assert np.array_equal(one[0], other[0]) and np.array_equal(one[1], other[1])


def test_calls_from_several_threads_at_once():
    rng = np.random.default_rng(10)
    c = rng.uniform(-6, 6, (300, 3))
    r = rng.uniform(0.1, 1.5, 300)
    grids = [pinhole([x, -25.0, 1.0], [0.0, 1.0, 0.0], 48, 32) for x in (-2.0, 0.0, 2.0, 4.0)]
    serial = [compiled(g, c, r, workers=1) for g in grids]
    results = [None] * len(grids)

    def work(k):
        results[k] = compiled(grids[k], c, r, workers=2)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(grids))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for (ts, i_s), (tt, it) in zip(serial, results, strict=True):
        assert np.array_equal(ts, tt) and np.array_equal(i_s, it)


def test_backend_nearest_grid_equals_its_rays_with_ellipsoids_and_restricted_views(monkeypatch):
    rng = np.random.default_rng(11)
    m = 200
    spheres = Spheres(centers=rng.uniform(-6, 6, (m, 3)), radii=rng.uniform(0.2, 1.2, m))
    mats = np.tile(np.eye(4), (5, 1, 1))
    mats[:, :3, :3] = np.diag([1.5, 0.5, 0.8])
    mats[:, :3, 3] = rng.uniform(-5, 5, (5, 3))
    backend = AnalyticBackend(spheres, Ellipsoids(matrices=mats))
    grid = pinhole([0.0, -20.0, 1.0], [0.0, 1.0, -0.02], 60, 40, pixel=0.012)
    o, d = grid.rays()
    n = len(o)
    seen = np.unique(backend.nearest(o, d, 0.1, 1e4).primitive)
    culled = np.union1d(seen[(seen >= 0) & (seen < m)], np.arange(0, m, 3))  # a valid hint
    for view in (backend, backend.restricted(culled)):
        hits = view.nearest_grid(grid, 0.1, 1e4)
        ref = view.nearest(o, d, np.full(n, 0.1), np.full(n, 1e4))
        assert np.array_equal(hits.primitive, ref.primitive)
        assert np.array_equal(hits.t, ref.t)
        assert (hits.primitive >= m).any() and (hits.primitive >= 0).mean() > 0.2
    on = backend.nearest_grid(grid, 0.1, 1e4)
    monkeypatch.setenv(loader.MODE_VARIABLE, "off")  # the numpy path: equal but at rounding
    off = backend.nearest_grid(grid, 0.1, 1e4)
    assert (off.primitive != on.primitive).mean() < 1e-3


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 60),
    scale=st.sampled_from([1e-3, 1.0, 1e4]),
    ortho=st.booleans(),
    t_min=st.sampled_from([0.0, 0.5, 3.0]),
)
def test_random_scenes_match_brute_force(seed, m, scale, ortho, t_min):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-5, 5, (m, 3)) * scale
    r = log_uniform(rng, 0.05, 4.0, m) * scale
    fwd = rng.normal(size=3)
    w, h = int(rng.integers(1, 40)), int(rng.integers(1, 30))
    if ortho:
        grid = orthographic(-fwd * 8 * scale, fwd, w, h, pixel=0.4 * scale)
    else:
        grid = pinhole(
            rng.uniform(-7, 7, 3) * scale, fwd, w, h, pixel=float(rng.uniform(0.005, 0.1))
        )
    assert_exact(grid, c, r, t_min * scale, np.inf, min_hits=0.0)
