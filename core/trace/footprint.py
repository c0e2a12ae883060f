"""Which spheres can a bundle's ray through a given screen tile hit?

A pinhole "screen" is the pixel grid of directions d(x, y) = D0 + x·Dx + y·Dy from one eye point
(x, y real; integer values are pixel centres). For a sphere wholly in front of the camera plane
(the plane through the eye spanned by Dx, Dy), its silhouette is an ellipse whose exact bounding
rectangle comes from the planes through the eye tangent to the sphere: the screen line x = X is
the plane with normal n(X) = (D0 + X·Dx) × Dy, and |n(X)·g| = r·|n(X)| (g = c - eye) is a
quadratic in X whose two roots bound the silhouette; likewise for y. Spheres that cross the camera
plane (or hold the eye) have unbounded silhouettes: every tile must test them ("always" list).

Tiles are tile_w × tile_h pixels. The result is CSR: spheres of tile k are
``items[start[k]:start[k + 1]]``, ascending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .binning import bin_boxes
from .products import cross, dot

PAD = 1e-6  # relative padding of every bound, far above the rounding of the float64 set-up


@dataclass
class TileBins:
    """Spheres binned into screen tiles: CSR ``start`` (T + 1,), ``items`` (K,), ``always`` (A,)."""

    tiles_x: int
    tiles_y: int
    start: np.ndarray
    items: np.ndarray
    always: np.ndarray


def silhouette_bounds(g, r, d0, du, dv):
    """Screen range along u of spheres (g = centre - eye (M, 3), r (M,)) on d0 + u·du + v·dv.

    Returns (lo (M,), hi (M,), ok (M,)): ok is False where the sphere crosses the camera plane
    (its range is unbounded).
    """
    n0 = cross(d0, dv)
    n1 = cross(du, dv)
    a = dot(g, n0)
    b = dot(g, n1)
    r2 = r * r
    qa = b * b - r2 * (n1 @ n1)
    qb = a * b - r2 * (n0 @ n1)
    qc = a * a - r2 * (n0 @ n0)
    ok = qa > 0
    disc = np.maximum(qb * qb - qa * qc, 0)
    root = np.sqrt(disc)
    with np.errstate(divide="ignore", invalid="ignore"):
        x1 = (-qb - root) / qa
        x2 = (-qb + root) / qa
    lo = np.minimum(x1, x2)
    hi = np.maximum(x1, x2)
    span = np.abs(hi - lo) + np.abs(lo) + np.abs(hi) + 1
    return lo - PAD * span, hi + PAD * span, ok


def bin_spheres(eye, d0, dx, dy, width, height, tile_w, tile_h, centers, radii) -> TileBins:
    """Bin spheres (centers (M, 3), radii (M,)) into the tiles of a width × height pinhole screen.

    Spheres wholly behind the camera plane are dropped (no ray of the bundle points there).
    """
    eye = np.asarray(eye, np.float64)
    d0, dx, dy = (np.asarray(v, np.float64) for v in (d0, dx, dy))
    g = np.asarray(centers, np.float64) - eye
    r = np.asarray(radii, np.float64)
    tiles_x = -(-width // tile_w)
    tiles_y = -(-height // tile_h)

    normal = cross(dx, dy)
    side = dot(g, normal) * np.sign(d0 @ normal)
    reach = r * np.linalg.norm(normal) * (1 + PAD)
    front = side > reach
    behind = side < -reach
    x_lo, x_hi, ok_x = silhouette_bounds(g, r, d0, dx, dy)
    y_lo, y_hi, ok_y = silhouette_bounds(g, r, d0, dy, dx)
    front &= ok_x & ok_y
    always = np.flatnonzero(~front & ~behind)

    # Pixels x in [ceil(x_lo), floor(x_hi)] are inside the rectangle; tiles cover them.
    tx0 = np.floor(np.clip(np.ceil(x_lo), 0, width) / tile_w)
    tx1 = np.floor(np.clip(np.floor(x_hi), -1, width - 1) / tile_w)
    ty0 = np.floor(np.clip(np.ceil(y_lo), 0, height) / tile_h)
    ty1 = np.floor(np.clip(np.floor(y_hi), -1, height - 1) / tile_h)
    keep = front & (tx1 >= tx0) & (ty1 >= ty0) & (x_hi >= 0) & (x_lo <= width - 1)
    keep &= (y_hi >= 0) & (y_lo <= height - 1)
    sel = np.flatnonzero(keep)
    tx0, tx1, ty0, ty1 = (v[sel].astype(np.int64) for v in (tx0, tx1, ty0, ty1))
    items, start = bin_boxes(sel, (tx0, ty0), (tx1, ty1), (tiles_x, tiles_y))
    return TileBins(tiles_x, tiles_y, start, items, always)
