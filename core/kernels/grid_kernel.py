"""Numba kernel: arbitrary rays through the uniform sphere grid (3-D DDA), one ray at a time.

Imported only by core.kernels.loader (it imports numba). The grid is core.trace.grid.Grid's
(cell lists in CSR, the ``big`` spheres every ray tests); the walk is its numpy traversal's,
ray by ray instead of in lock-step: enter the grid's box at s0 = max(box entry, t_min·|d|), step
cell by cell, test each cell's spheres, and stop once the best hit lies before the cell's exit
by more than the rounding slack (nearest), at the first hit (occlusion), at the end of the
interval or outside the grid. Each pair's root is core.kernels.camera_kernel.sphere_root, the
numpy arithmetic in scalar form, and ties go to the smaller index, so t and the index are bit for
bit brute force's (core.trace.brute); the walk only decides which pairs are tried.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT, sphere_root

SLACK_EPS = 16.0 * 2.220446049250313e-16  # core.trace.pairs.rounding_slack: 16 ulp of the scale


@numba.njit(**JIT)
def _slab(o, inv, lo, hi):
    """(entry, exit) distances of the line o + s·u (inv = 1/u per axis) through [lo, hi] on one
    axis; NaN where the origin lies on a face of a slab the line runs along (0·inf), which the
    caller ignores as numpy's nanmax / nanmin do."""
    a = (lo - o) * inv
    b = (hi - o) * inv
    if a != a or b != b:
        return np.nan, np.nan
    return min(a, b), max(a, b)


MORTON_BITS = 10  # per axis: 2**30 cells of the rays' bounding box


@numba.njit(**JIT)
def _spread(v):
    """The 10 low bits of v spread to every third bit (bit k to bit 3k)."""
    v &= 0x3FF
    v = (v | (v << 16)) & 0x30000FF
    v = (v | (v << 8)) & 0x300F00F
    v = (v | (v << 4)) & 0x30C30C3
    return (v | (v << 2)) & 0x9249249


@numba.njit(**JIT)
def morton_keys(first, last, origins, lo, inv_size, keys):
    """keys[first:last] (int64): the Morton (Z-order) codes of origins[first:last] (N, 3) on a
    grid of 2**MORTON_BITS cells per axis from lo (3,) with inv_size (3,) = cells per unit
    (non-finite origins clipped to a corner): rays sorted by them start near each other, so that
    consecutive walks read the same cells (2-3 times faster than rays in random order)."""
    top = float((1 << MORTON_BITS) - 1)
    for n in range(first, last):
        code = 0
        for a in range(3):
            q = (origins[n, a] - lo[a]) * inv_size[a]
            q = min(max(q, 0.0), top) if q == q else 0.0
            code |= _spread(int(q)) << a
        keys[n] = code


