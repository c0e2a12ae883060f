"""Numba kernel: a tile's camera rays from the lens (depth of field), one pixel at a time.

Imported only by core.kernels.loader (it imports numba). For each pixel it computes what
core.render.lens computes for it, with the same operations in the same order: its lens sample
(``lens_samples``: the sample set's point turned by the hash of the global pixel index), the
aperture point (``concentric_disk`` or ``regular_polygon``, scaled by ``aperture_points``) and
the ray (``lens_rays``: origin on the lens plane, direction with view-axis component 1, the
clip range as Cycles'), so the rays are the numpy ones bit for bit.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT
from .sampling_kernel import hash_pair, rotated

QUARTER_PI = np.pi / 4
HALF_PI = np.pi / 2


@numba.njit(**JIT)
def concentric_disk(u0, u1):
    """core.render.lens.concentric_disk of one (u0, u1) in [0, 1)²: a point of the unit disk."""
    a = 2.0 * u0 - 1.0
    b = 2.0 * u1 - 1.0
    if a == 0 and b == 0:
        return 0.0, 0.0  # r = 0 (numpy's phi there is 0)
    if a * a > b * b:
        r, phi = a, QUARTER_PI * (b / a)
    else:
        r, phi = b, HALF_PI - QUARTER_PI * (a / b)
    return r * math.cos(phi), r * math.sin(phi)


@numba.njit(**JIT)
def regular_polygon(u0, u1, corners, rotation):
    """core.render.lens.regular_polygon of one (u0, u1): a point of the regular polygon."""
    x = u0 * corners
    corner = math.floor(x)
    s = math.sqrt(x - corner)
    t = u1 * s
    s = 1.0 - s
    angle = np.pi / corners
    px, py = (s + t) * math.cos(angle), (s - t) * math.sin(angle)
    turn = rotation + corner * 2.0 * angle
    c, n = math.cos(turn), math.sin(turn)
    return c * px - n * py, n * px + c * py


@numba.njit(**JIT)
def lens_rays(first, last, width, frame, lens, sample, stream_hash, origins, directions, t_min,
              t_max):  # fmt: skip
    """The rays of tile pixels [first, last) (flat, row-major, ``width`` a row) into origins,
    directions (N, 3), t_min, t_max (N,).

    frame (13,) float64: the tile's x0, y0, the frame's width, the pixel-filter offset (x, y),
    the view's left, top, pixel size (x, y), clip_start, clip_end, 1 for an orthographic
    camera, and the lens's focus distance; lens (22,): its radius, ratio, blades (0: a disk),
    rotation, the camera's position (3) and rotation (3, 3, row-major) and 7 unused; sample
    (2,): this sample's point of the lens sample set; stream_hash: splitmix64 of the lens
    samples' per-pixel stream (core.render.lens.lens_samples)."""
    x0, y0, frame_width = frame[0], frame[1], frame[2]
    ortho = frame[11] > 0
    f = frame[12]
    radius, ratio, blades, turn = lens[0], lens[1], lens[2], lens[3]
    for i in range(first, last):
        row = i // width
        col = i - row * width
        image_x = frame[5] + ((x0 + col) + frame[3]) * frame[7]
        image_y = frame[6] - ((y0 + row) + frame[4]) * frame[8]
        pixel = np.uint64(row + y0) * np.uint64(frame_width) + np.uint64(col + x0)
        s0, s1 = hash_pair(pixel, stream_hash)
        u0, u1 = rotated(sample[0], sample[1], s0, s1)
        if blades >= 3:
            lx, ly = regular_polygon(u0, u1, blades, turn)
        else:
            lx, ly = concentric_disk(u0, u1)
        lx *= radius / ratio
        ly *= radius
        if ortho:
            start_x, start_y = image_x + lx, image_y + ly
            slope_x, slope_y = -lx / f, -ly / f
        else:
            start_x, start_y = lx, ly
            slope_x, slope_y = image_x - lx / f, image_y - ly / f
        for k in range(3):
            r0, r1, r2 = lens[7 + 3 * k], lens[8 + 3 * k], lens[9 + 3 * k]
            origins[i, k] = lens[4 + k] + start_x * r0 + start_y * r1
            directions[i, k] = slope_x * r0 + slope_y * r1 - r2
        cosine = 1.0 / math.sqrt(slope_x * slope_x + slope_y * slope_y + 1.0)
        if ortho:
            t_min[i] = frame[9]
            t_max[i] = frame[9] + (frame[10] - frame[9]) * cosine
        else:
            scale = math.sqrt(image_x * image_x + image_y * image_y + 1.0) * cosine
            t_min[i], t_max[i] = frame[9] * scale, frame[10] * scale
