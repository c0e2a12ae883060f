"""The compiled box binning (core.kernels.box_binning) against numpy's pairs and sort.

core.trace.binning.bin_boxes takes the kernel where it is loaded: the cell lists of 2-D and 3-D
grids (screen tiles, the uniform sphere grid) must be numpy's, bit for bit, each cell's items in
the order they were given.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from core.kernels.box_binning import bin_boxes_compiled  # noqa: E402
from core.trace import binning  # noqa: E402
from core.trace.grid import Grid  # noqa: E402


def numpy_lists(items, lo, hi, shape):
    sizes, count = binning._box_sizes(lo, hi)
    pairs = binning._expand(items, lo, sizes, count, shape)
    return binning.cell_lists(*pairs, math.prod(shape))


@pytest.mark.parametrize("shape", [(7, 5), (4, 6, 3), (1, 1), (1, 1, 1), (300, 250), (50, 40, 60)])
@pytest.mark.parametrize("k", [0, 1, 500])
def test_the_lists_are_numpys(shape, k):
    rng = np.random.default_rng(k + len(shape))
    items = rng.permutation(3 * k)[:k].astype(np.int64)  # in no order: each cell keeps it
    lo = [rng.integers(0, n, k) for n in shape]
    hi = [np.minimum(a + rng.integers(0, 4, k), n - 1) for a, n in zip(lo, shape, strict=True)]
    compiled = bin_boxes_compiled(items, lo, hi, shape)
    assert compiled is not None
    for ours, reference in zip(compiled, numpy_lists(items, lo, hi, shape), strict=True):
        assert ours.dtype == np.int64
        np.testing.assert_array_equal(ours, reference)


def test_the_grid_is_the_one_numpy_builds(monkeypatch):
    rng = np.random.default_rng(4)
    centers = rng.uniform(-20, 20, (20_000, 3))
    radii = rng.uniform(0.1, 1.5, 20_000)
    radii[:3] = 40.0  # big spheres: tested by every ray, in no cell
    ours = Grid.build(centers, radii)
    monkeypatch.setattr(binning, "bin_boxes_compiled", lambda *args: None)
    reference = Grid.build(centers, radii)
    for name in ("cell_start", "cell_items", "big", "res"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(reference, name), err_msg=name)
