"""Numba kernel: spheres' conservative pixel rectangles, binned into the render's tiles.

Imported only by core.kernels.loader (it imports numba). ``screen_bounds`` is
core.render.camera.screen_bounds' arithmetic per sphere after its camera-space transform,
``tile_boxes`` and ``fill_tiles`` core.render.schedule.tile_spheres' culling and tile ranges
(core.trace.binning.cell_range) and its binning (core.trace.binning.bin_boxes: each tile's
spheres ascending), with the same operations in the same order, over a range of spheres, so
that callers can split the spheres over threads.
"""

from __future__ import annotations

import math

import numba

from .camera_kernel import JIT


@numba.njit(**JIT)
def _minimum(a, b):
    """np.minimum of two floats (NaN wins)."""
    return a if a <= b or a != a else b


@numba.njit(**JIT)
def _maximum(a, b):
    """np.maximum of two floats (NaN wins)."""
    return a if a >= b or a != a else b


@numba.njit(**JIT)
def screen_bounds(q, r, lo, hi, view, ortho, x0, x1, y0, y1, everywhere, hidden):
    """For spheres [lo, hi) at camera-space centres q (M, 3) with radii r (M,): x0, x1, y0, y1
    (M,) float64 their rectangles in pixels, everywhere (M,) and hidden (M,) bool, as
    core.render.camera.screen_bounds. view (6,): clip_start, clip_end, left, top, and the
    pixel size px, py."""
    clip_start, clip_end, left, top, px, py = view[0], view[1], view[2], view[3], view[4], view[5]
    for i in range(lo, hi):
        x, y, z, s = q[i, 0], q[i, 1], -q[i, 2], r[i]
        hid = (z + s <= clip_start) or (z - s >= clip_end)
        if ortho:
            ev = False
            lo_u, hi_u, lo_w, hi_w = x - s, x + s, y - s, y + s
        else:
            ev = (z - s <= 1e-9 * (abs(z) + s)) and not hid
            near = 1.0 if ev else z - s
            far = z + s
            a, b, c, d = (x - s) / near, (x - s) / far, (x + s) / near, (x + s) / far
            lo_u = _minimum(_minimum(_minimum(a, b), c), d)
            hi_u = _maximum(_maximum(_maximum(a, b), c), d)
            a, b, c, d = (y - s) / near, (y - s) / far, (y + s) / near, (y + s) / far
            lo_w = _minimum(_minimum(_minimum(a, b), c), d)
            hi_w = _maximum(_maximum(_maximum(a, b), c), d)
        x0[i], x1[i] = (lo_u - left) / px, (hi_u - left) / px
        y0[i], y1[i] = (top - hi_w) / py, (top - lo_w) / py
        everywhere[i], hidden[i] = ev, hid


@numba.njit(**JIT)
def _tile(lo, size, n):
    """core.trace.binning.cell_range's first cell of lo on tiles of ``size`` px, clipped."""
    return int(min(max(math.floor((lo - 0.0) / size), 0.0), n - 1.0))


@numba.njit(**JIT)
def tile_boxes(x0, x1, y0, y1, everywhere, hidden, lo, hi, limits, size, ntx, nty, boxes, counts):
    """For spheres [lo, hi) of rectangles x0, x1, y0, y1 (M,) px: boxes (M, 4) int32 the
    inclusive tile box (tx0, tx1, ty0, ty1) of each rectangle widened by the margin (tx0 = -1:
    culled: hidden, everywhere, or off the image by more than the margin), counts (tiles,)
    int64 incremented per tile of each box (row-major, x fastest). limits (3,): the margin,
    width + margin, height + margin."""
    margin, right, bottom = limits[0], limits[1], limits[2]
    for i in range(lo, hi):
        keep = not hidden[i] and not everywhere[i] and x1[i] >= -margin and x0[i] <= right
        if not (keep and y1[i] >= -margin and y0[i] <= bottom):
            boxes[i, 0] = -1
            continue
        tx0, tx1 = _tile(x0[i] - margin, size, ntx), _tile(x1[i] + margin, size, ntx)
        ty0, ty1 = _tile(y0[i] - margin, size, nty), _tile(y1[i] + margin, size, nty)
        boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3] = tx0, tx1, ty0, ty1
        for ty in range(ty0, ty1 + 1):
            for tx in range(tx0, tx1 + 1):
                counts[ty * ntx + tx] += 1


@numba.njit(**JIT)
def fill_tiles(boxes, lo, hi, ntx, fill, members):
    """members (P,) int64: the spheres [lo, hi) written into their tiles' lists from fill
    (tiles,) int64, each tile's next free place (advanced), in index order."""
    for i in range(lo, hi):
        if boxes[i, 0] < 0:
            continue
        for ty in range(boxes[i, 2], boxes[i, 3] + 1):
            for tx in range(boxes[i, 0], boxes[i, 1] + 1):
                t = ty * ntx + tx
                members[fill[t]] = i
                fill[t] += 1
