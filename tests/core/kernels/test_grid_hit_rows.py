"""The compiled hit record of camera grids (core.kernels.grid_hit_rows) against numpy's.

* Against AnalyticBackend._hits on the same (t, primitive) (the compiled hit rows declined):
  the full Hits (t, primitive, object, position, normal) bit for bit (0 ulp): the kernel
  evaluates exactly _hits' operations per hit, on grid_rays' rays.
* Against the numpy path end to end (ANALYTIC_SPHERES_KERNELS=off, core.trace.intersect's
  tiled camera path): the primitive and object equal except at pixels whose answer rounding
  decides (test_camera_kernel.excused), t within a relative 1e-12 there, and the positions and
  normals of those pixels within POSITION_ULP ulp of the scene's scale and NORMAL_ULP ulp of 1
  (what that t rounding moves a hit point by).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from ray_scenes import log_uniform, overlapping_spheres  # noqa: E402
from test_camera_kernel import CAMERAS, excused, orthographic, pinhole  # noqa: E402

from core.backends import analytic  # noqa: E402
from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.kernels import loader  # noqa: E402
from core.kernels.grid_hit_rows import MIN_CHUNK, grid_hit_rows_compiled  # noqa: E402
from core.scene import Spheres  # noqa: E402

EPS = float(np.finfo(np.float64).eps)
POSITION_ULP = 1e4  # ulp of max |p| (measured at most 1263, the sphere seen from 1e7 away)
NORMAL_ULP = 1e4  # ulp of 1 (measured at most 2407, grazing hits of the dense scene)


def scenes():
    """(name, spheres (centers, radii), grid, t_min, t_max) of the camera kernel's test scenes."""
    rng = np.random.default_rng(15)
    c, r = overlapping_spheres(rng, 300, np.float64)
    for name, (eye, fwd) in CAMERAS.items():
        up = (1.0, 0, 0) if name == "looking-down" else (0, 0, 1)
        yield name, (c, r), pinhole(eye, fwd, 45, 29, up=up), 0.0, np.inf
    rng = np.random.default_rng(16)
    c, r = overlapping_spheres(rng, 2500, np.float64, rmin=0.05, rmax=0.6)
    yield "dense", (c, r), pinhole([0.5, -30.0, 2.0], [0.0, 1.0, 0.05], 120, 70, 0.01), 0.0, np.inf
    rng = np.random.default_rng(4)
    c = rng.uniform(-10, 10, (300, 3))
    r = rng.uniform(0.1, 1.5, 300)
    eye = np.array([0.3, -0.2, 0.1])
    c = np.vstack([c, [[1.0, -0.5, 0.0], [-3.0, -1.0, 0.0], [-20.0, -12.0, -2.0]]])
    r = np.concatenate([r, [2.0, 2.5, 3.0]])  # the eye inside one, one across its plane
    yield "eye-inside", (c, r), pinhole(eye, [5.0, 3.2, 0.9], 70, 45, pixel=0.04), 0.0, np.inf
    rng = np.random.default_rng(7)
    c = rng.uniform(-6, 6, (400, 3))
    r = rng.uniform(0.3, 2.0, 400)
    grid = pinhole([0.0, -12.0, 0.5], [0.0, 1.0, 0.0], 64, 40, pixel=0.03)
    yield "clipped", (c, r), grid, 11.5, 14.0
    rng = np.random.default_rng(8)
    c = rng.uniform(-8, 8, (500, 3))
    r = log_uniform(rng, 0.05, 3.0, 500)
    grid = orthographic([-9.0, -4.0, 6.0], [0.05, 1.0, -0.1], 60, 44)
    yield "orthographic", (c, r), grid, 0.0, np.inf
    big = np.array([[0.0, 0.0, -1000.0], [0.0, 1e7, 0.0]])
    grid = pinhole([0.0, 0.0, 0.01], [0.0, 1.0, -0.05], 64, 48, pixel=0.02)
    yield "huge-and-far", (big, np.array([1000.0, 0.1])), grid, 0.0, np.inf


SCENES = list(scenes())


def backend_of(c, r):
    ids = np.arange(len(r), dtype=np.int64) * 7 + 3  # object ids unlike the sphere indices
    return AnalyticBackend(Spheres(centers=c, radii=r, object_id=ids))


