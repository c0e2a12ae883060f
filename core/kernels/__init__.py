"""Compiled (numba) kernels for the hot paths, behind a loader that falls back to numpy.

Numba is imported on first use only (``loader.kernels``), never at import of ``core``. The
numpy code stays the reference every kernel is tested against and the path taken where numba
is missing or broken, or where ``ANALYTIC_SPHERES_KERNELS=off``.
"""

from .loader import MODE_VARIABLE, kernels, set_cache_dir, status

__all__ = ["MODE_VARIABLE", "kernels", "set_cache_dir", "status"]
