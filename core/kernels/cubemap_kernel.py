"""Numba kernel: nearest hits and occlusion of rays through a cube map around one point (float64).

Imported only by core.kernels.loader (it imports numba). Per ray it does what
core.trace.cubemap.CubeMap's numpy rounds do for it: find its cell on the cube's face grids
(core.trace.cubefaces.grid_cells), test the cell's spheres in their (key, index) order with the
root of core.trace.roots (core.kernels.camera_kernel.sphere_root: the same operations in the
same order, so t and the index are bit for bit those of brute force; ties to the smaller index,
as camera_kernel.nearer), and stop once the best hit (or the interval's end) lies before the
next item's bound, or, for occlusion, at the first hit. It reads the map's own numpy tables;
the numpy-side set-up is core.kernels.cubemap_query.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import MISS_SLACK, sphere_root

JIT = {"nogil": True, "cache": True, "error_model": "numpy"}
BLOCK = 128  # rays whose cells are found before their sphere tests


@numba.njit(**JIT)
def cube_cell(dx, dy, dz, rotation, turn, faces):
    """The cell id of the unit direction (dx, dy, dz) on the face grids, or -1 off them (the
    cell core.trace.cubefaces.grid_cells finds, or a neighbour within rounding of a border:
    every sphere's cells reach past its footprint by far more, core.trace.footprint.PAD).

    rotation (3, 3): the cube's frame (d' = d @ rotation), used when ``turn``; faces (6, 7):
    per face u0, v0, 1/du, 1/dv, nx, ny, offset of its grid (core.trace.cubefaces.FaceGrid),
    NaN for a face without one. The major axis is the first of equal largest components."""
    if turn:
        x = dx * rotation[0, 0] + dy * rotation[1, 0] + dz * rotation[2, 0]
        y = dx * rotation[0, 1] + dy * rotation[1, 1] + dz * rotation[2, 1]
        z = dx * rotation[0, 2] + dy * rotation[1, 2] + dz * rotation[2, 2]
    else:
        x, y, z = dx, dy, dz
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax >= ay and ax >= az:
        major, along, u, v = 0, x, y, z
    elif ay >= az:
        major, along, u, v = 1, y, z, x
    else:
        major, along, u, v = 2, z, x, y
    if not (along != 0 and math.isfinite(along)):
        return -1
    face = 2 * major + (1 if along > 0 else 0)
    u0 = faces[face, 0]
    if u0 != u0:  # no grid on this face: nothing to meet
        return -1
    inv = 1.0 / abs(along)
    ix = np.floor((u * inv - u0) * faces[face, 2])  # a float: NaN fails the tests below
    iy = np.floor((v * inv - faces[face, 1]) * faces[face, 3])
    nx, ny = faces[face, 4], faces[face, 5]
    if not (ix >= 0 and ix < nx and iy >= 0 and iy < ny):
        return -1
    return int(faces[face, 6] + iy * nx + ix)


@numba.njit(**JIT)
def blocked_in_cell(
    own, ox, oy, oz, ux, uy, uz, size, t_lo, t_hi, cell, start, items, next_bound, rows, base
):
    """Whether a ray along the unit (ux, uy, uz) (direction length ``size``, interval (t_lo,
    t_hi)) in cell ``cell`` hits a sphere: ``trace_rays``' occlusion test, its cell's spheres in
    (key, index) order until the first hit or until the next item's bound lies past the
    interval. The ray starts at the map's point (own False: the rows hold f = e - c and C), or
    at its own origin (ox, oy, oz) within the reach of a map with reach (own True: the rows hold
    -c and NaN, f = o + (-c), C per pair). start, items, next_bound, rows: the map's tables
    (``trace_rays``); base: the row of its sphere 0 in ``rows`` (tables of several maps
    stacked)."""
    s_max = t_hi * size  # no hit lies beyond it
    for s in range(start[cell], start[cell + 1]):
        j = base + int(items[s])
        fx, fy, fz = rows[j, 0], rows[j, 1], rows[j, 2]
        if own:
            fx, fy, fz = ox + fx, oy + fy, oz + fz
        radius = rows[j, 3]
        t = sphere_root(
            fx, fy, fz, ux, uy, uz, radius, radius * radius * (1 + MISS_SLACK), rows[j, 4], size,
            t_lo, t_hi,
        )  # fmt: skip
        if t < np.inf:
            return True
        if not next_bound[s] < s_max:
            return False
    return False


@numba.njit(**JIT)
def trace_rays(
    lo,
    hi,
    origins,
    directions,
    length,
    ok,
    t_min,
    t_max,
    rotation,
    turn,
    faces,
    start,
    items,
    next_bound,
    rows,
    nearest,
    out_t,
    out_i,
    blocked,
):
    """Rays [lo, hi): nearest hits into out_t, out_i (``nearest``) or occlusion into blocked.

    origins (0, 3): every ray starts at the map's point; else (N, 3) or (1, 3) (one for all):
    the rays' own origins, within the map's reach of its point. directions (N, 3),
    length (N,) (|d|, core.trace.rays.RaySet.length), ok (N,) bool; t_min, t_max (N,) or (1,)
    for one value, in units of the directions. rotation, turn, faces: the cube's frame and face
    grids (``cube_cell``); start (cells + 1,) int64, items (K,) int32, next_bound (K,) float64:
    each cell's spheres in (key, index) order and, per item, a lower bound of the distance of
    any hit of the items after it (inf for a cell's last). rows (M, 5): per sphere f = e - c
    and C (origins (0, 3)), or -c and NaN (own origins: f = o + (-c), C per pair), then r, as
    CubeMap's numpy rounds keep them (fx, fy, fz, r, C). out_t (N,) float64, out_i (N,) int64
    (written where a ray hits) and blocked (N,) bool (set where it is blocked).
    """
    own = origins.shape[0] > 0
    per_origin = origins.shape[0] > 1
    per_min = t_min.shape[0] > 1
    per_max = t_max.shape[0] > 1
    ox, oy, oz = 0.0, 0.0, 0.0  # not own: the rows hold f itself
    unit = np.empty((BLOCK, 3))
    cells = np.empty(BLOCK, dtype=np.int64)
    for b0 in range(lo, hi, BLOCK):
        b1 = min(b0 + BLOCK, hi)
        # First the block's unit directions and cells (independent per ray: they overlap in
        # the CPU), then its rays' sphere tests (measured: 10-20 % faster than ray by ray).
        for k in range(b0, b1):
            cells[k - b0] = -1
            if ok[k]:
                size = length[k]
                ux = directions[k, 0] / size
                uy = directions[k, 1] / size
                uz = directions[k, 2] / size
                unit[k - b0, 0], unit[k - b0, 1], unit[k - b0, 2] = ux, uy, uz
                cells[k - b0] = cube_cell(ux, uy, uz, rotation, turn, faces)  # no overflow
        for k in range(b0, b1):
            cell = cells[k - b0]
            if cell < 0:
                continue
            s0, s1 = start[cell], start[cell + 1]
            if s0 == s1:
                continue
            ux, uy, uz = unit[k - b0, 0], unit[k - b0, 1], unit[k - b0, 2]
            size = length[k]
            t_lo = t_min[k] if per_min else t_min[0]
            t_hi = t_max[k] if per_max else t_max[0]
            if own:
                row = k if per_origin else 0
                ox, oy, oz = origins[row, 0], origins[row, 1], origins[row, 2]
            if not nearest:
                if blocked_in_cell(
                    own, ox, oy, oz, ux, uy, uz, size, t_lo, t_hi, cell, start, items,
                    next_bound, rows, 0,
                ):  # fmt: skip
                    blocked[k] = True
                continue
            s_max = t_hi * size  # no hit lies beyond it
            best_t = np.inf
            best_i = -1
            for s in range(s0, s1):
                j = int(items[s])
                fx, fy, fz = rows[j, 0], rows[j, 1], rows[j, 2]
                if own:
                    fx, fy, fz = ox + fx, oy + fy, oz + fz
                radius = rows[j, 3]
                t = sphere_root(
                    fx, fy, fz, ux, uy, uz, radius, radius * radius * (1 + MISS_SLACK), rows[j, 4],
                    size, t_lo, t_hi,
                )  # fmt: skip
                bound = next_bound[s]
                if t < best_t or (t == best_t and j < best_i and t < np.inf):  # as nearer
                    best_t, best_i = t, j
                if not (bound < s_max and best_t * size >= bound):
                    break  # no later item can be nearer, nor tie
            if best_i >= 0:
                out_t[k] = best_t
                out_i[k] = best_i


@numba.njit(**JIT)
def farthest_origin(origins, ok, eye):
    """The largest |o - eye|² (float64, computed as (q0² + q1²) + q2², q = o - eye) over the
    origins (N, 3) (or (1, 3): one for all) of the ok (N,) rays; 0 when none is ok."""
    one = origins.shape[0] == 1
    worst = 0.0
    for k in range(ok.shape[0]):
        if ok[k]:
            row = 0 if one else k
            q0 = origins[row, 0] - eye[0]
            q1 = origins[row, 1] - eye[1]
            q2 = origins[row, 2] - eye[2]
            s = q0 * q0 + q1 * q1 + q2 * q2
            if s > worst:
                worst = s
    return worst
