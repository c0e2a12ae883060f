"""Testing rays against candidate lists of spheres (the step every binned strategy shares)."""

from __future__ import annotations

import numpy as np

from .nearest import merge_nearest, segment_nearest
from .roots import nearest_root


def test_candidates(rays, ids, start, count, items, centers, radii, t, index, blocked) -> None:
    """Pair each ray ids[k] with the spheres items[start[k] : start[k] + count[k]].

    rays: a core.trace.rays.RaySet; ids, start, count (K,) int64 with count > 0. For nearest
    queries (blocked is None) the pairs' hits are folded into t, index (N,); for occlusion
    queries blocked (N,) is set where any pair hits.
    Temporaries: O(count.sum()).
    """
    total = int(count.sum())
    first = np.cumsum(count) - count
    ray = np.repeat(ids, count)
    sphere = items[np.repeat(start - first, count) + np.arange(total)]
    f = rays.origins[ray] - centers[sphere]
    tt = nearest_root(
        f,
        rays.unit[ray],
        radii[sphere],
        rays.length[ray],
        rays.t_min[ray],
        rays.t_max[ray],
        rays.scaled,
    )
    if blocked is not None:
        hit = np.logical_or.reduceat(np.isfinite(tt), first)
        blocked[ids[hit]] = True
        return
    seg_t, seg_i = segment_nearest(tt, sphere, first)
    merge_nearest(t, index, ids, seg_t, seg_i)


def rounding_slack(rays, ids, centers, radii) -> np.ndarray:
    """(K,) distance margin that covers the rounding of any computed hit of rays ids.

    A hit's distance is computed from f = o - c with an error of a few ulp of |f| <= |o| + |c|
    (the accuracy tests measure <= 4 ulp; 16 leaves room), so early exits compare against
    bounds lowered by this much.
    """
    eps = float(np.finfo(rays.origins.dtype).eps)
    scene = float(np.abs(centers).max(initial=0) + radii.max(initial=0))
    o = np.abs(rays.origins[ids]).max(axis=1).astype(np.float64)
    return 16 * eps * (o + scene) + 1e-300


def blocks(count, budget: int):
    """Slices of consecutive entries whose counts add up to about ``budget`` pairs each."""
    cum = np.cumsum(count)
    if len(cum) == 0:
        return []
    edges = np.searchsorted(cum, np.arange(budget, cum[-1] + budget, budget), side="right")
    edges = np.unique(np.concatenate([[0], np.minimum(edges, len(cum)), [len(cum)]]))
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]
