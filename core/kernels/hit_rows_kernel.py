"""Numba kernel: hit positions and unit normals of a camera grid's sphere hits (float64).

Imported only by core.kernels.loader (it imports numba). For each hit pixel it rebuilds the
pixel's ray as core.backends.analytic.grid_rays does ((base + y·dy) + x·dx) and the hit record
as AnalyticBackend._hits does (v = (o - c) + t·d, n = v / |v| (|v| = 0: 1), p = n·r + c), the
same operations in the same order (no fastmath: LLVM contracts nothing into fused
multiply-adds), so positions and normals are bit for bit those of the numpy record.
"""

from __future__ import annotations

import math

import numba

JIT = {"nogil": True, "cache": True, "error_model": "numpy"}


@numba.njit(**JIT)
def sphere_hit_rows(lo, hi, index, width, rays, pinhole, t, prim, centers, radii, position, normal):
    """Fill rows [lo, hi) of position (K, 3) and normal (K, 3) float64 (world units; normals
    unit length, outward).

    index (K,) int64: flat pixel indices (row-major, width pixels a row) of the hits; rays
    (6, 3): origin, origin_dx, origin_dy, direction, direction_dx, direction_dy of the grid
    (core.trace.raygrid.RayGrid); pinhole: every ray starts at the origin (origin_dx, origin_dy
    unused); t (H·W,) float64: the hits' ray parameters, in units of the grid's directions;
    prim (H·W,) int64: the hit sphere per pixel (>= 0 at the given pixels); centers (M, 3),
    radii (M,) float64: the spheres prim indexes.
    """
    for k in range(lo, hi):
        p = index[k]
        (ox, oy, oz), (dx, dy, dz) = grid_ray(rays, pinhole, p, width)
        j = prim[p]
        (nx, ny, nz), (px, py, pz) = sphere_hit(
            ox, oy, oz, dx, dy, dz, t[p], centers[j, 0], centers[j, 1], centers[j, 2], radii[j]
        )
        normal[k, 0], normal[k, 1], normal[k, 2] = nx, ny, nz
        position[k, 0], position[k, 1], position[k, 2] = px, py, pz


@numba.njit(**JIT)
def grid_ray(rays, pinhole, p, width):
    """(origin, direction) (3 floats each) of pixel p (flat, row-major, ``width`` a row) of the
    grid whose vectors are rays (6, 3) (core.trace.raygrid.RayGrid.vectors; pinhole: every ray
    starts at the origin), as RayGrid.rays makes them: (v0 + y·v_dy) + x·v_dx."""
    o0, odx, ody, d0, ddx, ddy = rays[0], rays[1], rays[2], rays[3], rays[4], rays[5]
    row = p // width
    y = float(row)
    x = float(p - row * width)
    dx = (d0[0] + y * ddy[0]) + x * ddx[0]
    dy = (d0[1] + y * ddy[1]) + x * ddx[1]
    dz = (d0[2] + y * ddy[2]) + x * ddx[2]
    if pinhole:
        return (o0[0], o0[1], o0[2]), (dx, dy, dz)
    ox = (o0[0] + y * ody[0]) + x * odx[0]
    oy = (o0[1] + y * ody[1]) + x * odx[1]
    oz = (o0[2] + y * ody[2]) + x * odx[2]
    return (ox, oy, oz), (dx, dy, dz)


@numba.njit(**JIT)
def sphere_hit(ox, oy, oz, dx, dy, dz, t, cx, cy, cz, r):
    """(unit outward normal, position) (3 floats each) of the hit at t of the ray o + t·d on
    the sphere (c, r): v = (o - c) + t·d, n = v / |v| (|v| = 0: v), p = n·r + c."""
    vx = (ox - cx) + t * dx
    vy = (oy - cy) + t * dy
    vz = (oz - cz) + t * dz
    length = math.sqrt(vx * vx + vy * vy + vz * vz)
    if length == 0:
        length = 1.0
    nx, ny, nz = vx / length, vy / length, vz / length
    return (nx, ny, nz), (nx * r + cx, ny * r + cy, nz * r + cz)
