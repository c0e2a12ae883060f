"""Exact ray-ellipsoid intersection through the unit-sphere frame.

An ellipsoid is the image of the unit sphere under an affine map x ↦ A x + b (A: 3×3, any
non-singular scale/shear/rotation). A ray o + t·d maps back to o' = A⁻¹(o - b), d' = A⁻¹ d with the
*same* t, so the hit is the unit-sphere root of (o', d') — solved by core.roots.nearest_root with
unit direction d'/|d'| and length |d'| (t stays in the caller's units). The world normal is the
inverse transpose applied to the unit-sphere normal: n = normalize(A⁻ᵀ p'), and the hit point is
reprojected onto the surface: p = A·normalize(p') + b.

Cost: every ray against every ellipsoid, in blocks of bounded size (ellipsoids are the few
non-uniformly scaled objects of a scene; millions of spheres go through core.intersect).
"""

from __future__ import annotations

import numpy as np

from .parallel import run_chunks
from .roots import nearest_root

PAIRS = 1 << 18  # ray-ellipsoid pairs evaluated at once (bounded temporaries)


def inverse_maps(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, 4, 4) unit-sphere → world matrices → (A⁻¹ (K, 3, 3), b (K, 3))."""
    a = matrices[:, :3, :3]
    return np.linalg.inv(a), matrices[:, :3, 3].copy()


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
    inv, b = inverse_maps(np.asarray(matrices, dtype=np.float64)) if maps is None else maps
    t_min = np.broadcast_to(np.asarray(t_min, dtype=np.float64), (n,))
    t_max = np.broadcast_to(np.asarray(t_max, dtype=np.float64), (n,))
    block = max(1, PAIRS // k)

    def work(rs: slice):
        oo = np.einsum("kij,nkj->nki", inv, o[rs, None, :] - b[None])  # (n, k, 3)
        dd = np.einsum("kij,nj->nki", inv, d[rs])
        length = np.linalg.norm(dd, axis=2)
        ok = length > 0
        safe = np.where(ok, length, 1.0)
        tt = nearest_root(oo, dd / safe[..., None], 1.0, safe, t_min[rs, None], t_max[rs, None])
        tt[~ok] = np.inf
        j = np.argmin(tt, axis=1)  # first minimum: smaller index wins ties
        tj = tt[np.arange(len(j)), j]
        t[rs] = tj
        index[rs] = np.where(np.isfinite(tj), j, -1)

    run_chunks(work, [slice(s, min(s + block, n)) for s in range(0, n, block)], workers)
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
