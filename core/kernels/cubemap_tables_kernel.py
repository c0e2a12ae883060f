"""Numba kernel: a cube map's tables from its cell lists: the float64 query rows and bounds,
and the spheres nothing shades from the map's point.

Imported only by core.kernels.loader (it imports numba). Each function is
core.trace.cubemap.CubeMap's numpy arithmetic (``_tables``, ``_next_bounds``, ``unshadowed``)
per sphere or per item, with the same operations in the same order, over a range of spheres or
of cells, so that callers can split the work over threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT
from .cubemap_build_kernel import _maximum


@numba.njit(**JIT)
def sphere_rows(eye, c, r, lo, hi, from_eye, rows):
    """rows (M, 5) float64 of spheres [lo, hi): (f, r, C) with f = eye - c and C = (|f| - r)·
    (|f| + r) where ``from_eye`` (a map with reach 0), else (-c, r, NaN). eye (3,), c (M, 3),
    r (M,)."""
    for i in range(lo, hi):
        if from_eye:
            fx, fy, fz = eye[0] - c[i, 0], eye[1] - c[i, 1], eye[2] - c[i, 2]
            fl = math.sqrt(fx * fx + fy * fy + fz * fz)
            rows[i, 4] = (fl - r[i]) * (fl + r[i])
        else:
            fx, fy, fz = -c[i, 0], -c[i, 1], -c[i, 2]
            rows[i, 4] = np.nan
        rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3] = fx, fy, fz, r[i]


@numba.njit(**JIT)
def next_bounds(start, items, key, slack, lo, hi, items32, bounds):
    """For the items of cells [lo, hi): items32 (K,) int32 the sphere, bounds (K,) float64 the
    next item's key lowered by slack + 1e-9 relative, rounded down to a float32 (inf for a
    cell's last item). start (cells + 1,), items (K,), key (K,)."""
    down = np.float32(-np.inf)
    for cell in range(lo, hi):
        end = start[cell + 1]
        for i in range(start[cell], end):
            items32[i] = items[i]
            if i == end - 1:
                nxt = np.inf
            else:
                k = key[i + 1]
                nxt = k - (slack + 1e-9 * abs(k))
            low = np.float32(nxt)
            if low > nxt:
                low = np.nextafter(low, down)
            bounds[i] = np.float64(low)


@numba.njit(**JIT)
def shade_bounds(eye, c, r, lo, hi, eye_max, bound):
    """bound (M,) of spheres [lo, hi): the farthest a point of sphere i facing eye lies from
    eye, sqrt(|g|² - r²) (|g| as core.trace.roots.norm3), plus the shadow offset's slack
    1e-9·(|g| + eye_max + max|c| + r). eye (3,), c (M, 3), r (M,)."""
    for i in range(lo, hi):
        x, y, z = c[i, 0] - eye[0], c[i, 1] - eye[1], c[i, 2] - eye[2]
        m = _maximum(_maximum(abs(x), abs(y)), abs(z))
        inv = 1.0 / m
        inv = inv if inv <= 2.0**900 or inv != inv else 2.0**900
        x, y, z = x * inv, y * inv, z * inv
        dist = math.sqrt(x * x + y * y + z * z) / inv
        c_max = _maximum(_maximum(abs(c[i, 0]), abs(c[i, 1])), abs(c[i, 2]))
        slack = 1e-9 * (dist + eye_max + c_max + r[i])
        bound[i] = math.sqrt(_maximum((dist - r[i]) * (dist + r[i]), 0.0)) + slack


@numba.njit(**JIT)
def mark_shaded(start, items, key, bound, lo, hi, shaded):
    """shaded (M,) bool set for the spheres of cells [lo, hi) with a rival there: an item
    before them, or the next item keyed within their ``bound``."""
    for cell in range(lo, hi):
        first, end = start[cell], start[cell + 1]
        for i in range(first, end):
            nxt = key[i + 1] if i + 1 < end else np.inf
            if i > first or nxt <= bound[items[i]]:
                shaded[items[i]] = True
