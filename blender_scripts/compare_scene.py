"""The comparison of an extracted Blender scene: its primitives as UV-sphere stand-ins, and
core.compare.comparison run on them with both full-scene renders (compare.py, render.py --backend
compare), or the stand-ins alone as a render's mesh backend (render.py --tessellation).

Each primitive is meshed as the UV sphere of its own object (the add-on's extraction knows its
segments × rings; point clouds and ico spheres: 32×16), or every one as ``--tessellation SxR``.
"""

from __future__ import annotations

import time

import numpy as np

from blender_scripts import cli
from blender_scripts.rendering import render_frame

DEFAULT_TESSELLATION = (32, 16)


def primitive_tessellations(extracted, override=None) -> tuple[np.ndarray, np.ndarray]:
    """(segments, rings) per analytic primitive (spheres, then ellipsoids): the override, the
    extracted ones, DEFAULT_TESSELLATION where a primitive has none."""
    n = extracted.spheres
    if override is not None:
        return np.full(n, override[0]), np.full(n, override[1])
    known = extracted.details.get("tessellations")
    if known is None:
        return np.full(n, DEFAULT_TESSELLATION[0]), np.full(n, DEFAULT_TESSELLATION[1])
    seg, rng = np.asarray(known, np.int64).reshape(n, 2).T
    fallback = seg <= 0
    return (
        np.where(fallback, DEFAULT_TESSELLATION[0], seg),
        np.where(fallback, DEFAULT_TESSELLATION[1], rng),
    )


def uv_stand_ins(project, extracted, tessellation=None, smooth: bool = False):
    """(core.compare.comparison.StandIns, seconds): UV spheres of the extracted primitives, smooth:
    with the surfaces' exact normals at their vertices. One clear line without embreex."""
    core = project.core
    if not core.backends.mesh.embreex_available():
        raise cli.ScriptError(core.backends.mesh.INSTALL_HINT)
    scene = extracted.scene
    start = time.perf_counter()
    segments, rings = primitive_tessellations(extracted, tessellation)
    stand_ins = core.compare.comparison.StandIns.uv_spheres(
        scene.spheres, scene.ellipsoids, segments, rings, "exact" if smooth else None
    )
    return stand_ins, time.perf_counter() - start


def stand_in_backend(project, extracted, tessellation):
    """The full-scene mesh backend of UV-sphere stand-ins (and the other meshes, when read)."""
    stand_ins, _ = uv_stand_ins(project, extracted, tessellation)
    scene = extracted.scene
    _, mesh = project.core.compare.comparison.scene_backends(
        scene.spheres, scene.ellipsoids, stand_ins, extracted.details.get("others")
    )
    return mesh


def run_comparison(project, extracted, settings, args):
    """Both full-scene renders and the comparison of the extracted scene's spheres with their
    stand-ins: a core.compare.comparison.Comparison (its frames: analytic, mesh)."""
    scene = extracted.scene
    stand_ins, mesh_seconds = uv_stand_ins(
        project, extracted, getattr(args, "tessellation", None), getattr(args, "smooth", False)
    )
    timings = {
        "analytic": {"extract": extracted.seconds},
        "mesh": {"extract": extracted.seconds, "mesh": mesh_seconds},
    }

    def render(backend, label):
        return render_frame(project, scene, settings, backend, args, label)

    return project.core.compare.comparison.compare_spheres(
        scene.spheres,
        stand_ins,
        scene.camera,
        ellipsoids=scene.ellipsoids,
        others=extracted.details.get("others"),
        render=render,
        workers=args.workers,
        timings=timings,
    )


def summary_lines(report: dict, extracted, width: int, height: int) -> list[str]:
    """The lines a comparison prints at its end."""
    t = report["timings"]
    depth, normal, sil = report["depth_error"], report["normal_error_deg"], report["silhouette"]

    def fmt(x, spec=".3g"):
        return "n/a" if x is None else format(x, spec)

    skipped = f"{len(extracted.skipped)}" + (
        f": {', '.join(extracted.skipped)}" if extracted.skipped else ""
    )
    return [
        f"spheres found: {extracted.spheres} (skipped objects {skipped})",
        f"image: {width}x{height}; extraction {extracted.seconds:.2f} s",
        f"analytic render {t['analytic']['render']:.2f} s, mesh render "
        f"{t['mesh']['render']:.2f} s (+ mesh build {t['mesh']['build']:.2f} s); "
        f"render time ratio mesh/analytic {fmt(t['render_time_ratio'], '.2f')}, total time "
        f"ratio {fmt(t['total_time_ratio'], '.2f')}",
        f"silhouette IoU {fmt(sil['iou'], '.4f')} ({sil['analytic_only']} px analytic only, "
        f"{sil['mesh_only']} px mesh only)",
        f"depth error / radius: mean {fmt(depth['rel_radius']['mean'])}, p95 "
        f"{fmt(depth['rel_radius']['p95'])}, max {fmt(depth['rel_radius']['max'])} "
        f"(bound {fmt(depth['bound_rel_max'])}, violations {depth['bound_violations']})",
        f"normal error: mean {fmt(normal['mean'])} deg, p95 {fmt(normal['p95'])} deg, "
        f"max {fmt(normal['max'])} deg",
    ]
