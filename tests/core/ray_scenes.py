"""Random scenes and rays shared by the intersection tests: overlapping spheres over many
scales, shared-origin rays from the eyes the tests use, and t intervals."""

import numpy as np


def log_uniform(rng, lo, hi, size):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), size))


def overlapping_spheres(rng, m, dtype, box=10.0, rmin=0.2, rmax=3.0):
    """m spheres in [-box, box]³ with log-uniform radii, many overlapping; the last tenth are
    exact duplicates of earlier ones (equal t: the smaller index must win) and another tenth
    share a centre with an earlier sphere (nested)."""
    c = rng.uniform(-box, box, (m, 3))
    r = log_uniform(rng, rmin, rmax, m)
    k = max(1, m // 10)
    src = rng.integers(0, m - 2 * k, k)
    c[m - k :], r[m - k :] = c[src], r[src]  # duplicates, at larger indices
    nest = rng.integers(0, m - 2 * k, k)
    c[m - 2 * k : m - k] = c[nest]
    r[m - 2 * k : m - k] = r[nest] * rng.uniform(0.3, 0.9, k)
    return c.astype(dtype), r.astype(dtype)


def intervals(rng, n, dtype, negative=True):
    """(N,) t_min in [-1, 2] (some negative: roots behind the origin count then; ``negative``
    False: [0, 2]) and t_max = t_min + [0, 30] (some inf, some empty or inverted)."""
    t_min = rng.uniform(-1 if negative else 0, 2, n)
    t_max = t_min + rng.uniform(0, 30, n)
    t_max[rng.random(n) < 0.3] = np.inf
    t_max[rng.random(n) < 0.05] = t_min[:1]
    return t_min.astype(dtype), t_max.astype(dtype)


def shared_origin_rays(rng, eye, n, dtype):
    """n rays from ``eye`` in all directions (a third aimed into the box), lengths 1e-2..1e2."""
    d = rng.normal(size=(n, 3))
    k = n // 3
    d[:k] = rng.uniform(-10, 10, (k, 3)) - eye
    d *= log_uniform(rng, 1e-2, 1e2, n)[:, None]
    return np.tile(np.asarray(eye, dtype), (n, 1)), d.astype(dtype)


EYES = {
    "outside": [3.0, -40.0, 7.5],
    "in-the-box": [0.25, 0.5, -0.75],
    "on-an-axis-corner": [0.0, 0.0, 0.0],
}
