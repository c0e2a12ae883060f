"""Compiled (numba) kernels for the hot paths, behind a loader that falls back to numpy.

``loader``: numba imported on first use only, never at import of ``core``; the mode
(``ANALYTIC_SPHERES_KERNELS``), the compile cache folder and the status line. Each ``*_kernel``
module is numba code (imported by the loader only); its numpy-side module beside it prepares
the arrays and returns None where the kernel does not apply: camera pixel grids
(``camera_grid``), the hit record (``grid_hit_rows``), arbitrary rays through the grid
(``grid_traverse``), the world's light and AO (``world_fraction``), cube-map queries, builds
and tables (``cubemap_query``, ``cubemap_build``, ``cubemap_tables``), disk light samples
(``light_samples``), the render's tile lists (``screen_tiles``) and Lambert tiles shaded
into their passes (``lambert_shading``); ``warmup`` compiles them all ahead of a first render
(a warm cache loads each on its first call). The numpy code stays the reference every
kernel is tested against and the path taken where numba is missing or broken, or where
``ANALYTIC_SPHERES_KERNELS=off``.
"""
