"""Hit positions and normals of a camera grid's sphere hits through the compiled kernel.

``grid_hit_rows_compiled`` gives what core.backends.analytic.AnalyticBackend._hits computes
for the sphere hits of a RayGrid (from grid_rays' rays), bit for bit
(core.kernels.hit_rows_kernel repeats its arithmetic per hit), or None where no kernel is
loaded (core.kernels.loader) or the data is not float64, and the caller builds them in numpy.
"""

from __future__ import annotations

import numpy as np

from ..trace.raygrid import RayGrid
from ..trace.threads import default_workers, run_chunks
from . import loader

MIN_CHUNK = 1 << 15  # hits per thread call, at least (below it a thread costs more than it saves)


def grid_hit_rows_compiled(grid: RayGrid, index, t, prim, centers, radii, *, workers=None):
    """(position (K, 3), normal (K, 3)) float64 of the hits at flat pixels index (K,), or None.

    t (H·W,) float64 ray parameters (units of the grid's directions), prim (H·W,) int64 sphere
    indices into centers (M, 3), radii (M,) float64 (world units), >= 0 at index.
    """
    kern = loader.kernels()
    if kern is None:
        return None
    arrays = (t, centers, radii)
    if any(np.asarray(a).dtype != np.float64 for a in arrays):
        return None
    rays = grid.vectors()
    pinhole = grid.pinhole
    index = np.ascontiguousarray(index, dtype=np.int64)
    prim = np.ascontiguousarray(prim, dtype=np.int64)
    t, c, r = (np.ascontiguousarray(a) for a in arrays)
    k = len(index)
    position = np.empty((k, 3))
    normal = np.empty((k, 3))
    n_workers = default_workers() if workers is None else int(workers)
    parts = max(1, min(n_workers, k // MIN_CHUNK))
    edges = np.linspace(0, k, parts + 1).astype(np.int64)

    def run(span):
        kern.hit_rows.sphere_hit_rows(
            span[0], span[1], index, int(grid.width), rays, pinhole, t, prim, c, r,
            position, normal,
        )  # fmt: skip

    try:
        run_chunks(run, list(zip(edges[:-1], edges[1:], strict=True)), n_workers)
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    return position, normal
