"""Numba kernel: the unoccluded fraction of cosine-weighted directions (uniform world, AO).

Imported only by core.kernels.loader (it imports numba). For each point it makes the rays that
core.render.world_light.unoccluded_fraction makes, with the same operations in the same order
(core.lights.orthonormal_basis, core.sampling.rotated, core.lights.cosine_hemisphere, the
lift along the normal, core.trace.rays' direction lengths), and walks each through the grid
(core.kernels.grid_kernel.walk, brute force's answers): the rays never go to memory, and the
fraction equals the numpy path's for the same samples.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT, orthonormal_basis, ray_length
from .grid_kernel import walk
from .sampling_kernel import rotated

TWO_PI = 2 * np.pi  # as numpy evaluates 2 * np.pi * u


@numba.njit(**JIT)
def unoccluded_counts(
    first,
    last,
    points,
    normals,
    lift,
    base,
    shift,
    distance,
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
    free,
):
    """free[n] = how many of the S directions from point n reach ``distance`` unblocked, for
    the points [first, last).

    points, normals (N, 3) (unit normals); lift (N,): the rays start at p + n·lift; base (S, 2)
    the stratified sample set, shift (N, 2) each point's rotation of it; distance: the rays'
    t_max (inf for the world light); the grid and spheres as in grid_kernel.traverse.
    free (N,) float64: written for these points only.
    """
    for i in range(first, last):
        free[i] = free_directions(
            points[i, 0], points[i, 1], points[i, 2], normals[i, 0], normals[i, 1],
            normals[i, 2], lift[i], base, shift[i, 0], shift[i, 1], distance, lo, cell, res,
            cell_start, cell_items, big, centers, radii, miss_l2, scene,
        )  # fmt: skip


@numba.njit(**JIT)
def free_directions(
    px,
    py,
    pz,
    nx,
    ny,
    nz,
    h,
    base,
    shift_u,
    shift_v,
    distance,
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
):
    """How many of the S directions of base (S, 2), rotated by (shift_u, shift_v), reach
    ``distance`` unblocked from the point (px, py, pz) with unit normal (nx, ny, nz), the rays
    starting at p + n·h (``unoccluded_counts`` for one point), as a float."""
    (e1x, e1y, e1z), (e2x, e2y, e2z) = orthonormal_basis(nx, ny, nz)
    ox, oy, oz = px + nx * h, py + ny * h, pz + nz * h
    count = 0.0
    for k in range(base.shape[0]):
        # core.sampling.rotated, then core.lights.cosine_hemisphere
        u0, u1 = rotated(base[k, 0], base[k, 1], shift_u, shift_v)
        r = math.sqrt(u0)
        phi = TWO_PI * u1
        a = r * math.cos(phi)
        b = r * math.sin(phi)
        c = math.sqrt(max(0.0, 1 - u0))
        dx = (e1x * a + e2x * b) + nx * c
        dy = (e1y * a + e2y * b) + ny * c
        dz = (e1z * a + e2z * b) + nz * c
        ln = ray_length(ox, oy, oz, dx, dy, dz, 0.0, distance)
        if ln == 0:
            count += 1.0  # a ray that cannot hit anything is not blocked
            continue
        _, j = walk(
            ox, oy, oz, dx / ln, dy / ln, dz / ln, ln, 0.0, distance, lo, cell, res,
            cell_start, cell_items, big, centers, radii, miss_l2, scene, True,
        )  # fmt: skip
        if j < 0:
            count += 1.0
    return count
