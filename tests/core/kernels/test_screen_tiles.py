"""The compiled screen rectangles and tile lists (core.kernels.screen_tiles) against the numpy
code of core.render.camera.screen_bounds and core.render.schedule.tile_spheres: the same
rectangles and masks, and the same tile lists, for perspective and orthographic cameras, depth
of field, spheres behind the camera, crossing its plane, outside the clip range, huge and tiny
radii, no spheres, and too many pairs."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from core.kernels import loader  # noqa: E402
from core.kernels.screen_tiles import screen_bounds_compiled, tile_lists_compiled  # noqa: E402
from core.render.camera import screen_bounds, view  # noqa: E402
from core.render.schedule import tile_spheres, tiles  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, Spheres  # noqa: E402


def numpy_answer(fn, *args):
    loader.switch_off(True)
    try:
        return fn(*args)
    finally:
        loader.switch_off(False)


def camera(kind="PERSP", **extra):
    m = np.eye(4)
    m[:3, 3] = (0.5, -0.25, 30.0)
    return Camera(m, type=kind, ortho_scale=40.0, resolution_x=320, resolution_y=200, **extra)


def spheres(rng, m):
    c = rng.uniform(-30, 30, (m, 3)) * (1.0, 1.0, 1.5)
    r = np.exp(rng.uniform(np.log(1e-6), np.log(5.0), m))
    c[:5] = [(0.5, -0.25, 30.0), (0.5, -0.25, 29.0), (0, 0, 31), (0, 0, -2000), (0, 0, 29.95)]
    r[:5] = [0.1, 2.0, 0.5, 3.0, 0.1]  # holds the eye, crosses the plane, behind, too far, near
    return c, r


CAMERAS = [
    camera(),
    camera("ORTHO"),
    camera(use_dof=True, focus_distance=20.0, aperture_fstop=0.5),
    camera(shift_x=0.3, lens=20.0, clip_start=2.0, clip_end=50.0),
]


@pytest.mark.parametrize("cam", CAMERAS, ids=["persp", "ortho", "dof", "shifted"])
def test_tile_lists_equal_the_numpy_code(cam):
    rng = np.random.default_rng(1)
    c, r = spheres(rng, 5000)
    scene = Scene(cam, Spheres(c, r))
    ours = screen_bounds(view(cam), c, r)
    theirs = numpy_answer(screen_bounds, view(cam), c, r)
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_array_equal(a, b)
    for size in (64, 384):
        settings = RenderSettings(tile_size=size)
        tile_list = tiles(320, 200, size)
        mine = tile_spheres(scene, settings, tile_list)
        reference = numpy_answer(tile_spheres, scene, settings, tile_list)
        assert len(mine) == len(reference) and sum(map(len, mine)) > 0
        for a, b in zip(mine, reference, strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
    assert loader.failure() is None  # the kernels ran (a failing one falls back to numpy)


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_many_spheres_split_over_threads(workers, monkeypatch):
    monkeypatch.setattr("core.kernels.cubemap_build.MIN_CHUNK", 500)
    for module in ("core.trace.threads", "core.kernels.cubemap_build"):
        monkeypatch.setattr(f"{module}.default_workers", lambda: workers)
    c, r = spheres(np.random.default_rng(workers), 4000)
    scene = Scene(camera(), Spheres(c, r))
    settings, tile_list = RenderSettings(tile_size=32), tiles(320, 200, 32)
    mine = tile_spheres(scene, settings, tile_list)
    reference = numpy_answer(tile_spheres, scene, settings, tile_list)
    for a, b in zip(mine, reference, strict=True):
        np.testing.assert_array_equal(a, b)


def test_no_spheres_and_too_many_pairs():
    cam = view(camera())
    empty = screen_bounds_compiled(np.zeros((0, 3)), np.zeros(0), cam)
    assert all(len(a) == 0 for a in empty)
    members, starts = tile_lists_compiled(empty[:4], empty[4], empty[5], 2.5, cam, 64, 10)
    assert len(members) == 0 and len(starts) == 5 * 4 + 1
    c = np.array([(0.0, 0.0, 0.0)] * 4)
    bounds = screen_bounds_compiled(c - (0.5, -0.25, 30.0), np.full(4, 10.0), cam)
    assert tile_lists_compiled(bounds[:4], bounds[4], bounds[5], 2.5, cam, 16, 10) is None


def test_declines_without_kernels():
    loader.switch_off(True)
    try:
        cam = view(camera())
        assert screen_bounds_compiled(np.zeros((1, 3)), np.ones(1), cam) is None
        assert tile_lists_compiled([np.zeros(1)] * 4, [False], [False], 1.0, cam, 64, 9) is False
    finally:
        loader.switch_off(False)
