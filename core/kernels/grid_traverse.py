"""Arbitrary rays through the uniform grid with the compiled kernel: set-up in numpy, rays in numba.

``traverse_compiled`` answers what core.trace.grid.Grid's numpy traversal answers (nearest or
occlusion), bit for bit as brute force (core.kernels.grid_kernel), or returns False where the
kernel does not apply and the caller takes the numpy path: no kernel loaded (core.kernels.loader),
rays or spheres not in float64, data outside core.trace.roots.safe_range (numpy's scaled
formulas).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..trace.threads import default_workers, ray_chunks, run_chunks
from . import loader
from .arrays import plain

CHUNKS_PER_WORKER = 4  # rays are split into this many chunks per worker (load balance)
CHUNK_RAYS = (1024, 1 << 15)  # ... of this many rays at least and at most
SORTED_RAYS = 1 << 14  # from this many rays with origins of their own, walk them in Z-order
SORTED_BYTES = 1 << 23  # ... when the grid's tables and spheres outgrow the caches (measured:
# 2-3x faster walks at 100 k spheres, about 12 MB; a loss at 10 k, about 1 MB, and for
# coherent camera rays)


_constants = weakref.WeakKeyDictionary()  # grid -> (radii, miss_l2, scene), see sphere_constants


def sphere_constants(grid, centers, radii):
    """(miss_l2 (M,), scene): the kernels' per-sphere r²·(1 + MISS_SLACK) and the rounding
    slack's scale max |centre coordinate| + max radius, computed once per grid and spheres (a
    kept grid serves every tile of a frame)."""
    kept = _constants.get(grid)
    if kept is not None and kept[0] is radii:
        return kept[1], kept[2]
    kern = loader.kernels()
    miss_l2 = radii * radii * (1 + kern.camera.MISS_SLACK)
    scene = float(np.abs(centers).max(initial=0) + radii.max(initial=0))
    _constants[grid] = (radii, miss_l2, scene)
    return miss_l2, scene


def traverse_compiled(grid, rays, centers, radii, t, index, blocked, workers=None) -> bool:
    """Fill t (N,), index (N,) with each ray's nearest hit (blocked None), or set blocked (N,)
    where a ray hits anything (t, index None), through the compiled kernel; False (nothing
    written) where it does not apply.

    grid: a core.trace.grid.Grid over centers (M, 3), radii (M,); rays: a core.trace.rays.RaySet.
    """
    kern = loader.kernels()
    if kern is None or rays.scaled or len(rays) == 0:
        return False
    arrays = (rays.origins, rays.directions, rays.length, rays.t_min, rays.t_max, centers, radii)
    if any(a.dtype != np.float64 for a in arrays):
        return False
    occlusion = blocked is not None
    if occlusion:
        out_t = np.empty(0)
        out_i = np.empty(0, dtype=np.int64)
    else:
        out_t, out_i = t, index
        blocked = np.empty(0, dtype=bool)
    c, r = plain(centers), plain(radii)
    miss_l2, scene = sphere_constants(grid, c, r)
    n = len(rays)
    n_workers = default_workers() if workers is None else int(workers)
    size = int(np.clip(n // (CHUNKS_PER_WORKER * n_workers), *CHUNK_RAYS))

    # one array type per argument (C-contiguous, writable), so one compiled version serves all
    o, d, length, ok, t_lo, t_hi = (
        plain(a)
        for a in (rays.origins, rays.directions, rays.length, rays.ok, rays.t_min, rays.t_max)
    )

    order = (
        ray_order(kern, grid, o, n, n_workers) if rays.origins.strides[0] else np.zeros(0, np.int64)
    )

    def run(part: slice):
        kern.grid.traverse(
            part.start, part.stop, order, o, d, length, ok, t_lo, t_hi, grid.lo, grid.cell,
            grid.res, grid.cell_start, grid.cell_items, grid.big, c, r, miss_l2, scene, occlusion,
            out_t, out_i, blocked,
        )  # fmt: skip

    try:
        run_chunks(run, ray_chunks(n, size), n_workers)
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        if occlusion:
            blocked[:] = False
        else:
            t[:] = np.inf
            index[:] = -1
        return False
    return True


def ray_order(kern, grid, origins, n, workers):
    """(N,) int64: the rays in the Z-order of their origins (core.kernels.grid_kernel.
    morton_keys) over the grid's box, so that consecutive walks read nearby cells; of length 0
    (the given order) below SORTED_RAYS rays or where the grid and its spheres fit in the cache
    anyway (under SORTED_BYTES), where the sort would only cost. The sort is stable: rays of one
    cell keep their order (camera rays stay coherent). The order changes no answer."""
    if n < SORTED_RAYS or grid_bytes(grid) < SORTED_BYTES:
        return np.zeros(0, np.int64)
    top = float((1 << kern.grid.MORTON_BITS) - 1)
    inv_size = top / (grid.cell * grid.res)
    keys = np.empty(n, np.int64)
    run_chunks(
        lambda part: kern.grid.morton_keys(part.start, part.stop, origins, grid.lo, inv_size, keys),
        ray_chunks(n, -(-n // max(workers, 1))),
        workers,
    )
    order = np.empty(n, np.int64)
    kern.grid.key_order(keys, order)
    return order


def grid_bytes(grid) -> int:
    """What a walk reads of the grid: its cell table and lists, and per sphere its centre,
    radius and r² bound (the kernel's arrays), in bytes."""
    spheres = int(grid.cell_items.max(initial=-1)) + 1
    return int(grid.cell_start.nbytes + grid.cell_items.nbytes) + 40 * spheres
