"""Loading the compiled kernels: numba imported lazily, numpy as the fallback.

``ANALYTIC_SPHERES_KERNELS`` chooses: ``auto`` (the default) uses the compiled kernels where
numba imports, ``off`` always takes the numpy reference code; ``switch_off(True)`` (the add-on's
preference) takes numpy whatever the variable says. Both are read on every call, so they can
change while the process runs; numba's import is tried once per process (or
after ``reset``), and a failure is kept as the reason that ``status`` reports.

Kernels are compiled with ``cache=True``: numba keeps the machine code in ``NUMBA_CACHE_DIR``
when that is set (numba reads it itself), else in a folder ``set_cache_dir`` names, which must
be called before the first kernel is loaded (the add-on's user folder, for example).

Threads: every kernel is a serial ``nogil`` function; callers run one call per chunk of work on
their own thread pool (core.trace.threads), so no numba threading layer is ever started.
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass
from types import ModuleType

MODE_VARIABLE = "ANALYTIC_SPHERES_KERNELS"
MODES = ("auto", "off")
CACHE_VARIABLE = "NUMBA_CACHE_DIR"

_lock = threading.Lock()
_loaded = {}  # "module": the Kernels, or "reason": why there are none (once tried)
_switched_off = []  # non-empty: numpy, whatever the variable says (the add-on's preference)


@dataclass(frozen=True)
class Kernels:
    """The compiled kernel modules: the camera pixel kernel (core.kernels.camera_kernel), the
    pinhole binning (core.kernels.binning_kernel), the hit record's positions and normals
    (core.kernels.hit_rows_kernel), arbitrary rays through the grid (core.kernels.grid_kernel),
    the unoccluded fraction of cosine-weighted directions (core.kernels.world_kernel) and the
    cube-map queries of rays from one point or a light's ball (core.kernels.cubemap_kernel)
    the binning of spheres into a cube map's cells (core.kernels.cubemap_build_kernel), the
    samples of lights with a radius (core.kernels.light_samples_kernel), a cube map's query
    tables and unshadowed spheres (core.kernels.cubemap_tables_kernel), the spheres' pixel
    rectangles binned into the render's tiles (core.kernels.screen_tiles_kernel), the
    shading of Lambert, Principled and Glossy tiles (core.kernels.lambert_shading_kernel), the
    BSDF it evaluates at non-Lambert points (core.kernels.bsdf_kernel) and the camera rays from
    a lens (core.kernels.lens_kernel)."""

    camera: ModuleType
    binning: ModuleType
    hit_rows: ModuleType
    grid: ModuleType
    world: ModuleType
    cubemap: ModuleType
    cubemap_build: ModuleType
    light_samples: ModuleType
    cubemap_tables: ModuleType
    screen_tiles: ModuleType
    lambert: ModuleType
    lens: ModuleType
    bsdf: ModuleType


def mode() -> str:
    """The requested mode: ``off`` when switched off, else the variable's ``auto`` or ``off``
    (unset or empty: ``auto``; case-insensitive)."""
    if _switched_off:
        return "off"
    return (os.environ.get(MODE_VARIABLE) or "auto").strip().lower()


def switch_off(off: bool) -> None:
    """Take the numpy path whatever ``ANALYTIC_SPHERES_KERNELS`` says (True), or let the variable
    decide again (False)."""
    _switched_off.clear()
    if off:
        _switched_off.append(True)


def kernels():
    """The compiled kernels (``Kernels``), or None: take the numpy path.

    Imports numba (and compiles nothing yet: each kernel compiles, or loads from the cache, on
    its first call). Safe to call from several threads at once.
    """
    if mode() != "auto":
        return None
    with _lock:
        if not _loaded:
            _loaded.update(_load())
        return _loaded.get("module")


def _load() -> dict:
    """{"module": ...} when numba and the kernels import, else {"reason": ...}."""
    try:
        import numba  # noqa: F401  (the import that may fail)

        from . import (
            binning_kernel,
            bsdf_kernel,
            camera_kernel,
            cubemap_build_kernel,
            cubemap_kernel,
            cubemap_tables_kernel,
            grid_kernel,
            hit_rows_kernel,
            lambert_shading_kernel,
            lens_kernel,
            light_samples_kernel,
            screen_tiles_kernel,
            world_kernel,
        )
    except Exception as exc:  # any failure (missing, broken LLVM, wrong numpy) means numpy
        return {"reason": f"numba could not be loaded ({type(exc).__name__}: {exc})"}
    kernels = (camera_kernel, binning_kernel, hit_rows_kernel, grid_kernel, world_kernel)
    more = (cubemap_kernel, cubemap_build_kernel, light_samples_kernel, cubemap_tables_kernel)
    more += (screen_tiles_kernel, lambert_shading_kernel, lens_kernel, bsdf_kernel)
    return {"module": Kernels(*kernels, *more)}


def disable(reason: str) -> None:
    """Take the numpy path from now on, for ``reason`` (a kernel failed where it should not)."""
    with _lock:
        _loaded.clear()
        _loaded["reason"] = reason


def failure() -> str | None:
    """Why renders take the numpy path although the compiled kernels are asked for (numba did
    not load, or a kernel was disabled); None where nothing failed or nothing was tried yet.
    Never imports numba."""
    if mode() != "auto":
        return None
    with _lock:
        return _loaded.get("reason")


def status(load: bool = True) -> str:
    """One line for a panel: which code traces, and why numpy where it is numpy. load False:
    do not import numba to find out (before the first render, say so instead)."""
    m = mode()
    if _switched_off:
        return "numpy (compiled kernels switched off)"
    if m == "off":
        return f"numpy ({MODE_VARIABLE}=off)"
    if m not in MODES:
        return f"numpy ({MODE_VARIABLE}={m!r} is not one of {', '.join(MODES)})"
    if not load and not _loaded:
        return "compiled kernels load on the first render"
    if kernels() is not None:
        numba = sys.modules["numba"]
        return f"compiled (numba {numba.__version__})"
    return f"numpy: {_loaded.get('reason', 'kernels not loaded')}"


def set_cache_dir(path) -> None:
    """Keep numba's compiled kernels in the folder ``path`` (created if missing), unless
    ``NUMBA_CACHE_DIR`` is already set by the user. Call it before the first kernel loads:
    kernels already loaded keep the folder they were loaded with."""
    if os.environ.get(CACHE_VARIABLE):
        return
    path = os.fspath(path)
    os.makedirs(path, exist_ok=True)
    os.environ[CACHE_VARIABLE] = path
    numba = sys.modules.get("numba")
    if numba is not None:  # imported already: numba read the variable at its import
        numba.config.CACHE_DIR = path


def reset() -> None:
    """Forget the outcome of the last load, so that the next ``kernels`` call tries again."""
    with _lock:
        _loaded.clear()
