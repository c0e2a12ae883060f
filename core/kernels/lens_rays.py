"""Camera rays from a lens through the compiled kernel (core.kernels.lens_kernel).

``lens_rays_compiled`` gives what core.render.lens.lens_samples and lens_rays give for a tile's
sample (origins, directions, t_min, t_max: the same rays, bit for bit) without their dozens of
passes over the tile's arrays, or None where the kernel is not loaded (core.kernels.loader)
and numpy makes them.
"""

from __future__ import annotations

import numpy as np

from ..render.sampling import splitmix64
from . import loader


def lens_rays_compiled(v, lens, x0, y0, width, height, offset, sample, stream):
    """(origins (N, 3), directions (N, 3), t_min (N,), t_max (N,)) of the pixel block [x0,
    x0 + width) × [y0, y0 + height) of the core.render.camera.View ``v`` through sub-pixel
    ``offset`` from the core.render.lens.Lens ``lens``: ``sample`` (2,) the pixels' point of the
    lens sample set, turned per pixel by the hash of ``stream``; or None."""
    kern = loader.kernels()
    if kern is None:
        return None
    n = width * height
    px, py = v.pixel_size
    frame = np.array(
        [x0, y0, v.width, offset[0], offset[1], v.left, v.top, px, py, v.clip_start, v.clip_end,
         float(v.ortho), lens.focus_distance],
        np.float64,
    )  # fmt: skip
    optics = np.zeros(22)
    optics[:4] = lens.radius, lens.ratio, lens.blades, lens.rotation
    optics[4:7] = v.position
    optics[7:16] = np.asarray(v.rotation, np.float64).ravel()
    stream_hash = splitmix64(np.uint64(stream & 0xFFFFFFFFFFFFFFFF))
    origins, directions = np.empty((n, 3)), np.empty((n, 3))
    t_min, t_max = np.empty(n), np.empty(n)
    point = np.asarray(sample, np.float64)
    try:
        kern.lens.lens_rays(
            0, n, width, frame, optics, point, stream_hash, origins, directions, t_min, t_max
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    return origins, directions, t_min, t_max