KEY_DIGIT_BITS = 8  # a radix pass of key_order sorts by 8 bits of the Morton codes
KEY_PASSES = -(-3 * MORTON_BITS // KEY_DIGIT_BITS)


@numba.njit(**JIT)
def key_order(keys, order):
    """order (N,) int64: the stable ascending order of keys (N,) int64 in [0, 2**(3 ·
    MORTON_BITS)), as np.argsort(keys, kind="stable") gives it: a radix sort, KEY_DIGIT_BITS a
    pass, the counts of every pass taken in one read (numpy's stable sort of 64-bit integers
    is a merge sort, several times slower)."""
    n = len(keys)
    digits = 1 << KEY_DIGIT_BITS
    mask = digits - 1
    count = np.zeros((KEY_PASSES, digits), np.int64)
    for i in range(n):
        k = keys[i]
        for p in range(KEY_PASSES):
            count[p, (k >> (p * KEY_DIGIT_BITS)) & mask] += 1
    src, dst = np.arange(n), np.empty(n, np.int64)
    src_key, dst_key = keys.copy(), np.empty(n, np.int64)  # read in order, not gathered
    for p in range(KEY_PASSES):
        shift = p * KEY_DIGIT_BITS
        place = count[p]
        if n == 0 or place[(src_key[0] >> shift) & mask] == n:
            continue  # every key has this digit: the pass keeps the order
        total = 0
        for d in range(digits):
            total, place[d] = total + place[d], total
        for i in range(n):
            d = (src_key[i] >> shift) & mask
            dst[place[d]] = src[i]
            dst_key[place[d]] = src_key[i]
            place[d] += 1
        src, dst = dst, src
        src_key, dst_key = dst_key, src_key
    order[:] = src


@numba.njit(**JIT)
def traverse(
    first,
    last,
    order,
    origins,
    directions,
    length,
    ok,
    t_min,
    t_max,
    lo,
    cell,
    res,
    cell_start,
    cell_items,
    big,
    centers,
    radii,
    miss_l2,
    scene,
    occlusion,
    out_t,
    out_i,
    blocked,
):
    """Nearest hits (occlusion False: out_t, out_i) or blocking (True: blocked) of the rays
    order[first:last] (order (N,) int64; of length 0: the rays [first, last) themselves).

    origins, directions (N, 3) float64 (directions of any length > 0); length (N,) their
    lengths; ok (N,) the rays that can hit anything; t_min, t_max (N,) in units of the
    directions (may be broadcasts). lo (3,), cell (3,), res (3,) int64: the grid's corner, cell
    size and cells per axis; cell_start (C + 1,), cell_items (K,): the cells' sphere lists;
    big (B,): spheres every ray tests. centers (M, 3), radii (M,), miss_l2 (M,) = r²·(1 +
    MISS_SLACK); scene: max |centre coordinate| + max radius (the rounding slack's scale).
    out_t (N,) float64 and out_i (N,) int64 start as misses (inf, -1); blocked (N,) bool as
    False; only the rays' own entries are written.
    """
    ordered = order.shape[0] > 0
    for k in range(first, last):
        n = order[k] if ordered else k
        if not ok[n]:
            continue
        ln = length[n]
        # the unit direction as core.trace.rays.RaySet.unit divides it
        t, i = walk(
            origins[n, 0], origins[n, 1], origins[n, 2], directions[n, 0] / ln,
            directions[n, 1] / ln, directions[n, 2] / ln, ln, t_min[n], t_max[n], lo, cell, res,
            cell_start, cell_items, big, centers, radii, miss_l2, scene, occlusion,
        )  # fmt: skip
        if i >= 0:
            if occlusion:
                blocked[n] = True
            else:
                out_t[n] = t
                out_i[n] = i


@numba.njit(**JIT)
def walk(
    ox,
    oy,
    oz,
    ux,
    uy,
    uz,
    ln,
    t_lo,
    t_hi,
    lo,
    cell,
    res,
    cell_start,
    cell_items,
    big,
    centers,
    radii,
    miss_l2,
    scene,
    occlusion,
):
    """(t, index) of one ray's nearest hit (inf, -1: none), or with occlusion True of some hit:
    the ray from (ox, oy, oz) along the unit (ux, uy, uz), its direction's length ``ln``, the
    interval (t_lo, t_hi) in units of that direction; the grid and spheres as in
    ``traverse``."""
    best_t = np.inf
    best_i = -1
    for a in range(len(big)):
        best_t, best_i = _nearer_scalar(
            big[a], best_t, best_i, ox, oy, oz, ux, uy, uz, ln, t_lo, t_hi, centers, radii,
            miss_l2,
        )  # fmt: skip
        if occlusion and best_i >= 0:
            return best_t, best_i

    # distances along the unit direction, as the numpy traversal keeps them
    s_lo = t_lo * ln
    s_hi = t_hi * ln
    rx, ry, rz = res[0], res[1], res[2]
    ix, iy, iz = 1.0 / ux, 1.0 / uy, 1.0 / uz
    # the box's entry and exit: the largest entry and smallest exit of the slabs that define
    # one (numpy's nanmax / nanmin)
    near, far = -np.inf, np.inf
    e, x = _slab(ox, ix, lo[0], lo[0] + cell[0] * rx)
    if e == e:
        near, far = max(near, e), min(far, x)
    e, x = _slab(oy, iy, lo[1], lo[1] + cell[1] * ry)
    if e == e:
        near, far = max(near, e), min(far, x)
    e, x = _slab(oz, iz, lo[2], lo[2] + cell[2] * rz)
    if e == e:
        near, far = max(near, e), min(far, x)
    s0 = max(near, s_lo)
    if not (s0 <= far and s0 < s_hi):
        return best_t, best_i
    s_end = min(s_hi, far)
    cx = _cell_of(ox + s0 * ux, lo[0], cell[0], rx)
    cy = _cell_of(oy + s0 * uy, lo[1], cell[1], ry)
    cz = _cell_of(oz + s0 * uz, lo[2], cell[2], rz)
    sx, tx, dx = _axis(ux, ix, ox, cx, lo[0], cell[0])
    sy, ty, dy = _axis(uy, iy, oy, cy, lo[1], cell[1])
    sz, tz, dz = _axis(uz, iz, oz, cz, lo[2], cell[2])
    # the rounding slack of core.trace.pairs.rounding_slack
    slack = SLACK_EPS * (max(max(abs(ox), abs(oy)), abs(oz)) + scene) + 1e-300
    while True:
        cid = (cz * ry + cy) * rx + cx
        for s in range(cell_start[cid], cell_start[cid + 1]):
            best_t, best_i = _nearer_scalar(
                cell_items[s], best_t, best_i, ox, oy, oz, ux, uy, uz, ln, t_lo, t_hi, centers,
                radii, miss_l2,
            )  # fmt: skip
            if occlusion and best_i >= 0:
                return best_t, best_i
        exit_s = min(min(tx, ty), tz)
        if best_t * ln < exit_s - slack or exit_s >= s_end:
            return best_t, best_i  # (occlusion: best_t is inf here)
        if tx <= ty and tx <= tz:
            cx += sx
            tx += dx
        elif ty <= tz:
            cy += sy
            ty += dy
        else:
            cz += sz
            tz += dz
        if cx < 0 or cx >= rx or cy < 0 or cy >= ry or cz < 0 or cz >= rz:
            return best_t, best_i


@numba.njit(**JIT)
def _nearer_scalar(
    j, best_t, best_i, ox, oy, oz, ux, uy, uz, ln, t_lo, t_hi, centers, radii, miss_l2
):
    """core.kernels.camera_kernel.nearer for a ray of its own origin (C computed per pair)."""
    t = sphere_root(
        ox - centers[j, 0], oy - centers[j, 1], oz - centers[j, 2], ux, uy, uz, radii[j],
        miss_l2[j], np.nan, ln, t_lo, t_hi,
    )  # fmt: skip
    if t < best_t or (t == best_t and j < best_i and t < np.inf):
        return t, j
    return best_t, best_i


@numba.njit(**JIT)
def _cell_of(p, lo, size, res):
    """The cell index (clipped into [0, res)) of coordinate p, as numpy floors it."""
    c = math.floor((p - lo) / size)
    if c < 0:
        c = 0.0
    if c > res - 1:
        c = float(res - 1)
    return int(c)


@numba.njit(**JIT)
def _axis(u, inv, o, c, lo, size):
    """(step, distance to the next cell face, distance per cell) of the DDA on one axis."""
    if u > 0:
        return 1, (lo + (c + 1) * size - o) * inv, abs(size * inv)
    if u < 0:
        return -1, (lo + c * size - o) * inv, abs(size * inv)
    return 0, np.inf, np.inf
