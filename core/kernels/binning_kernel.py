"""Numba kernel: spheres binned into the screen tiles of a pinhole pixel grid.

The bounds of core.trace.footprint.bin_spheres (exact silhouette rectangles from the planes
through the eye tangent to each sphere, padded by PAD; spheres crossing the camera plane go to
the ``always`` list, spheres wholly behind it are dropped), computed per sphere in one pass
instead of numpy's pair expansion and sort. Each tile's list is then sorted by ``key`` (the
pixel kernel's nearest-first order). Imported only by core.kernels.loader (it imports numba).
"""

from __future__ import annotations

import math

import numba
import numpy as np

JIT = {"nogil": True, "cache": True, "error_model": "numpy"}


@numba.njit(**JIT)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(**JIT)
def _silhouette_range(gx, gy, gz, r2, n0, n1, pad):
    """(lo, hi, ok): footprint.silhouette_bounds for one sphere, n0 = d0 × dv, n1 = du × dv."""
    a = gx * n0[0] + gy * n0[1] + gz * n0[2]
    b = gx * n1[0] + gy * n1[1] + gz * n1[2]
    n11 = n1[0] * n1[0] + n1[1] * n1[1] + n1[2] * n1[2]
    n01 = n0[0] * n1[0] + n0[1] * n1[1] + n0[2] * n1[2]
    n00 = n0[0] * n0[0] + n0[1] * n0[1] + n0[2] * n0[2]
    qa = b * b - r2 * n11
    qb = a * b - r2 * n01
    qc = a * a - r2 * n00
    root = math.sqrt(max(qb * qb - qa * qc, 0.0))
    x1 = (-qb - root) / qa
    x2 = (-qb + root) / qa
    lo, hi = min(x1, x2), max(x1, x2)
    span = abs(hi - lo) + abs(lo) + abs(hi) + 1
    return lo - pad * span, hi + pad * span, qa > 0


@numba.njit(**JIT)
def bin_pinhole(eye, d0, dx, dy, width, height, tile_w, tile_h, centers, radii, key, pad):
    """(start (tiles + 1,), items (K,), always (A,)) int64: CSR of the spheres (centers (M, 3),
    radii (M,)) each tile of the width × height pinhole grid (eye, d0 + x·dx + y·dy) may see,
    each tile's list by ascending key (M,); ``always``: spheres every tile must test."""
    tiles_x = (width + tile_w - 1) // tile_w
    tiles_y = (height + tile_h - 1) // tile_h
    m = len(radii)
    normal = _cross(dx, dy)
    nn = math.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
    facing = d0[0] * normal[0] + d0[1] * normal[1] + d0[2] * normal[2]
    sign = 1.0 if facing > 0 else (-1.0 if facing < 0 else 0.0)
    nx0, nx1 = _cross(d0, dy), _cross(dx, dy)
    ny0, ny1 = _cross(d0, dx), _cross(dy, dx)
    box = np.full((m, 4), -1, dtype=np.int64)  # first / last tile column, row; -1: not binned
    is_always = np.zeros(m, dtype=np.bool_)
    count = np.zeros(tiles_x * tiles_y + 1, dtype=np.int64)
    n_always = 0
    for j in range(m):
        gx, gy, gz = centers[j, 0] - eye[0], centers[j, 1] - eye[1], centers[j, 2] - eye[2]
        r = radii[j]
        side = (gx * normal[0] + gy * normal[1] + gz * normal[2]) * sign
        reach = r * nn * (1 + pad)
        front = side > reach
        behind = side < -reach
        x_lo, x_hi, ok_x = _silhouette_range(gx, gy, gz, r * r, nx0, nx1, pad)
        y_lo, y_hi, ok_y = _silhouette_range(gx, gy, gz, r * r, ny0, ny1, pad)
        front = front and ok_x and ok_y
        if not front:
            if not behind:
                is_always[j] = True
                n_always += 1
            continue
        # pixels x in [ceil(x_lo), floor(x_hi)] are inside the rectangle; tiles cover them
        tx0 = math.floor(min(max(math.ceil(x_lo), 0.0), float(width)) / tile_w)
        tx1 = math.floor(min(max(math.floor(x_hi), -1.0), width - 1.0) / tile_w)
        ty0 = math.floor(min(max(math.ceil(y_lo), 0.0), float(height)) / tile_h)
        ty1 = math.floor(min(max(math.floor(y_hi), -1.0), height - 1.0) / tile_h)
        if not (tx1 >= tx0 and ty1 >= ty0 and x_hi >= 0 and x_lo <= width - 1):
            continue
        if not (y_hi >= 0 and y_lo <= height - 1):
            continue
        box[j, 0], box[j, 1], box[j, 2], box[j, 3] = int(tx0), int(tx1), int(ty0), int(ty1)
        for ty in range(int(ty0), int(ty1) + 1):
            for tx in range(int(tx0), int(tx1) + 1):
                count[ty * tiles_x + tx + 1] += 1
    start = np.cumsum(count)
    items = np.empty(start[-1], dtype=np.int64)
    fill = start[:-1].copy()
    always = np.empty(n_always, dtype=np.int64)
    a = 0
    for j in range(m):
        if is_always[j]:
            always[a] = j
            a += 1
        if box[j, 0] < 0:
            continue
        for ty in range(box[j, 2], box[j, 3] + 1):
            for tx in range(box[j, 0], box[j, 1] + 1):
                tile = ty * tiles_x + tx
                items[fill[tile]] = j
                fill[tile] += 1
    for tile in range(tiles_x * tiles_y):  # nearest first: by key, ties by index (stable)
        s0, s1 = start[tile], start[tile + 1]
        if s1 - s0 > 1:
            part = items[s0:s1].copy()
            order = np.argsort(key[part], kind="mergesort")
            for k in range(s1 - s0):
                items[s0 + k] = part[order[k]]
    return start, items, always


@numba.njit(**JIT)
def box_lists(items, lo, hi, nx, ny, start, out):
    """core.trace.binning.bin_boxes in two passes over the boxes: items (K,) int64, each
    covering the inclusive box of cells lo[:, k]..hi[:, k] (3, K) int64 (x first) of a grid of
    nx × ny × nz cells (row-major, x fastest). start (cells + 1,) int64 zeros in, the CSR
    starts out; out (P,) int64 the items per cell, in the given order (P: the boxes' cells)."""
    for k in range(len(items)):
        for z in range(lo[2, k], hi[2, k] + 1):
            for y in range(lo[1, k], hi[1, k] + 1):
                row = (z * ny + y) * nx
                for x in range(lo[0, k], hi[0, k] + 1):
                    start[row + x + 1] += 1
    for c in range(1, len(start)):
        start[c] += start[c - 1]
    fill = start[:-1].copy()
    for k in range(len(items)):
        item = items[k]
        for z in range(lo[2, k], hi[2, k] + 1):
            for y in range(lo[1, k], hi[1, k] + 1):
                row = (z * ny + y) * nx
                for x in range(lo[0, k], hi[0, k] + 1):
                    out[fill[row + x]] = item
                    fill[row + x] += 1
