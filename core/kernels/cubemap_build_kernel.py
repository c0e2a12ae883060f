"""Numba kernel: spheres binned into a cube map's face grids (its cell lists, CSR).

Imported only by core.kernels.loader (it imports numba). Each sphere's footprint on a face
grid is core.trace.cubefaces.face_footprints' (the cheap pyramid filter, then the exact tangent
ranges of its silhouette, padded) and its cells core.trace.cubemap.CubeMap._footprints' (the
cell range of each tangent range, clipped to the grid), computed per sphere with the same
operations in the same order. One face grid at a time (faces on threads of their own): each
sphere's cell box once, then each cell's count, then the lists filled in the order the spheres
come (by key, as the map lists them). ``face_boxes`` gathers the footprints' box per face that
core.trace.cubefaces.sphere_grids sizes the grids by.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT

PAD = 1e-6  # core.trace.footprint.PAD
RADIX_BITS = 11  # bits of a key sorted per pass of key_order (measured: 16 was slower)


@numba.njit(**JIT)
def _angles(g_side, g_axis, r):
    """(theta - beta, theta + beta, full) of core.trace.cubefaces.tangent_range for one
    sphere: the angles that bound the directions meeting it, and whether it holds the point."""
    rho = math.hypot(g_side, g_axis)
    theta = math.atan2(g_side, g_axis)
    q = r / rho
    q = min(max(q, 0.0), 1.0)
    beta = math.asin(q)
    return theta - beta, theta + beta, rho <= r * (1 + PAD)


@numba.njit(**JIT)
def _tangent_args(t_lo, t_hi, full, lim_lo, lim_hi):
    """(ok, x_lo, x_hi): tangent_range's padded angles within [lim_lo, lim_hi], whose tangents
    bound the range, from ``_angles``; ok False where the range misses the limits."""
    a = max(t_lo, lim_lo)
    b = min(t_hi, lim_hi)
    pad = PAD * (abs(a) + abs(b) + 1) + 1e-9
    ok = full or (a <= b + pad)
    return ok, min(max(a - pad, lim_lo), lim_hi), min(max(b + pad, lim_lo), lim_hi)


@numba.njit(**JIT)
def _tangent(g_side, g_axis, r, lo, hi, lim_lo, lim_hi):
    """core.trace.cubefaces.tangent_range for one sphere: (a, b, ok)."""
    t_lo, t_hi, full = _angles(g_side, g_axis, r)
    ok, x_lo, x_hi = _tangent_args(t_lo, t_hi, full, lim_lo, lim_hi)
    if full:
        return lo, hi, ok
    return math.tan(x_lo), math.tan(x_hi), ok


@numba.njit(**JIT)
def _kept_tangent(t_lo, t_hi, full, tan_lo, tan_hi, lo, hi, lim_lo, lim_hi):
    """``_tangent`` from the angles and whole-face tangents ``face_boxes`` kept: a tangent is
    taken again only where its padded angle differs from the whole face's (the same bits)."""
    ok, x_lo, x_hi = _tangent_args(t_lo, t_hi, full, lim_lo, lim_hi)
    if full:
        return lo, hi, ok
    _, face_lo, face_hi = _tangent_args(t_lo, t_hi, full, math.atan(-1.0), math.atan(1.0))
    a = tan_lo if x_lo == face_lo and x_lo != 0 else math.tan(x_lo)
    b = tan_hi if x_hi == face_hi and x_hi != 0 else math.tan(x_hi)
    return a, b, ok


