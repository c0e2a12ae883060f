"""Exact ray-ellipsoid intersection through the unit-sphere frame.

An ellipsoid is the image of the unit sphere under an affine map x ↦ A x + b (A: 3×3, any
non-singular scale/shear/rotation). A ray o + t·d maps back to o' = A⁻¹(o - b), d' = A⁻¹ d with the
*same* t, so the hit is the unit-sphere root of (o', d') — solved by core.trace.roots.nearest_root
with unit direction d'/|d'| and length |d'| (t stays in the caller's units). The world normal is the
inverse transpose applied to the unit-sphere normal: n = normalize(A⁻ᵀ p'), and the hit point is
reprojected onto the surface: p = A·normalize(p') + b.

Cost: ellipsoids are the few non-uniformly scaled objects of a scene (millions of spheres go
through core.trace.intersect), so each ray meets them one by one, in ray steps of bounded size; but
only rays whose segment (t_min, t_max), cut at the nearest hit so far, comes within the
ellipsoid's bounding sphere (centre b, radius the largest singular value of A) take its exact
test — a few column-wise operations per ray and ellipsoid for all others.
"""

from __future__ import annotations

import numpy as np

from ..trace.roots import nearest_root
from ..trace.threads import run_chunks

STEP_RAYS = 1 << 15  # rays per step (bounded temporaries)
BOUND_PAD = 1e-6  # relative widening of the bounding spheres, far above their rounding


def inverse_maps(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, 4, 4) unit-sphere → world matrices → (A⁻¹ (K, 3, 3), b (K, 3))."""
    a = matrices[:, :3, :3]
    return np.linalg.inv(a), matrices[:, :3, 3].copy()


def bounding_radii(matrices: np.ndarray) -> np.ndarray:
    """(K,) radius of a sphere around b holding each ellipsoid: A's largest singular value."""
    a = np.asarray(matrices, dtype=np.float64)[:, :3, :3]
    return np.linalg.svd(a, compute_uv=False)[:, 0] if len(a) else np.zeros(0)


def intersect_ellipsoids(origins, directions, matrices, t_min, t_max, workers=None, maps=None):
    """Nearest ellipsoid hit of each ray: (t (N,), index (N,) int64, -1 / inf for a miss).

    origins, directions (N, 3) (any non-zero length; t in its units), matrices (K, 4, 4),
    t_min, t_max (N,). A hit counts when t_min < t < t_max; ties go to the smaller index.
    maps: ``inverse_maps(matrices)`` if the caller keeps them (saves the inversion).
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    n = len(o)
    t = np.full(n, np.inf)
    index = np.full(n, -1, dtype=np.int64)
    k = len(matrices)
    if n == 0 or k == 0:
        return t, index
    matrices = np.asarray(matrices, dtype=np.float64)
    inv, b = inverse_maps(matrices) if maps is None else maps
    reach = bounding_radii(matrices) * (1 + BOUND_PAD)
    t_min = np.broadcast_to(np.asarray(t_min, dtype=np.float64), (n,))
    t_max = np.broadcast_to(np.asarray(t_max, dtype=np.float64), (n,))

    def work(rs: slice):
        oc, dc, lo = o[rs], d[rs], t_min[rs]
        best = np.array(t_max[rs])  # the interval's end, then the nearest hit so far
        found = np.full(len(oc), -1, dtype=np.int64)
        d2 = dc[:, 0] * dc[:, 0] + dc[:, 1] * dc[:, 1] + dc[:, 2] * dc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for e in range(k):
                f = [b[e, c] - oc[:, c] for c in range(3)]  # origin -> centre
                along = (f[0] * dc[:, 0] + f[1] * dc[:, 1] + f[2] * dc[:, 2]) / d2
                s = np.minimum(np.maximum(along, lo), best)  # the segment's point nearest b
                q = [f[c] - s * dc[:, c] for c in range(3)]
                near = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= reach[e] * reach[e]
                rows = np.flatnonzero(near & (lo < best))  # NaN (zero direction) never
                if len(rows) == 0:
                    continue
                oo = np.einsum("ij,nj->ni", inv[e], oc[rows] - b[e])
                dd = np.einsum("ij,nj->ni", inv[e], dc[rows])
                length = np.linalg.norm(dd, axis=1)
                ok = length > 0
                safe = np.where(ok, length, 1.0)
                # the end is the nearest hit so far: a tie keeps the smaller index
                tt = nearest_root(oo, dd / safe[:, None], 1.0, safe, lo[rows], best[rows])
                hit = ok & (tt < best[rows])
                best[rows[hit]] = tt[hit]
                found[rows[hit]] = e
        t[rs] = np.where(found >= 0, best, np.inf)
        index[rs] = found

    run_chunks(work, [slice(s, min(s + STEP_RAYS, n)) for s in range(0, n, STEP_RAYS)], workers)
    return t, index


def surface(origins, directions, t, index, matrices, maps=None) -> tuple[np.ndarray, np.ndarray]:
    """World hit points and unit normals (N, 3) each for hits (index >= 0) of the ellipsoids;
    rows of misses are zero. The point is reprojected onto the ellipsoid surface. maps: as in
    ``intersect_ellipsoids``."""
    n = len(t)
    position = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    h = np.flatnonzero(index >= 0)
    if len(h) == 0:
        return position, normal
    m = np.asarray(matrices, dtype=np.float64)[index[h]]
    a, b = m[:, :3, :3], m[:, :3, 3]
    inv = np.linalg.inv(a) if maps is None else maps[0][index[h]]
    p = np.asarray(origins, np.float64)[h] + t[h, None] * np.asarray(directions, np.float64)[h]
    local = np.einsum("kij,kj->ki", inv, p - b)
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    position[h] = np.einsum("kij,kj->ki", a, local) + b
    nw = np.einsum("kji,kj->ki", inv, local)  # A⁻ᵀ p'
    normal[h] = nw / np.linalg.norm(nw, axis=1, keepdims=True)
    return position, normal
