"""Camera pixel grids through the compiled kernel: the set-up in numpy, the pixels in numba.

``trace_grid_compiled`` answers what core.trace.intersect.trace_grid answers for float64
spheres, bit for bit as brute force on the grid's materialised rays (core.kernels.camera_kernel
evaluates core.trace.roots' arithmetic per pixel), or returns None where the kernel does not
apply and the caller takes the numpy path: no kernel loaded (core.kernels.loader), t_min < 0,
data outside core.trace.roots.safe_range (where numpy switches to scaled formulas), grids that
are neither pinhole nor orthographic, non-finite grids.

Binning (the idea of core.trace.footprint): each sphere covers a rectangle of pixels (its exact
silhouette rectangle for a pinhole grid, the bounding rectangle of its shadow ellipse for an
orthographic one, padded by PAD), binned into TILE_W × TILE_H tiles, each tile's list sorted by
``key``, a lower bound of how far along the ray a hit can lie, so that pixels test nearest
first and stop early. Spheres whose rectangle is unbounded (crossing a pinhole's camera plane,
holding the eye) go to the ``always`` list.
"""

from __future__ import annotations

import numpy as np

from ..trace.binning import bin_boxes, key_order
from ..trace.footprint import PAD
from ..trace.products import cross, dot
from ..trace.raygrid import RayGrid, pixel_table
from ..trace.roots import safe_range, sphere_c_term
from ..trace.threads import default_workers, run_chunks
from . import loader

TILE_W, TILE_H = 16, 8  # pixels per tile
CHUNKS_PER_WORKER = 4  # tile rows are split into this many chunks per worker (load balance)
SLACK_ULP = 16  # rounding of a computed hit distance, in ulp of the scene's scale
KEY_REL = 1e-9  # and relative to the bound itself


def trace_grid_compiled(grid: RayGrid, centers, radii, t_min=0.0, t_max=np.inf, *, workers=None):
    """(t (H, W) float64, index (H, W) int64) of the grid's nearest hits, or None (see module).

    centers (M, 3), radii (M,) float64, validated (finite, r > 0); t_min, t_max: scalars or one
    value per pixel ((H·W,) or (H, W)), in units of the grid's directions.
    """
    kern = loader.kernels()
    if kern is None:
        return None
    centers = np.asarray(centers)
    radii = np.asarray(radii)
    if centers.dtype != np.float64 or radii.dtype != np.float64 or len(radii) == 0:
        return None
    h, w = int(grid.height), int(grid.width)
    if h * w == 0:
        return None
    rays = grid.vectors()
    if not np.isfinite(rays).all():
        return None
    lo = pixel_table(t_min, h, w, np.float64)
    hi = pixel_table(t_max, h, w, np.float64)
    if not np.min(t_min) >= 0:  # also NaN: the numpy path sorts those rays out
        return None
    if _leaves_safe_range(rays, w, h, centers, radii):
        return None
    lo = np.full((1, 1), float(t_min)) if lo is None else np.ascontiguousarray(lo)
    hi = np.full((1, 1), float(t_max)) if hi is None else np.ascontiguousarray(hi)
    c = np.ascontiguousarray(centers)
    r = np.ascontiguousarray(radii)
    try:
        return _trace(kern, rays, w, h, c, r, lo, hi, workers)
    except Exception as exc:  # a kernel that fails to compile or run: numpy from now on
        loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
        return None


def _trace(kern, rays, w, h, c, r, lo, hi, workers):
    """trace_grid_compiled past its checks: lo, hi the (H, W) or (1, 1) interval tables."""
    bins = _bins(rays, w, h, c, r, kern.binning)
    if bins is None:
        return None
    start, items, key, always, view, tiles_x, tiles_y = bins
    out_t = np.empty((h, w))
    out_i = np.empty((h, w), dtype=np.int64)
    n_workers = default_workers() if workers is None else int(workers)
    edges = np.unique(np.linspace(0, tiles_y, CHUNKS_PER_WORKER * n_workers + 1).astype(np.int64))
    chunks = [np.array([a, b], dtype=np.int64) for a, b in zip(edges[:-1], edges[1:], strict=True)]

    miss_l2 = r * r * (1 + kern.camera.MISS_SLACK)
    if view.any():  # parallel rays: C varies with the origin, the kernel computes it
        c_terms = np.full(len(r), np.nan)
    else:  # one origin (pixel (0, 0)'s, as the kernel computes it): C per sphere, as numpy
        f = (rays[0] + 0.0 * rays[1] + 0.0 * rays[2]) - c
        c_terms = sphere_c_term(f[:, 0], f[:, 1], f[:, 2], r)

    def run(rows):
        kern.camera.trace_tile_rows(
            rows, tiles_x, TILE_W, TILE_H, rays, c, r, miss_l2, c_terms, start, items, key,
            always, view, lo, hi, out_t, out_i,
        )  # fmt: skip

    run_chunks(run, chunks, n_workers)
    return out_t, out_i


def _corners(base, du, dv, w, h):
    """(4, 3) values of base + x·du + y·dv at the grid's corner pixels."""
    return np.array([base + x * du + y * dv for x in (0, w - 1) for y in (0, h - 1)])


def _leaves_safe_range(rays, w, h, centers, radii) -> bool:
    """Whether numpy would use its scaled formulas here (core.trace.rays.prepare), with a
    margin: then the kernel, which has only the unscaled ones, must not answer."""
    r_lo, big = safe_range(np.float64)
    reach = float(np.abs(_corners(*rays[:3], w, h)).max()) * (1 + 1e-6)
    extent = float(np.abs(centers).max() + radii.max())
    return bool(radii.min() < r_lo * (1 + 1e-6) or (extent + reach) * (1 + 1e-6) > big)