@numba.njit(**JIT)
def _cells(g, r, s, grid, lims, kept_face, kept):
    """(x0, x1, y0, y1) inclusive cell box of sphere s on a face grid, or x0 = -1: none.
    grid: a row of ``cell_boxes``' grids; lims: atan of its u0, u1, v0, v1; kept_face, kept:
    what ``face_boxes`` kept of the sphere's first face."""
    face, u0, v0, du, dv = int(grid[0]), grid[1], grid[2], grid[3], grid[4]
    nx, ny = int(grid[5]), int(grid[6])
    u1, v1 = u0 + nx * du, v0 + ny * dv
    if kept_face[s] >= 0 and kept_face[s] & 7 == face:  # its angles are kept: no filter
        lo_u, hi_u, ok_u = _kept_tangent(
            kept[s, 0], kept[s, 1], kept_face[s] & 8 != 0, kept[s, 2], kept[s, 3], u0, u1,
            lims[0], lims[1],
        )  # fmt: skip
        lo_v, hi_v, ok_v = _kept_tangent(
            kept[s, 4], kept[s, 5], kept_face[s] & 16 != 0, kept[s, 6], kept[s, 7], v0, v1,
            lims[2], lims[3],
        )  # fmt: skip
    else:
        k = face // 2
        a1 = (k + 1) % 3
        a2 = (k + 2) % 3
        axis = g[s, k] if face % 2 else -g[s, k]
        reach = axis + 2 * r[s]
        if not (axis + r[s] >= 0 and abs(g[s, a1]) <= reach and abs(g[s, a2]) <= reach):
            return -1, -1, -1, -1
        lo_u, hi_u, ok_u = _tangent(g[s, a1], axis, r[s], u0, u1, lims[0], lims[1])
        lo_v, hi_v, ok_v = _tangent(g[s, a2], axis, r[s], v0, v1, lims[2], lims[3])
    if not (ok_u and ok_v):
        return -1, -1, -1, -1
    return (
        _clip_cell(math.floor((lo_u - u0) / du), nx),
        _clip_cell(math.floor((hi_u - u0) / du), nx),
        _clip_cell(math.floor((lo_v - v0) / dv), ny),
        _clip_cell(math.floor((hi_v - v0) / dv), ny),
    )


@numba.njit(**JIT)
def _clip_cell(i, n):
    """core.trace.binning.cell_range's clip to [0, n - 1], as an int."""
    return int(min(max(i, 0.0), n - 1.0))


@numba.njit(**JIT)
def face_boxes(g, r, lo, hi, out, kept_face, kept):
    """The box of the footprints of spheres [lo, hi) on each face of the whole cube, as
    core.trace.cubefaces.sphere_grids gathers them: out (6, 5) float64 rows (lo_u, hi_u,
    lo_v, hi_v, count) per face (count 0: no sphere reaches it; the box then is unset).
    Boxes of disjoint ranges combine by min, max and sum into the box of all.

    Kept per sphere for the first face it reaches, for ``cell_boxes``: kept_face (M,) int8 its
    face + 8·full_u + 16·full_v (-1: none) and kept (M, 8) its ``_angles`` and whole-face
    tangents along u and v (t_lo, t_hi, tan_lo, tan_hi each)."""
    for f in range(6):
        out[f, 0], out[f, 1], out[f, 2], out[f, 3], out[f, 4] = np.inf, -np.inf, np.inf, -np.inf, 0
    lim_lo, lim_hi = math.atan(-1.0), math.atan(1.0)
    for s in range(lo, hi):
        kept_face[s] = -1
        for f in range(6):
            k = f // 2
            a1 = (k + 1) % 3
            a2 = (k + 2) % 3
            axis = g[s, k] if f % 2 else -g[s, k]
            reach = axis + 2 * r[s]
            if not (axis + r[s] >= 0 and abs(g[s, a1]) <= reach and abs(g[s, a2]) <= reach):
                continue
            tl_u, th_u, full_u = _angles(g[s, a1], axis, r[s])
            ok_u, xl_u, xh_u = _tangent_args(tl_u, th_u, full_u, lim_lo, lim_hi)
            tl_v, th_v, full_v = _angles(g[s, a2], axis, r[s])
            ok_v, xl_v, xh_v = _tangent_args(tl_v, th_v, full_v, lim_lo, lim_hi)
            if not (ok_u and ok_v):
                continue
            lo_u, hi_u = (-1.0, 1.0) if full_u else (math.tan(xl_u), math.tan(xh_u))
            lo_v, hi_v = (-1.0, 1.0) if full_v else (math.tan(xl_v), math.tan(xh_v))
            out[f, 0] = min(out[f, 0], lo_u)
            out[f, 1] = max(out[f, 1], hi_u)
            out[f, 2] = min(out[f, 2], lo_v)
            out[f, 3] = max(out[f, 3], hi_v)
            out[f, 4] += 1
            if kept_face[s] < 0:
                kept_face[s] = f + 8 * full_u + 16 * full_v
                kept[s, 0], kept[s, 1], kept[s, 2], kept[s, 3] = tl_u, th_u, lo_u, hi_u
                kept[s, 4], kept[s, 5], kept[s, 6], kept[s, 7] = tl_v, th_v, lo_v, hi_v


