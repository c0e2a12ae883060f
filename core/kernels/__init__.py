"""Compiled (numba) kernels for the hot paths, behind a loader that falls back to numpy.

``loader``: numba imported on first use only, never at import of ``core``; the mode
(``ANALYTIC_SPHERES_KERNELS``), the compile cache folder and the status line. ``camera_kernel``:
the numba code (imported by the loader only). ``camera_grid``: camera pixel grids through it.
The numpy code stays the reference every kernel is tested against and the path taken where
numba is missing or broken, or where ``ANALYTIC_SPHERES_KERNELS=off``.
"""
