"""core.trace.binning: boxes of cells to CSR cell lists, against a plain loop over the boxes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core.trace import binning
from core.trace.binning import bin_boxes, box_cells, cell_lists, cell_range, key_order


def random_boxes(rng, shape, k):
    """k boxes (lo, hi per axis) inside a grid of ``shape`` (x first)."""
    lo, hi = [], []
    for n in shape:
        a = rng.integers(0, n, k)
        b = np.minimum(a + rng.integers(0, 4, k), n - 1)
        lo.append(a)
        hi.append(b)
    return lo, hi


def loop_lists(items, lo, hi, shape):
    """The cell lists by a loop over every box's cells (x fastest ids), items ascending."""
    lists = [[] for _ in range(int(np.prod(shape)))]
    for k, item in enumerate(items):
        ranges = [range(a[k], b[k] + 1) for a, b in zip(lo, hi, strict=True)]
        for cell in itertools.product(*reversed(ranges)):  # z, y, x: x varies fastest
            idx, stride = 0, 1
            for c, n in zip(reversed(cell), shape, strict=True):
                idx += c * stride
                stride *= n
            lists[idx].append(item)
    return [sorted(x) for x in lists]


@pytest.mark.parametrize("shape", [(7, 5), (4, 6, 3), (1, 1), (9, 1, 2), (300, 250), (50, 40, 60)])
def test_bin_boxes_lists_every_item_in_every_cell_of_its_box(shape):
    rng = np.random.default_rng(len(shape) * 10 + shape[0])
    k = 40
    items = np.sort(rng.choice(1000, k, replace=False)).astype(np.int64)  # ascending: as sorted
    lo, hi = random_boxes(rng, shape, k)
    listed, start = bin_boxes(items, lo, hi, shape)
    assert start.dtype == np.int64 and listed.dtype == np.int64
    assert len(start) == np.prod(shape) + 1 and start[0] == 0 and start[-1] == len(listed)
    got = [listed[a:b].tolist() for a, b in zip(start[:-1], start[1:], strict=True)]
    assert got == loop_lists(items, lo, hi, shape)


def test_box_cells_go_box_by_box_with_ascending_cells():
    lo, hi = (np.array([1, 0]), np.array([0, 2])), (np.array([2, 0]), np.array([1, 2]))
    cell, item = box_cells(np.array([5, 9]), lo, hi, (4, 3))
    assert cell.tolist() == [1, 2, 5, 6, 8]
    assert item.tolist() == [5, 5, 5, 5, 9]


@pytest.mark.parametrize("sort", ["radix", "packed", "stable"])
def test_cells_keep_the_order_the_items_were_given_in(monkeypatch, sort):
    """Each way of sorting (by cell count and key size) lists a cell's items in their order."""
    if sort != "radix":
        monkeypatch.setattr(binning, "RADIX_CELLS", 2)
    if sort == "stable":
        monkeypatch.setattr(binning, "PACKED_KEYS", 8)
    cell = np.array([3, 0, 3, 3, 0])
    item = np.array([7, 2, 1, 4, 0])
    listed, start = cell_lists(cell, item, 5)
    assert listed.tolist() == [2, 0, 7, 1, 4] and start.tolist() == [0, 2, 2, 2, 5, 5]


def test_bin_boxes_gives_up_past_max_pairs():
    lo, hi = (np.array([0, 0]), np.array([0, 0])), (np.array([2, 1]), np.array([1, 1]))
    items = np.array([0, 1])
    assert bin_boxes(items, lo, hi, (3, 2), max_pairs=10) is not None  # 6 + 4 pairs
    assert bin_boxes(items, lo, hi, (3, 2), max_pairs=9) is None


def test_no_boxes_give_empty_cells():
    empty = np.zeros(0, np.int64)
    listed, start = bin_boxes(empty, (empty, empty), (empty, empty), (3, 2))
    assert len(listed) == 0 and start.tolist() == [0] * 7


def test_cell_range_clips_to_the_grid_and_flags_misses():
    lo = np.array([-5.0, 0.5, 2.9, 10.0, -np.inf])
    hi = np.array([-1.0, 1.5, 7.0, 12.0, np.inf])
    first, last, ok = cell_range(lo, hi, 0.0, 1.0, 4)
    assert first.tolist() == [0, 0, 2, 3, 0] and last.tolist() == [0, 1, 3, 3, 3]
    assert ok.tolist() == [False, True, True, False, True]


def test_key_order_sorts_by_key_then_index():
    key = np.array([2.0, 1.0, 2.0, -np.inf, 1.0])
    order, rank = key_order(key)
    assert order.tolist() == [3, 1, 4, 0, 2]
    assert np.array_equal(rank[order], np.arange(5))