@numba.njit(**JIT)
def _maximum(a, b):
    """np.maximum of two floats (NaN wins)."""
    return a if a >= b or a != a else b


@numba.njit(**JIT)
def sphere_keys(g, r, lo, hi, dist, key, holds):
    """For spheres [lo, hi): dist (M,) |g| as core.trace.roots.norm3 computes it (scaled, the
    same bits), key (M,) dist - r, holds (M,) bool dist <= r·(1 + PAD) (the sphere may hold
    the eye). g (M, 3) centres minus the eye, r (M,) (grown) radii."""
    for s in range(lo, hi):
        x, y, z = g[s, 0], g[s, 1], g[s, 2]
        m = _maximum(_maximum(abs(x), abs(y)), abs(z))
        inv = 1.0 / m
        inv = inv if inv <= 2.0**900 or inv != inv else 2.0**900
        x, y, z = x * inv, y * inv, z * inv
        d = math.sqrt(x * x + y * y + z * z) / inv
        dist[s] = d
        key[s] = d - r[s]
        holds[s] = d <= r[s] * (1 + PAD)


@numba.njit(**JIT)
def key_order(key, order, sorted_key):
    """The items by ascending (key, index), as core.trace.binning.key_order (-0.0 and 0.0 tie,
    NaN last): order (M,) int64 and sorted_key (M,) = key[order]. A stable radix sort of the
    keys' order-preserving bits, RADIX_BITS a pass, passes whose digit all keys share skipped."""
    m = len(key)
    top = np.uint64(1) << np.uint64(63)
    passes, digits = -(-64 // RADIX_BITS), 1 << RADIX_BITS
    counts = np.zeros((passes, digits), np.int64)
    mask = np.uint64(digits - 1)
    raw = key.view(np.uint64)
    bits = np.empty(m, np.uint64)
    special = 0  # zeros and NaNs: their bits do not come back from the sort
    for i in range(m):
        if key[i] == 0.0:
            b = top  # -0.0 sorts as 0.0
            special += 1
        elif key[i] != key[i]:
            b = ~np.uint64(0)  # NaN last
            special += 1
        elif raw[i] & top:
            b = ~raw[i]
        else:
            b = raw[i] | top
        bits[i] = b
        for p in range(passes):
            counts[p, (b >> np.uint64(RADIX_BITS * p)) & mask] += 1
    src, dst = np.arange(m), np.empty(m, np.int64)
    src_bits, dst_bits = bits, np.empty(m, np.uint64)
    place = np.empty(digits, np.int64)
    for p in range(passes):
        shift = np.uint64(RADIX_BITS * p)
        if m == 0 or counts[p, (src_bits[0] >> shift) & mask] == m:
            continue  # every key has this digit: the pass keeps the order
        total = 0
        for d in range(digits):
            place[d] = total
            total += counts[p, d]
        for i in range(m):
            d = (src_bits[i] >> shift) & mask
            dst[place[d]] = src[i]
            dst_bits[place[d]] = src_bits[i]
            place[d] += 1
        src, dst = dst, src
        src_bits, dst_bits = dst_bits, src_bits
    for i in range(m):
        order[i] = src[i]
    if special:  # the keys themselves (a gather)
        for i in range(m):
            sorted_key[i] = key[src[i]]
    else:  # the keys back from their bits
        for i in range(m):
            b = src_bits[i]
            src_bits[i] = b & ~top if b & top else ~b
        sorted_key[:] = src_bits.view(np.float64)


@numba.njit(**JIT)
def _grid_lims(grid):
    """atan of a grid row's u0, u1, v0, v1 (``_cells``' lims)."""
    u0, v0, du, dv = grid[1], grid[2], grid[3], grid[4]
    nx, ny = int(grid[5]), int(grid[6])
    return np.array(
        (math.atan(u0), math.atan(u0 + nx * du), math.atan(v0), math.atan(v0 + ny * dv))
    )


@numba.njit(**JIT)
def cell_boxes(g, r, lo, hi, grids, kept_face, kept, boxes):
    """The cell boxes of spheres [lo, hi) on every face grid (kept_face, kept: what
    ``face_boxes`` kept of these spheres, or kept_face -1).

    grids (G, 8) float64 rows (face, u0, v0, du, dv, nx, ny, offset); boxes (G, M, 4) int32:
    per grid and sphere its box (x0, x1, y0, y1), x0 = -1 for none."""
    for k in range(len(grids)):
        lims = _grid_lims(grids[k])
        for s in range(lo, hi):
            x0, x1, y0, y1 = _cells(g, r, s, grids[k], lims, kept_face, kept)
            boxes[k, s, 0], boxes[k, s, 1], boxes[k, s, 2], boxes[k, s, 3] = x0, x1, y0, y1


@numba.njit(**JIT)
def boxes_in_order(order, lo, hi, grids, boxes, out, counts):
    """out[:, s] = boxes[:, order[s]] for s in [lo, hi): the boxes (G, M, 4) int32 in the key
    order; counts (cells,) int64 incremented per cell of each (cells numbered across the grids
    by their offsets, row-major, x fastest)."""
    for k in range(len(grids)):
        nx, offset = int(grids[k, 5]), int(grids[k, 7])
        for s in range(lo, hi):  # the gather alone: its loads overlap (no stores between)
            j = order[s]
            out[k, s, 0], out[k, s, 1] = boxes[k, j, 0], boxes[k, j, 1]
            out[k, s, 2], out[k, s, 3] = boxes[k, j, 2], boxes[k, j, 3]
        for s in range(lo, hi):
            x0, x1, y0, y1 = out[k, s, 0], out[k, s, 1], out[k, s, 2], out[k, s, 3]
            if x0 < 0:
                continue
            for y in range(y0, y1 + 1):
                for x in range(x0, x1 + 1):
                    counts[offset + y * nx + x] += 1


@numba.njit(**JIT)
def fill_cells(order, sorted_key, lo, hi, grids, boxes, fill, items, item_key):
    """The cell lists of the spheres order[lo:hi], in that order (their boxes
    ``boxes_in_order``): items (K,) sphere indices and item_key (K,) their keys, written from
    fill (cells,) int64, each cell's next free place (advanced)."""
    for k in range(len(grids)):
        nx, offset = int(grids[k, 5]), int(grids[k, 7])
        for s in range(lo, hi):
            x0, x1, y0, y1 = boxes[k, s, 0], boxes[k, s, 1], boxes[k, s, 2], boxes[k, s, 3]
            if x0 < 0:
                continue
            sphere, key = order[s], sorted_key[s]
            for y in range(y0, y1 + 1):
                row = offset + y * nx
                for x in range(x0, x1 + 1):
                    place = fill[row + x]
                    items[place] = sphere
                    item_key[place] = key
                    fill[row + x] = place + 1
