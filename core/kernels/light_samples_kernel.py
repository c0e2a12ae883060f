"""Numba kernel: samples of a point or spot light with a radius and soft falloff (Cycles' disk
facing the shaded point) and of an area light, and a spot's cone, one point at a time.

Imported only by core.kernels.loader (it imports numba). The arithmetic is core.lights'
(``_sphere_or_disk`` with soft falloff, ``_area`` with ``spread_attenuation``,
``spot_attenuation``) with its operations in the same order, so directions, sample points and
weights are the numpy path's, without its dozen passes over (N, 3) arrays.

An area or spot light is one row of floats (``lights`` (L, COLUMNS), the rest of the row the
caller's): from AREA_COLUMN its world extent (core.lights.area_extent: len_u, axis_u (3),
len_v, axis_v (3)), its emitting side's normal (3), 1 for a disk or ellipse, invarea/π, its
area and its spread (0: none, 1: a spread of 0, 2: tan(spread/2) and the soft box's norm
follow); from SPOT_COLUMN 1 for a spot, its frame (core.lights.spot_frame, row-major),
cos(spot_size/2) and spot_blend. A sun with an angle: the direction towards it first, from
AREA_COLUMN its cone's basis e1, e2 (core.lights.orthonormal_basis of that direction), the
cosine of its half angle and its weight per unit cos θ (core.lights._sun's
radiance·2π·(1 - cos)).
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


AREA_COLUMN = 12  # where an area light's numbers start in its row (see the module)
SPOT_COLUMN = 29  # where a spot's start
COLUMNS = 41  # the row's length


@numba.njit(**JIT)
def area_sample(lights, li, px, py, pz, nx, ny, nz, u0, u1):
    """The sample of area light ``li`` (its row of ``lights``: position (3) first) picked by
    (u0, u1) in [0, 1)² for the point p with unit normal n: the unit direction from p towards
    it and its position (3 floats each) and its weight (radiance per unit power × spread × cos
    at p × cos at the light × area / distance²; 0 on the light's back side), as
    core.lights._area."""
    a = AREA_COLUMN
    cx, cy, cz = lights[li, 0], lights[li, 1], lights[li, 2]
    if lights[li, a + 11] > 0:  # a disk or an ellipse
        rho = math.sqrt(u0) * 0.5
        phi = TWO_PI * u1
        su, sv = rho * math.cos(phi), rho * math.sin(phi)
    else:
        su, sv = u0 - 0.5, u1 - 0.5
    fu, fv = su * lights[li, a], sv * lights[li, a + 4]
    qx = (cx + fu * lights[li, a + 1]) + fv * lights[li, a + 5]
    qy = (cy + fu * lights[li, a + 2]) + fv * lights[li, a + 6]
    qz = (cz + fu * lights[li, a + 3]) + fv * lights[li, a + 7]
    vx, vy, vz = qx - px, qy - py, qz - pz
    t = math.sqrt((vx * vx + vy * vy) + vz * vz)
    if not t > 0:
        t = np.inf
    dx, dy, dz = vx / t, vy / t, vz / t
    gx, gy, gz = lights[li, a + 8], lights[li, a + 9], lights[li, a + 10]
    cos_l = -((dx * gx + dy * gy) + dz * gz)
    if not ((cx - px) * gx + (cy - py) * gy) + (cz - pz) * gz <= 0:  # behind the light
        return (dx, dy, dz), (qx, qy, qz), 0.0
    w = lights[li, a + 12] * spread(
        lights[li, a + 14], lights[li, a + 15], lights[li, a + 16], cos_l
    )
    cos_p = max((nx * dx + ny * dy) + nz * dz, 0.0)
    w = (((w * cos_p) * max(cos_l, 0.0)) * lights[li, a + 13]) / (t * t)
    return (dx, dy, dz), (qx, qy, qz), w


@numba.njit(**JIT)
def spread(mode, tan_half, norm, cos_a):
    """core.lights.spread_attenuation at emission cosine cos_a: mode 0 (spread π) 1, mode 1
    (spread 0) π within the normal's direction, mode 2 Cycles' soft box."""
    if mode == 0:
        return 1.0
    if mode == 1:
        return np.pi if cos_a > 0.9999997 else 0.0
    tan_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a)) / cos_a
    return max((tan_half - tan_a) * norm, 0.0)


@numba.njit(**JIT)
def spot_cone(lights, li, sx, sy, sz, px, py, pz):
    """Spot ``li``'s cone factor for light leaving (sx, sy, sz) towards p, as
    core.lights.spot_attenuation (1 for a light that is no spot)."""
    b = SPOT_COLUMN
    if not lights[li, b] > 0:
        return 1.0
    rx, ry, rz = px - sx, py - sy, pz - sz
    f = b + 1  # the frame, row-major: f + 3·i + j
    l0 = (rx * lights[li, f] + ry * lights[li, f + 3]) + rz * lights[li, f + 6]
    l1 = (rx * lights[li, f + 1] + ry * lights[li, f + 4]) + rz * lights[li, f + 7]
    l2 = -((rx * lights[li, f + 2] + ry * lights[li, f + 5]) + rz * lights[li, f + 8])
    z = l2 / max(math.sqrt((l0 * l0 + l1 * l1) + l2 * l2), 1e-300)
    cos_half, blend = lights[li, b + 10], lights[li, b + 11]
    x = z - cos_half
    if blend == 0:
        return 1.0 if x > 0 else 0.0
    x = min(max(x / ((1.0 - cos_half) * blend), 0.0), 1.0)
    return x * x * (3 - 2 * x)


@numba.njit(**JIT)
def sun_sample(lights, li, nx, ny, nz, u0, u1):
    """The direction (3 floats) in the cone of sun ``li`` (see the module) picked by (u0, u1)
    in [0, 1)² and its weight at a point of unit normal n, as core.lights._sun
    (core.lights.cone_directions)."""
    a = AREA_COLUMN
    cos_max = lights[li, a + 6]
    cos_t = 1.0 - u0 * (1.0 - cos_max)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    phi = TWO_PI * u1
    x, y = sin_t * math.cos(phi), sin_t * math.sin(phi)
    dx = (lights[li, a] * x + lights[li, a + 3] * y) + lights[li, 0] * cos_t
    dy = (lights[li, a + 1] * x + lights[li, a + 4] * y) + lights[li, 1] * cos_t
    dz = (lights[li, a + 2] * x + lights[li, a + 5] * y) + lights[li, 2] * cos_t
    cos = max((nx * dx + ny * dy) + nz * dz, 0.0)
    return (dx, dy, dz), lights[li, a + 7] * cos