def _slack(rays, w, h, centers, radii) -> float:
    """Distance margin covering the rounding of any computed hit (core.trace.pairs)."""
    scale = float(np.abs(_corners(*rays[:3], w, h)).max() + np.abs(centers).max() + radii.max())
    return SLACK_ULP * float(np.finfo(np.float64).eps) * scale + 1e-300


def _lowered(key, slack):
    """Lower bounds key (M,) minus the rounding margins."""
    return key - (slack + KEY_REL * np.abs(key))


def _bins(rays, w, h, centers, radii, binner):
    """(start, items, key, always, view, tiles_x, tiles_y) for the kernel, or None for grids
    the kernel does not bin (neither pinhole nor orthographic, degenerate). binner: the
    compiled core.kernels.binning_kernel (pinhole grids)."""
    origin, odx, ody, d0, ddx, ddy = rays
    pinhole = not (odx.any() or ody.any())
    ortho = not (ddx.any() or ddy.any())
    slack = _slack(rays, w, h, centers, radii)
    if pinhole:
        dist = np.linalg.norm(centers - origin, axis=1)
        key = _lowered(dist - radii, slack)  # a hit lies at least |c - eye| - r from the eye
        start, items, always = binner.bin_pinhole(
            origin, d0, ddx, ddy, w, h, TILE_W, TILE_H, centers, radii, key, PAD
        )
        view = np.zeros(3)
        tiles_x, tiles_y = -(-w // TILE_W), -(-h // TILE_H)
    elif ortho:
        view = d0 / np.linalg.norm(d0)
        key = _lowered(dot(centers, view) - radii, slack)  # along the ray, from o·view on
        order = key_order(key)[0]
        boxes = _ortho_boxes(origin, odx, ody, view, w, h, centers[order], radii[order])
        if boxes is None:
            return None
        sel, lo, hi, tiles_x, tiles_y = boxes
        items, start = bin_boxes(order[sel], lo, hi, (tiles_x, tiles_y))
        always = np.zeros(0, dtype=np.int64)
    else:
        return None
    key_items = np.ascontiguousarray(key[items])
    return (
        np.ascontiguousarray(start, dtype=np.int64),
        np.ascontiguousarray(items, dtype=np.int64),
        key_items,
        np.ascontiguousarray(always, dtype=np.int64),
        view,
        int(tiles_x),
        int(tiles_y),
    )


def _ortho_boxes(origin, odx, ody, view, w, h, centers, radii):
    """Tile boxes of spheres under parallel rays o(x, y) = origin + x·odx + y·ody along view.

    The ray of pixel (x, y) passes the centre c at distance |A + x·U + y·V| with A = (origin -
    c) × view, U = odx × view, V = ody × view (vectors across the view): the pixels within r
    form an ellipse; with G the Gram matrix of U, V its centre (x0, y0) solves G·(x0, y0) =
    -(A·U, A·V), and its half-extents are s·√(G⁻¹₀₀), s·√(G⁻¹₁₁), s² = r² - |A + x0·U + y0·V|².
    Returns (sel, lo, hi, tiles_x, tiles_y): the spheres (indices into the given ones) whose
    box meets the screen, their first and last tiles per axis; None if U, V are degenerate.
    """
    u, v = cross(odx, view), cross(ody, view)
    uu, uv, vv = u @ u, u @ v, v @ v
    det = uu * vv - uv * uv
    if not det > 1e-12 * uu * vv:
        return None
    a = cross(origin - centers, view)  # (M, 3)
    au, av = dot(a, u), dot(a, v)
    x0 = (-au * vv + av * uv) / det
    y0 = (-av * uu + au * uv) / det
    rest = a + x0[:, None] * u + y0[:, None] * v
    corner = np.abs(_corners(origin, odx, ody, w, h)).max()
    scale = np.linalg.norm(origin - centers, axis=1) + corner
    reach = radii * (1 + PAD) + PAD * scale
    s2 = reach * reach - np.einsum("mk,mk->m", rest, rest)
    s = np.sqrt(np.maximum(s2, 0))
    x_lo, x_hi = x0 - s * np.sqrt(vv / det), x0 + s * np.sqrt(vv / det)
    y_lo, y_hi = y0 - s * np.sqrt(uu / det), y0 + s * np.sqrt(uu / det)
    pad_x = PAD * (np.abs(x_hi - x_lo) + np.abs(x_lo) + np.abs(x_hi) + 1)
    pad_y = PAD * (np.abs(y_hi - y_lo) + np.abs(y_lo) + np.abs(y_hi) + 1)
    x_lo, x_hi, y_lo, y_hi = x_lo - pad_x, x_hi + pad_x, y_lo - pad_y, y_hi + pad_y
    tiles_x, tiles_y = -(-w // TILE_W), -(-h // TILE_H)
    # Pixels x in [ceil(x_lo), floor(x_hi)] are inside the box; tiles cover them.
    tx0 = np.floor(np.clip(np.ceil(x_lo), 0, w) / TILE_W)
    tx1 = np.floor(np.clip(np.floor(x_hi), -1, w - 1) / TILE_W)
    ty0 = np.floor(np.clip(np.ceil(y_lo), 0, h) / TILE_H)
    ty1 = np.floor(np.clip(np.floor(y_hi), -1, h - 1) / TILE_H)
    keep = (s2 >= 0) & (tx1 >= tx0) & (ty1 >= ty0) & (x_hi >= 0) & (x_lo <= w - 1)
    keep &= (y_hi >= 0) & (y_lo <= h - 1)
    sel = np.flatnonzero(keep)
    tx0, tx1, ty0, ty1 = (b[sel].astype(np.int64) for b in (tx0, tx1, ty0, ty1))
    return sel, (tx0, ty0), (tx1, ty1), tiles_x, tiles_y
