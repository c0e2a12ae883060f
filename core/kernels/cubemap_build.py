"""A cube map's cell lists through the compiled kernel (core.kernels.cubemap_build_kernel).

``build_compiled`` gives what core.trace.cubemap.CubeMap builds in numpy from its face grids'
footprints: each sphere's distance key (``core.trace.roots.norm3`` of its offset, minus its
radius), the spheres by ascending (key, index) (``core.trace.binning.key_order``), their cell
boxes (``CubeMap._footprints``) and the cell lists in that order
(``core.trace.binning.cell_lists``): the same arrays bit for bit, or None where the kernel is
not loaded (core.kernels.loader) and the numpy build runs. ``face_boxes_compiled``: the
footprints' box per face that core.trace.cubefaces.sphere_grids sizes the grids by. Both split
the spheres over the threads of core.trace.threads.
"""

from __future__ import annotations

import numpy as np

from ..trace.threads import default_workers, ray_chunks, run_chunks
from . import loader
from .arrays import plain

MIN_CHUNK = 1 << 15  # spheres per kernel call, at least


def sphere_chunks(m: int, workers=None) -> list[slice]:
    """About one slice of range(m) per worker (None: all cores), each of MIN_CHUNK or more."""
    workers = default_workers() if workers is None else int(workers)
    return ray_chunks(m, max(MIN_CHUNK, -(-m // max(1, workers))))


def key_order_compiled(g, r, workers=None):
    """(key (M,), holds (M,) bool, order (M,) int64, sorted_key (M,)) of spheres at g (M, 3)
    (centres minus the eye) with (grown) radii r (M,): key |g| - r (core.trace.roots.norm3),
    holds |g| <= r·(1 + PAD), order the spheres by ascending (key, index), sorted_key
    key[order]; or None where the kernel is not loaded."""
    kern = loader.kernels()
    if kern is None:
        return None
    build = kern.cubemap_build
    g, r = plain(np.asarray(g, np.float64)), plain(np.asarray(r, np.float64))
    m = len(r)
    dist, key, holds = np.empty(m), np.empty(m), np.empty(m, bool)
    order, sorted_key = np.empty(m, np.int64), np.empty(m)
    try:
        run_chunks(
            lambda p: build.sphere_keys(g, r, p.start, p.stop, dist, key, holds),
            sphere_chunks(m, workers),
            workers,
        )
        build.key_order(key, order, sorted_key)
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    return key, holds, order, sorted_key


def build_compiled(grids, g, g_cube, r, kept=None, keyed=None, workers=None):
    """(items (K,) int64, start (cells + 1,) int64, item_key (K,), key (M,), holds (M,) bool),
    or None.

    grids: the map's core.trace.cubefaces.FaceGrid list (cells numbered one grid after the
    other by ``offset``); g (M, 3) the spheres' centres minus the eye, g_cube (M, 3) the same
    in the cube's frame, r (M,) their (grown) radii; kept: what ``face_boxes_compiled`` kept of
    these spheres, or None; keyed: ``key_order_compiled`` of them, or None. key: |g| - r;
    holds: |g| <= r·(1 + PAD);
    items: per cell its spheres by ascending (key, index), item_key their keys. Spheres split
    over ``workers`` threads (None: all cores), with 2 (grids, M, 4) int32 of scratch.
    """
    kern = loader.kernels()
    if kern is None or not grids:
        return None
    build = kern.cubemap_build
    g, g_cube, r = (plain(np.asarray(a, np.float64)) for a in (g, g_cube, r))
    m = len(r)
    table = np.array(
        [(gr.face, gr.u0, gr.v0, gr.du, gr.dv, gr.nx, gr.ny, gr.offset) for gr in grids],
        np.float64,
    )
    n_cells = sum(gr.nx * gr.ny for gr in grids)
    chunks = sphere_chunks(m, workers)
    keyed = key_order_compiled(g, r, workers) if keyed is None else keyed
    if keyed is None:
        return None
    key, holds, order, sorted_key = keyed
    boxes = np.empty((len(grids), m, 4), np.int32)
    kept_face, kept = (np.full(m, -1, np.int8), np.empty((1, 8))) if kept is None else kept
    counts = np.zeros((max(1, len(chunks)), n_cells), np.int64)
    jobs = range(len(chunks))
    try:
        run_chunks(
            lambda p: build.cell_boxes(g_cube, r, p.start, p.stop, table, kept_face, kept, boxes),
            chunks,
            workers,
        )
        ranked = np.empty_like(boxes)  # the boxes in the key order, and per chunk its cells
        run_chunks(
            lambda k: build.boxes_in_order(
                order, chunks[k].start, chunks[k].stop, table, boxes, ranked, counts[k]
            ),
            jobs,
            workers,
        )
        boxes = ranked
        start = np.zeros(n_cells + 1, np.int64)
        np.cumsum(counts.sum(axis=0), out=start[1:])
        # each chunk fills its cells after the chunks before it: the lists keep the key order
        fill = np.cumsum(counts, axis=0) - counts + start[:-1]
        items, item_key = np.empty(start[-1], np.int64), np.empty(start[-1])
        run_chunks(
            lambda k: build.fill_cells(
                order,
                sorted_key,
                chunks[k].start,
                chunks[k].stop,
                table,
                boxes,
                fill[k],
                items,
                item_key,
            ),  # fmt: skip
            jobs,
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    return items, start, item_key, key, holds


def face_boxes_compiled(g, r, workers=None):
    """({face: (lo_u, hi_u, lo_v, hi_v)}, {face: count}, kept): the box of the spheres'
    footprints on each whole face of the cube, as core.trace.cubefaces.sphere_grids gathers
    them (faces no sphere reaches left out), and what ``build_compiled`` may reuse of them
    (kept_face (M,) int8, kept (M, 8): per sphere its first face's angles and tangents); or
    None where the kernel is not loaded. g (M, 3) centres minus the eye in the cube's frame,
    r (M,) radii; spheres split over ``workers`` threads."""
    kern = loader.kernels()
    if kern is None:
        return None
    g, r = plain(np.asarray(g, np.float64)), plain(np.asarray(r, np.float64))
    chunks = sphere_chunks(len(r), workers) or [slice(0, 0)]
    out = np.empty((len(chunks), 6, 5))
    kept_face, kept = np.empty(len(r), np.int8), np.empty((len(r), 8))
    try:
        run_chunks(
            lambda k: kern.cubemap_build.face_boxes(
                g, r, chunks[k].start, chunks[k].stop, out[k], kept_face, kept
            ),
            range(len(chunks)),
            workers,
        )
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None
    box = out[0].copy()
    for part in out[1:]:  # the chunks' boxes: min, max and sum, as one pass over all
        box[:, 0] = np.minimum(box[:, 0], part[:, 0])
        box[:, 1] = np.maximum(box[:, 1], part[:, 1])
        box[:, 2] = np.minimum(box[:, 2], part[:, 2])
        box[:, 3] = np.maximum(box[:, 3], part[:, 3])
        box[:, 4] += part[:, 4]
    boxes = {f: tuple(float(v) for v in box[f, :4]) for f in range(6) if box[f, 4] > 0}
    counts = {f: int(box[f, 4]) for f in boxes}
    return boxes, counts, (kept_face, kept)
