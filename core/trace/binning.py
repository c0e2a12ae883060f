"""Binning items into the cells of a regular grid by boxes of cells: cell lists as CSR.

Each item (a sphere) covers an inclusive box of cells, one index range per axis (x first); the
box is expanded into (cell, item) pairs, and the pairs become CSR: ``items`` sorted by cell,
stably (a cell lists its items in the order they were given), and ``start`` (cells + 1,) with
cell k's items at ``items[start[k]:start[k + 1]]``.
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.box_binning import bin_boxes_compiled

RADIX_CELLS = 1 << 16  # up to this many cells, ids fit 16 bits: numpy's stable sort is a radix sort
PACKED_KEYS = 1 << 62  # cells × pairs below this: one sort of int64 keys cell · P + position


def cell_range(lo, hi, origin, step, n):
    """(first, last, ok): the cells [origin + i·step, origin + (i + 1)·step) holding lo and hi,
    i in [0, n), clipped to the grid, as int64; ok: the interval [lo, hi] can meet the grid.
    lo, hi (K,) (or broadcasting with origin, step, n)."""
    a = np.floor((lo - origin) / step)
    b = np.floor((hi - origin) / step)
    ok = (b >= 0) & (a <= n - 1)
    return np.clip(a, 0, n - 1).astype(np.int64), np.clip(b, 0, n - 1).astype(np.int64), ok


def box_cells(items, lo, hi, shape):
    """(cell (P,), item (P,)) int64: every cell of every item's box, item by item, cells in
    ascending order. items (K,) int64; lo, hi: per axis (x first) the (K,) int64 first and last
    cell; shape: cells per axis (x first); cell ids are row-major with x fastest."""
    return _expand(items, lo, *_box_sizes(lo, hi), shape)


def _box_sizes(lo, hi):
    """Cells per axis [(K,) per axis] and in all (K,) of each box."""
    sizes = [b - a + 1 for a, b in zip(lo, hi, strict=True)]
    count = sizes[0]
    for s in sizes[1:]:
        count = count * s
    return sizes, count


def _expand(items, lo, sizes, count, shape):
    """box_cells of boxes with first cells lo and ``_box_sizes`` sizes, count."""
    strides = [1]
    for n in shape[:-1]:
        strides.append(strides[-1] * int(n))
    base = lo[0].astype(np.int64)  # each box's first cell
    for a, stride in zip(lo[1:], strides[1:], strict=True):
        base += a * stride
    # each pair's box, and its position in the box split into one digit per axis (x fastest)
    box = np.repeat(np.arange(len(count)), count)  # gathers by box beat more np.repeat calls
    local = np.arange(len(box), dtype=np.int64)
    local -= (np.cumsum(count) - count)[box]
    cell = base[box]
    for s, stride in zip(sizes[:-1], strides[:-1], strict=True):
        local, digit = np.divmod(local, s[box])
        cell += digit if stride == 1 else digit * stride
    cell += local * strides[-1]
    return cell, items[box]


def cell_lists(cell, item, n_cells: int):
    """CSR of (cell, item) pairs (P,) each: (items (P,) sorted by cell, keeping the given order
    within a cell; start (n_cells + 1,) int64)."""
    n_cells, n = int(n_cells), len(cell)
    if n_cells <= RADIX_CELLS:
        order = np.argsort(cell.astype(np.uint16), kind="stable")
    elif n_cells * max(n, 1) < PACKED_KEYS:  # distinct keys: no stable sort needed
        order = np.sort(cell * n + np.arange(n)) % max(n, 1)
    else:
        order = np.argsort(cell, kind="stable")
    start = np.zeros(n_cells + 1, np.int64)
    np.cumsum(np.bincount(cell, minlength=n_cells), out=start[1:])
    return item[order], start


def key_order(key):
    """(order, rank) (M,) int64 each: the items by ascending (key, index), and each item's
    place in that order (rank[order[k]] = k). Items given in this order are listed by key."""
    order = np.lexsort((np.arange(len(key)), key))
    rank = np.empty(len(key), np.int64)
    rank[order] = np.arange(len(key))
    return order, rank


def bin_boxes(items, lo, hi, shape, max_pairs=None):
    """Items (K,) int64 binned by their boxes (``box_cells``) into the grid of ``shape``:
    (items (P,), start (cells + 1,)) as ``cell_lists``; None when there would be more than
    max_pairs pairs."""
    sizes, count = _box_sizes(lo, hi)
    if max_pairs is not None and int(count.sum()) > max_pairs:
        return None
    compiled = bin_boxes_compiled(items, lo, hi, shape)
    if compiled is not None:  # the same lists, without the pairs and their sort
        return compiled
    return cell_lists(*_expand(items, lo, sizes, count, shape), math.prod(int(n) for n in shape))
