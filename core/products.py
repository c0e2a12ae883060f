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
