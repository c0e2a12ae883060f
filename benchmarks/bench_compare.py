"""Analytic spheres vs their 32x16 UV meshes through embreex: the same render, stage by stage.

    python benchmarks/bench_compare.py [--spheres 1000] [--resolution 1920x1080] [--repeat 3]

The scene of benchmarks/bench_intersect.py: 1000 random spheres (radius 0.2-1, seed 0) in a 20-unit
box, a pinhole camera outside the box, one point light with hard shadows, 1 sample per pixel. Both
backends run in this process, back to back, so the ratios compare like with like:

* setup: analytic backend (nothing to build) vs UV-sphere meshing (numpy, core.compare.uvsphere)
  and the embree BVH build (core.backends.mesh);
* camera trace: closest hit of every pixel's ray, 1 and 2 threads;
* render: core.render.render end to end (camera rays, Lambert shading, shadow rays, passes);
* compare: the cost of core.compare.report's report itself.

Prints a table with seconds and the ratio mesh / analytic (> 1: the analytic path is faster). Each
figure is the best of ``--repeat`` runs. Needs embreex (pip install embreex==4.4.0.post1).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.backends.mesh import INSTALL_HINT, MeshBackend, embreex_available  # noqa: E402
from core.compare.report import ViewHits, compare_views  # noqa: E402
from core.compare.uvsphere import uv_spheres  # noqa: E402
from core.render import render  # noqa: E402
from core.render.camera import ray_grid  # noqa: E402
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres  # noqa: E402


def look_at(eye, target) -> np.ndarray:
    """4x4 world matrix of a Blender camera at ``eye`` looking at ``target`` (+Z world up)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(back, right), back, eye
    return m


def benchmark_scene(count: int, width: int, height: int, seed: int = 0) -> Scene:
    """count random spheres (radius 0.2-1) in [-10, 10]^3, camera and point light outside."""
    rng = np.random.default_rng(seed)
    spheres = Spheres(
        rng.uniform(-10, 10, (count, 3)),
        rng.uniform(0.2, 1.0, count),
        colors=rng.uniform(0.2, 0.9, (count, 3)),
    )
    light = np.eye(4)
    light[:3, 3] = [15.0, -20.0, 25.0]
    return Scene(
        camera=Camera(
            matrix_world=look_at((8.0, -38.0, 14.0), (0.0, 0.0, 0.0)),
            lens=40,
            resolution_x=width,
            resolution_y=height,
        ),
        spheres=spheres,
        lights=[PointLight(matrix_world=light, energy=20000.0)],
    )


def best(fn, repeat: int):
    """(result of the last call, best wall time in seconds of ``repeat`` calls)."""
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return out, min(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spheres", type=int, default=1000)
    parser.add_argument("--resolution", default="1920x1080", metavar="WxH")
    parser.add_argument("--segments", type=int, default=32)
    parser.add_argument("--rings", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.resolution.lower().split("x"))
    except ValueError:
        print(f"bench_compare.py: error: --resolution must be WxH; got {args.resolution!r}")
        return 1
    if not embreex_available():
        print(f"bench_compare.py: error: {INSTALL_HINT}")
        return 1
    scene = benchmark_scene(args.spheres, width, height)
    centers, radii = scene.spheres.centers, scene.spheres.radii
    cam = scene.camera
    grid = ray_grid(cam)
    settings = RenderSettings(samples=1, shadows=True)
    r = args.repeat
    rows = []

    analytic, t_a_build = best(lambda: AnalyticBackend.from_scene(scene), r)
    (v, tri, sphere), t_mesh = best(
        lambda: uv_spheres(centers, radii, args.segments, args.rings), r
    )
    mesh, t_build = best(
        lambda: MeshBackend(v, tri, objects=sphere, colors=scene.spheres.colors[sphere]), r
    )
    rows.append(("setup: build / mesh + BVH", t_a_build, t_mesh + t_build))
    rows.append(("  of which UV meshing (numpy)", None, t_mesh))
    rows.append(("  of which embree build", None, t_build))

    def trace(backend, workers):
        return backend.nearest_grid(grid, cam.clip_start, cam.clip_end, workers=workers)

    traced = {}
    for workers in (1, 2):
        hits_a, t_a = best(lambda w=workers: trace(analytic, w), r)
        hits_m, t_m = best(lambda w=workers: trace(mesh, w), r)
        traced[workers] = (hits_a, hits_m)
        rows.append((f"camera trace, {workers} thread{'s' * (workers > 1)}", t_a, t_m))

    # embree's own share of the mesh trace: one closest-hit call on ready float32 rays (what
    # MeshBackend adds around it: validation, float64 refinement, the hit record).
    o, d = grid.rays()
    o32 = np.ascontiguousarray(o - mesh.center, dtype=np.float32)
    d32 = np.ascontiguousarray(d / np.linalg.norm(d, axis=1, keepdims=True), dtype=np.float32)
    _, t_raw = best(lambda: mesh._scene.run(o32, d32, output=1), r)
    rows.append(("  mesh: embreex run() alone, 1 thread", None, t_raw))

    frame_a, t_ra = best(lambda: render(scene, settings, workers=2), r)
    frame_m, t_rm = best(lambda: render(scene, settings, workers=2, backend=mesh), r)
    rows.append(("render end to end (2 threads)", t_ra, t_rm))
    rows.append(("setup + render", t_a_build + t_ra, t_mesh + t_build + t_rm))

    hits_a, hits_m = traced[2]
    start = time.perf_counter()
    view_a = ViewHits.from_hits(hits_a, d, grid.width, grid.height)
    view_m = ViewHits.from_hits(hits_m, d, grid.width, grid.height, sphere)
    report = compare_views(view_a, view_m, centers, radii, args.segments, args.rings)
    t_cmp = time.perf_counter() - start

    print(
        f"{args.spheres} spheres ({len(tri)} triangles as {args.segments}x{args.rings} UV "
        f"meshes), {width}x{height} px, 1 point light, hard shadows, best of {r}"
    )
    print(f"{'stage':34s} {'analytic s':>11s} {'mesh s':>9s} {'mesh/analytic':>14s}")
    for name, a, m in rows:
        ratio = f"{m / a:13.1f}x" if a and a >= 1e-3 else ""  # no ratio to ~nothing
        a_txt = f"{a:11.3f}" if a is not None else f"{'':11s}"
        print(f"{name:34s} {a_txt} {m:9.3f} {ratio}")
    print(f"{'comparison report (core.compare.report)':34s} {t_cmp:11.3f}")
    sil, depth = report["silhouette"], report["depth_error"]
    print(
        f"mesh vs exact: IoU {sil['iou']:.4f}, depth error max {depth['rel_radius']['max']:.2e} r, "
        f"p95 {depth['rel_radius']['p95']:.2e} r, normal error max "
        f"{report['normal_error_deg']['max']:.2f} deg, radial max {report['radial']['max_rel']:.2e}"
        f" r (bound {report['radial']['bound_rel']:.2e}), violations "
        f"{report['radial']['violations'] + depth['bound_violations']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
