"""Numba kernel: samples of a point or spot light with a radius and soft falloff (Cycles' disk
facing the shaded point), one point at a time.

Imported only by core.kernels.loader (it imports numba). The arithmetic is core.lights'
``_sphere_or_disk`` (soft falloff) with its operations in the same order, so directions,
sample points and weights are the numpy path's, without its dozen passes over (N, 3) arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT, orthonormal_basis

TWO_PI = 2 * np.pi  # as numpy evaluates 2 * np.pi * u


@numba.njit(**JIT)
def disk_samples(first, last, c, r, radiance, p, n, u, direction, position, weight):
    """For points [first, last): the sample of the disk of radius r (> 0) around c (3,) facing
    each point p (N, 3) (unit normals n (N, 3)) picked by u (N, 2) in [0, 1): the unit
    direction (N, 3) from p towards it, the sample's position (N, 3) and its weight (N,)
    (radiance per unit power × cos at p × cos at the disk × disk area / distance²)."""
    for i in range(first, last):
        (dx, dy, dz), (qx, qy, qz), w = disk_sample(
            c[0], c[1], c[2], r, radiance, p[i, 0], p[i, 1], p[i, 2], n[i, 0], n[i, 1],
            n[i, 2], u[i, 0], u[i, 1],
        )  # fmt: skip
        direction[i, 0], direction[i, 1], direction[i, 2] = dx, dy, dz
        position[i, 0], position[i, 1], position[i, 2] = qx, qy, qz
        weight[i] = w


@numba.njit(**JIT)
def disk_sample(cx, cy, cz, r, radiance, px, py, pz, nx, ny, nz, u0, u1):
    """``disk_samples`` for one point: (direction (3 floats), position (3 floats), weight)."""
    area = np.pi * r * r
    vx, vy, vz = cx - px, cy - py, cz - pz
    dist = math.sqrt((vx * vx + vy * vy) + vz * vz)
    dd = dist if dist > 0 else 1.0
    ax, ay, az = -vx / dd, -vy / dd, -vz / dd  # from the light towards p
    (e1x, e1y, e1z), (e2x, e2y, e2z) = orthonormal_basis(ax, ay, az)
    rho = r * math.sqrt(u0)
    phi = TWO_PI * u1
    a = rho * math.cos(phi)
    b = rho * math.sin(phi)
    qx = (cx + e1x * a) + e2x * b
    qy = (cy + e1y * a) + e2y * b
    qz = (cz + e1z * a) + e2z * b
    wx, wy, wz = qx - px, qy - py, qz - pz
    t = math.sqrt((wx * wx + wy * wy) + wz * wz)
    if not t > 0:
        t = np.inf
    dx, dy, dz = wx / t, wy / t, wz / t
    cos_l = abs((ax * dx + ay * dy) + az * dz)
    cos_p = max((nx * dx + ny * dy) + nz * dz, 0.0)
    return (dx, dy, dz), (qx, qy, qz), radiance * cos_p * cos_l * area / (t * t)
