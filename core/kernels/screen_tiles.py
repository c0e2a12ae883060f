"""Spheres' pixel rectangles and the render's tile lists through the compiled kernel
(core.kernels.screen_tiles_kernel).

``screen_bounds_compiled`` gives core.render.camera.screen_bounds' rectangles and masks from
the spheres' camera-space centres, ``tile_lists_compiled`` core.render.schedule.tile_spheres'
binned lists (core.trace.binning.bin_boxes' CSR), the same values, or None / False where the
kernel is not loaded (core.kernels.loader) and the numpy code runs. Spheres split over the
threads of core.trace.threads.
"""

from __future__ import annotations

import numpy as np

from ..trace.threads import run_chunks
from . import loader
from .arrays import plain
from .cubemap_build import sphere_chunks


def _failed(exc) -> None:
    loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")


def screen_bounds_compiled(q, radii, view, workers=None):
    """(x0, x1, y0, y1, everywhere, hidden) (M,) each of spheres at camera-space centres q
    (M, 3) with radii (M,) on core.render.camera.View ``view``, or None."""
    kern = loader.kernels()
    if kern is None:
        return None
    q, r = plain(np.asarray(q, np.float64)), plain(np.asarray(radii, np.float64))
    m = len(r)
    px, py = view.pixel_size
    table = np.array([view.clip_start, view.clip_end, view.left, view.top, px, py], np.float64)
    x0, x1, y0, y1 = (np.empty(m) for _ in range(4))
    everywhere, hidden = np.empty(m, bool), np.empty(m, bool)
    try:
        run_chunks(
            lambda p: kern.screen_tiles.screen_bounds(
                q,
                r,
                p.start,
                p.stop,
                table,
                bool(view.ortho),
                x0,
                x1,
                y0,
                y1,
                everywhere,
                hidden,
            ),  # fmt: skip
            sphere_chunks(m, workers),
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        _failed(exc)
        return None
    return x0, x1, y0, y1, everywhere, hidden


def tile_lists_compiled(bounds, everywhere, hidden, margin, view, size, max_pairs, workers=None):
    """(members (P,) int64, starts (tiles + 1,) int64): per tile of ``size`` px of ``view`` the
    ascending spheres whose rectangle (bounds: x0, x1, y0, y1 (M,) each) widened by ``margin``
    px reaches it, neither hidden nor everywhere, as tile_spheres bins them; None where there
    would be more than max_pairs pairs; False where the kernel is not loaded."""
    kern = loader.kernels()
    if kern is None:
        return False
    tiles = kern.screen_tiles
    x0, x1, y0, y1 = (plain(b, np.float64) for b in bounds)
    everywhere, hidden = plain(everywhere, bool), plain(hidden, bool)
    m = len(x0)
    ntx, nty = -(-view.width // size), -(-view.height // size)
    limits = np.array([margin, view.width + margin, view.height + margin], np.float64)
    chunks = sphere_chunks(m, workers)
    boxes = np.empty((m, 4), np.int32)
    counts = np.zeros((max(1, len(chunks)), ntx * nty), np.int64)
    jobs = range(len(chunks))
    try:
        run_chunks(
            lambda k: tiles.tile_boxes(
                x0,
                x1,
                y0,
                y1,
                everywhere,
                hidden,
                chunks[k].start,
                chunks[k].stop,
                limits,
                float(size),
                ntx,
                nty,
                boxes,
                counts[k],
            ),  # fmt: skip
            jobs,
            workers,
        )
        if int(counts.sum()) > max_pairs:
            return None
        starts = np.zeros(ntx * nty + 1, np.int64)
        np.cumsum(counts.sum(axis=0), out=starts[1:])
        fill = np.cumsum(counts, axis=0) - counts + starts[:-1]  # chunks in index order
        members = np.empty(starts[-1], np.int64)
        run_chunks(
            lambda k: tiles.fill_tiles(
                boxes, chunks[k].start, chunks[k].stop, ntx, fill[k], members
            ),
            jobs,
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        _failed(exc)
        return False
    return members, starts
