"""The compiled cube-map build (core.kernels.cubemap_build) against the numpy build: the same
face grids and cell lists (start, items, keys), bit for bit, for maps around points outside,
inside and among the spheres, with and without reach, on the world axes and turned (one-face
maps)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from ray_scenes import overlapping_spheres  # noqa: E402

from core.kernels import loader  # noqa: E402
from core.kernels.cubemap_build import build_compiled  # noqa: E402
from core.trace.cubemap import CubeMap  # noqa: E402


def numpy_map(*args):
    loader.switch_off(True)
    try:
        return CubeMap.around(*args)
    finally:
        loader.switch_off(False)


@pytest.mark.parametrize("eye", [(3.0, -40.0, 7.5), (0.25, 0.5, -0.75), (60.0, 0.0, 0.0)])
@pytest.mark.parametrize("reach", [0.0, 0.3])
@pytest.mark.parametrize("cells", [64, 20_000])
def test_compiled_lists_equal_the_numpy_build(eye, reach, cells):
    rng = np.random.default_rng(int(cells + 10 * reach))
    c, r = overlapping_spheres(rng, 3000, np.float64)
    ours = CubeMap.around(eye, c, r, cells, reach)
    reference = numpy_map(eye, c, r, cells, reach)
    assert ours.grids == reference.grids and ours.rotation is None
    np.testing.assert_array_equal(ours.start, reference.start)
    np.testing.assert_array_equal(ours.items, reference.items)
    np.testing.assert_array_equal(ours.key, reference.key)
    assert len(ours.items) >= len(c) // 2  # the scene is binned, not left out


def test_a_far_cluster_takes_one_turned_face():
    """Spheres in one narrow cone from the point: the map turns its cube (one face)."""
    rng = np.random.default_rng(5)
    c = rng.normal(size=(500, 3)) + (0.0, 0.0, 50.0)
    r = np.full(500, 0.2)
    ours = CubeMap.around((0.3, 0.2, 0.0), c, r, 4096)
    reference = numpy_map((0.3, 0.2, 0.0), c, r, 4096)
    assert len(ours.grids) == 1 and ours.grids == reference.grids
    np.testing.assert_array_equal(ours.rotation, reference.rotation)
    np.testing.assert_array_equal(ours.start, reference.start)
    np.testing.assert_array_equal(ours.items, reference.items)


def test_declines_without_kernels():
    loader.switch_off(True)
    try:
        assert build_compiled([], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)) is None
    finally:
        loader.switch_off(False)
