"""Matrix products without BLAS, for the hot paths.

numpy's ``@`` hands large products to its BLAS (OpenBLAS in the wheels and in Blender), which
may run them on its own threads; those threads then spin, waiting for more work, on the cores
the renderer's and the queries' worker threads need (measured: a 2-worker trace_grid took
twice the CPU time and gained nothing from its second thread). These products are tiny in the
inner dimension (3), so einsum's own loops are as fast and stay on the calling thread.
"""

from __future__ import annotations

import numpy as np


def dot(a, v):
    """a (..., K) · v (K,) -> (...,)."""
    return np.einsum("...k,k->...", a, v)


def transform(a, m):
    """a (..., K) @ m (K, J) -> (..., J)."""
    return np.einsum("...k,kj->...j", a, m)


def cross(a, b):
    """a × b over the last axis (3,), broadcasting as np.cross and with its arithmetic
    (a1·b2 − a2·b1, ...: the same bits), without its per-call overhead (tens of µs of axis
    handling, which per-tile set-ups pay on tiny arrays)."""
    a, b = np.asarray(a), np.asarray(b)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
