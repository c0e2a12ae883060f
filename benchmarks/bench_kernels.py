"""Camera trace alone: the compiled kernel (core.kernels) against the numpy path, same run.

    python benchmarks/bench_kernels.py                 # 1000 and 1 M spheres, 1920×1080
    python benchmarks/bench_kernels.py --counts 1000 --repeat 5

The frames of bench_render.py (same spheres and camera); each call is
AnalyticBackend.nearest_grid on the full 1920×1080 pixel grid, on a fresh backend (the numpy
path's camera cube map, used from 20 000 spheres, is built per frame as a render builds it),
ANALYTIC_SPHERES_KERNELS=off and auto alternating, after one warm-up call each; medians; then
the sphere trace alone, without the hit record (positions, normals: numpy on the numpy path,
the compiled core.kernels.grid_hit_rows on the compiled one). Also:
the kernel's first call in a fresh process with an empty numba cache (compile) and with the
cache that call left (load), each in its own process, against a second call there.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)  # run from a checkout
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

MODE = "ANALYTIC_SPHERES_KERNELS"


def frame(count: int):
    """(backend factory, full-frame RayGrid, clip_start, clip_end) of bench_render's scene."""
    from bench_render import core_scene

    from core.backends.analytic import AnalyticBackend
    from core.render.camera import ray_grid, view

    scene = core_scene(count)
    v = view(scene.camera)
    return (lambda: AnalyticBackend.from_scene(scene)), ray_grid(v), v.clip_start, v.clip_end


def trace(make, grid, lo, hi, mode: str, workers):
    """(seconds, hits) of one nearest_grid call in ``mode``."""
    os.environ[MODE] = mode
    backend = make()
    t0 = time.perf_counter()
    hits = backend.nearest_grid(grid, lo, hi, workers=workers)
    return time.perf_counter() - t0, hits


def spheres_only(make, grid, lo, hi, mode: str, workers) -> float:
    """Seconds of the sphere trace alone, without the hit record: the kernel (auto), or the
    numpy function nearest_grid calls (off): trace_grid, or from 20 000 spheres the camera
    cube map (built, as per frame) and its query."""
    from core.backends import analytic
    from core.kernels.camera_grid import trace_grid_compiled
    from core.trace.intersect import from_point, trace_grid

    os.environ[MODE] = mode
    backend = make()
    c, r = backend.spheres.centers, backend.spheres.radii
    t0 = time.perf_counter()
    if mode == "auto":
        assert trace_grid_compiled(grid, c, r, lo, hi, workers=workers) is not None
    elif len(r) < analytic.CAMERA_MAP_SPHERES:
        trace_grid(grid, c, r, lo, hi, workers=workers)
    else:
        o, d = grid.rays()
        cube = backend.point_map(grid.origin)
        from_point(cube, o, d, lo, hi, occlusion=False, workers=workers, same=True)
    return time.perf_counter() - t0


def compare(count: int, repeat: int, workers) -> dict:
    from core.kernels import loader

    make, grid, lo, hi = frame(count)
    for mode in ("off", "auto"):  # warm-up (compile or cache load, page faults)
        trace(make, grid, lo, hi, mode, workers)
    times = {"off": [], "auto": []}
    hits = {}
    for _ in range(repeat):
        for mode in ("off", "auto"):
            seconds, hits[mode] = trace(make, grid, lo, hi, mode, workers)
            times[mode].append(seconds)
    alone = {"off": [], "auto": []}
    for _ in range(repeat):
        for mode in ("off", "auto"):
            alone[mode].append(spheres_only(make, grid, lo, hi, mode, workers))
    off, auto = (float(np.median(times[m])) for m in ("off", "auto"))
    off_alone, auto_alone = (float(np.median(alone[m])) for m in ("off", "auto"))
    differ = float((hits["off"].primitive != hits["auto"].primitive).mean())
    os.environ[MODE] = "auto"
    return {
        "spheres": count,
        "numpy_s": off,
        "compiled_s": auto,
        "ratio_compiled_over_numpy": auto / off,
        "spheres_only_numpy_s": off_alone,
        "spheres_only_compiled_s": auto_alone,
        "spheres_only_ratio": auto_alone / off_alone,
        "pixels_differing": differ,
        "coverage": float((hits["auto"].primitive >= 0).mean()),
        "status": loader.status(),
    }


def first_call(cache: str) -> dict:
    """In this (fresh) process: import time, first and second kernel call on a small grid."""
    t0 = time.perf_counter()
    from core.kernels import loader

    loader.set_cache_dir(cache)
    from core.kernels.camera_grid import trace_grid_compiled

    t1 = time.perf_counter()
    assert loader.kernels() is not None, loader.status()
    t2 = time.perf_counter()
    make, grid, lo, hi = frame(1000)
    backend = make()
    c, r = backend.spheres.centers, backend.spheres.radii
    t3 = time.perf_counter()
    trace_grid_compiled(grid, c, r, lo, hi)
    t4 = time.perf_counter()
    trace_grid_compiled(grid, c, r, lo, hi)
    t5 = time.perf_counter()
    return {
        "import_core_kernels_s": t1 - t0,
        "import_numba_s": t2 - t1,
        "first_call_s": t4 - t3,
        "second_call_s": t5 - t4,
    }


def child(cache: str) -> dict:
    env = {**os.environ, MODE: "auto"}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, __file__, "--child-cache", cache],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--counts", type=int, nargs="+", default=[1000, 1_000_000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--child-cache", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child_cache:
        print(json.dumps(first_call(args.child_cache)))
        return
    with tempfile.TemporaryDirectory() as cache:
        cold = child(cache)
        warm = child(cache)
    print(f"compile, fresh process, empty cache: {json.dumps(cold)}")
    print(f"load, fresh process, warm cache:     {json.dumps(warm)}")
    for count in args.counts:
        res = compare(count, args.repeat, args.workers)
        print(
            f"{count:>9} spheres 1920x1080: numpy {res['numpy_s']:.3f} s, compiled "
            f"{res['compiled_s']:.3f} s, ratio compiled/numpy "
            f"{res['ratio_compiled_over_numpy']:.3f}"
            f" (pixels differing {res['pixels_differing']:.2e}, coverage {res['coverage']:.3f};"
            f" {res['status']})"
        )
        print(
            f"{'':>9} spheres only (no hit record): numpy {res['spheres_only_numpy_s']:.3f} s, "
            f"compiled {res['spheres_only_compiled_s']:.3f} s, ratio compiled/numpy "
            f"{res['spheres_only_ratio']:.3f}"
        )


if __name__ == "__main__":
    main()