def fields(hits):
    """The five public fields of a Hits record, (N,) and (N, 3)."""
    return {
        "t": hits.t,
        "primitive": hits.primitive,
        "object": hits.object,
        "position": hits.position,
        "normal": hits.normal,
    }


@pytest.mark.parametrize("scene", SCENES, ids=[s[0] for s in SCENES])
def test_compiled_hit_record_is_numpys_bit_for_bit(scene, monkeypatch):
    _, (c, r), grid, t_min, t_max = scene
    backend = backend_of(c, r)
    culled = np.arange(0, len(r), 2)  # a restricted view: global ids, its spheres only
    for view in (backend, backend.restricted(culled)):
        compiled = view.nearest_grid(grid, t_min, t_max)
        assert (compiled.primitive >= 0).mean() > 0.05
        with monkeypatch.context() as patch:
            patch.setattr(analytic, "grid_hit_rows_compiled", lambda *a, **k: None)
            numpy_rows = view.nearest_grid(grid, t_min, t_max)
        for name, ref in fields(numpy_rows).items():
            got = fields(compiled)[name]
            assert got.dtype == ref.dtype and got.shape == ref.shape, name
            assert np.array_equal(got, ref), f"{name} differs"
        h = compiled.at_hits()[0]
        assert np.allclose(np.linalg.norm(compiled.normal[h], axis=1), 1.0, rtol=4 * EPS, atol=0)


@pytest.mark.parametrize("scene", SCENES, ids=[s[0] for s in SCENES])
def test_compiled_hits_match_the_numpy_path(scene, monkeypatch):
    _, (c, r), grid, t_min, t_max = scene
    backend = backend_of(c, r)
    on = backend.nearest_grid(grid, t_min, t_max)
    monkeypatch.setenv(loader.MODE_VARIABLE, "off")
    off = backend.nearest_grid(grid, t_min, t_max)
    differ = np.flatnonzero(on.primitive != off.primitive)
    for index in (on.primitive, off.primitive):
        differ = np.setdiff1d(differ, excused(grid, c, r, differ, index, t_min, t_max))
    assert len(differ) == 0, f"pixels {differ[:5]} differ"
    same = on.primitive == off.primitive
    assert np.array_equal(on.object[same], off.object[same])
    hit = same & (on.primitive >= 0)
    assert np.isinf(on.t[on.primitive < 0]).all()
    assert np.allclose(on.t[hit], off.t[hit], rtol=1e-12, atol=0)
    scale = np.abs(off.position[hit]).max()
    assert np.abs(on.position[hit] - off.position[hit]).max() <= POSITION_ULP * EPS * scale
    assert np.abs(on.normal[hit] - off.normal[hit]).max() <= NORMAL_ULP * EPS


def test_declines_without_kernels_or_float64(monkeypatch):
    grid = pinhole([0.0, -10.0, 0.0], [0.0, 1.0, 0.0], 16, 8)
    index = np.array([0, 5], dtype=np.int64)
    t, prim = np.full(128, 9.0), np.zeros(128, dtype=np.int64)
    c, r = np.zeros((1, 3)), np.ones(1)
    assert grid_hit_rows_compiled(grid, index, t.astype(np.float32), prim, c, r) is None
    position, normal = grid_hit_rows_compiled(grid, index, t, prim, c, r)
    assert position.shape == normal.shape == (2, 3)
    monkeypatch.setenv(loader.MODE_VARIABLE, "off")
    assert grid_hit_rows_compiled(grid, index, t, prim, c, r) is None


def test_many_hits_split_over_threads_are_the_same_rows():
    rng = np.random.default_rng(17)
    c, r = overlapping_spheres(rng, 400, np.float64)
    grid = pinhole([0.5, -30.0, 2.0], [0.0, 1.0, 0.05], 400, 250, pixel=0.002)
    hits = AnalyticBackend(Spheres(centers=c, radii=r)).nearest_grid(grid, 0.0, np.inf)
    t, prim = hits.t, hits.primitive
    index = np.flatnonzero(prim >= 0)
    assert len(index) >= 2 * MIN_CHUNK  # enough hits for two thread calls
    one = grid_hit_rows_compiled(grid, index, t, prim, c, r, workers=1)
    for workers in (2, 3):
        other = grid_hit_rows_compiled(grid, index, t, prim, c, r, workers=workers)
        assert all(np.array_equal(a, b) for a, b in zip(one, other, strict=True))
