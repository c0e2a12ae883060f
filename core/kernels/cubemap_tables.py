"""A cube map's tables through the compiled kernel (core.kernels.cubemap_tables_kernel).

``query_tables_compiled`` gives core.trace.cubemap.CubeMap's float64 query tables (per sphere
its row f, r, C; per item its sphere as int32 and the next item's bound) and
``unshadowed_compiled`` its unshadowed spheres, the numpy arrays bit for bit, or None where the
kernel is not loaded (core.kernels.loader) and the numpy code runs. Spheres and cells split over
the threads of core.trace.threads.
"""

from __future__ import annotations

import numpy as np

from ..trace.threads import default_workers, run_chunks
from . import loader
from .arrays import plain
from .cubemap_build import sphere_chunks


def cell_chunks(start, workers=None) -> list[tuple[int, int]]:
    """About one range of cells (first, end) per worker (None: all cores), holding about as
    many items each. start (cells + 1,) the CSR of the cells' lists."""
    workers = default_workers() if workers is None else int(workers)
    n_cells = len(start) - 1
    cut = np.searchsorted(start, np.linspace(0, start[-1], workers + 1)[1:-1])
    edges = [0, *(int(min(max(k, 0), n_cells)) for k in cut), n_cells]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _failed(exc) -> None:
    loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")


def query_tables_compiled(eye, centers, radii, reach, start, items, key, slack, workers=None):
    """(rows (M, 5) float64, items (K,) int32, next_bound (K,) float64) of a map around eye (3,)
    with ``reach`` over centers (M, 3) and radii (M,), from its lists start (cells + 1,),
    items (K,) and key (K,), ``slack`` its float64 rounding slack; or None."""
    kern = loader.kernels()
    if kern is None:
        return None
    tables = kern.cubemap_tables
    eye = plain(np.asarray(eye, np.float64))
    c, r = plain(np.asarray(centers, np.float64)), plain(np.asarray(radii, np.float64))
    start, items, key = plain(start, np.int64), plain(items, np.int64), plain(key, np.float64)
    rows = np.empty((len(r), 5))
    items32, bounds = np.empty(len(items), np.int32), np.empty(len(items))
    try:
        run_chunks(
            lambda p: tables.sphere_rows(eye, c, r, p.start, p.stop, reach == 0, rows),
            sphere_chunks(len(r), workers),
            workers,
        )
        run_chunks(
            lambda job: tables.next_bounds(start, items, key, slack, *job, items32, bounds),
            cell_chunks(start, workers),
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        _failed(exc)
        return None
    return rows, items32, bounds


def unshadowed_compiled(eye, centers, radii, start, items, key, holds_eye, workers=None):
    """(M,) bool: CubeMap.unshadowed of a map with reach 0 around eye (3,) over centers (M, 3),
    radii (M,), with lists start (cells + 1,), items (K,), key (K,) and holds_eye (M,); or
    None."""
    kern = loader.kernels()
    if kern is None:
        return None
    tables = kern.cubemap_tables
    eye = plain(np.asarray(eye, np.float64))
    c, r = plain(np.asarray(centers, np.float64)), plain(np.asarray(radii, np.float64))
    start, items, key = plain(start, np.int64), plain(items, np.int64), plain(key, np.float64)
    bound = np.empty(len(r))
    eye_max = float(np.abs(eye).max())
    cells = cell_chunks(start, workers)
    shaded = np.zeros((max(1, len(cells)), len(r)), bool)  # one row per chunk: no shared writes
    try:
        run_chunks(
            lambda p: tables.shade_bounds(eye, c, r, p.start, p.stop, eye_max, bound),
            sphere_chunks(len(r), workers),
            workers,
        )
        run_chunks(
            lambda k: tables.mark_shaded(start, items, key, bound, *cells[k], shaded[k]),
            range(len(cells)),
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        _failed(exc)
        return None
    return ~shaded.any(axis=0) & ~holds_eye
