"""Brute force: every ray against every sphere, in bounded blocks; the reference strategy.

Memory: O(BRUTE_PAIRS) temporaries per worker, independent of N and M.
"""

from __future__ import annotations

import numpy as np

from .rays import RaySet
from .roots import nearest_root
from .threads import ray_chunks, run_chunks

BRUTE_PAIRS = 1 << 18  # ray-sphere pairs one brute-force block evaluates at once


class BruteForce:
    """Every ray against every sphere, in blocks of at most BRUTE_PAIRS pairs."""

    def nearest(self, rays, centers, radii, t, index, workers=None):
        m = len(centers)
        ray_block = max(1, BRUTE_PAIRS // m)
        sphere_block = min(m, BRUTE_PAIRS)

        def work(rs: slice):
            best_t = t[rs]
            best_i = index[rs]
            for s0 in range(0, m, sphere_block):
                ss = slice(s0, min(s0 + sphere_block, m))
                tt = pair_matrix(rays, rs, centers[ss], radii[ss])
                j = np.argmin(tt, axis=1)
                tj = tt[np.arange(len(j)), j]
                better = tj < best_t  # earlier blocks hold smaller indices: strict keeps ties
                best_t[better] = tj[better]
                best_i[better] = j[better] + s0

        run_chunks(work, ray_chunks(len(rays), ray_block), workers)

    def occluded(self, rays, centers, radii, blocked, workers=None):
        m = len(centers)
        ray_block = max(1, BRUTE_PAIRS // m)
        sphere_block = min(m, BRUTE_PAIRS)

        def work(rs: slice):
            out = blocked[rs]
            for s0 in range(0, m, sphere_block):
                ss = slice(s0, min(s0 + sphere_block, m))
                out |= np.isfinite(pair_matrix(rays, rs, centers[ss], radii[ss])).any(axis=1)
                if out.all():
                    break

        run_chunks(work, ray_chunks(len(rays), ray_block), workers)


def pair_matrix(rays: RaySet, rs: slice, centers, radii):
    """t (K, m) of rays[rs] against every sphere given; inf where missed or the ray is invalid."""
    f = rays.origins[rs, None, :] - centers[None, :, :]
    t = nearest_root(
        f,
        rays.unit[rs, None, :],
        radii[None, :],
        rays.length[rs, None],
        rays.t_min[rs, None],
        rays.t_max[rs, None],
        rays.scaled,
    )
    t[~rays.ok[rs]] = np.inf
    return t
