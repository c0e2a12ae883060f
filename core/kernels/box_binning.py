"""Boxes of grid cells binned into cell lists through the compiled kernel
(core.kernels.binning_kernel.box_lists).

``bin_boxes_compiled`` gives what core.trace.binning.bin_boxes gives for a 2-D or 3-D grid (the
same CSR, bit for bit: each cell's items in the given order) without numpy's pair expansion and
stable sort, or None where the kernel is not loaded (core.kernels.loader) and numpy bins.
"""

from __future__ import annotations

import math

import numpy as np

from . import loader
from .arrays import plain


def bin_boxes_compiled(items, lo, hi, shape):
    """(items (P,), start (cells + 1,)) int64 of items (K,) int64 with boxes lo, hi (per axis
    (K,) int64 first and last cells, x first) in a grid of ``shape`` (nx, ny[, nz]); or None."""
    kern = loader.kernels()
    if kern is None or len(shape) not in (2, 3):
        return None
    flat = np.zeros(len(items), np.int64)  # a 2-D grid: one layer
    lo = plain(np.stack([*lo, flat][:3]), np.int64)
    hi = plain(np.stack([*hi, flat][:3]), np.int64)
    pairs = int(((hi - lo + 1).prod(axis=0)).sum()) if len(items) else 0
    start = np.zeros(math.prod(int(n) for n in shape) + 1, np.int64)
    out = np.empty(pairs, np.int64)
    try:
        kern.binning.box_lists(
            plain(items, np.int64), lo, hi, int(shape[0]), int(shape[1]), start, out
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    return out, start
