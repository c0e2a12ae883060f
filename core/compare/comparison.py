"""Analytic spheres against the triangles that stand for them, seen through one camera.

The one comparison behind the panel's Compare, ``blender_scripts/compare.py`` and the
tessellation sweep. In: the spheres (core.scene.Spheres, and ellipsoids), the stand-in triangles
with the primitive each stands for (:class:`StandIns`), the camera, and optionally a backend of
other meshes traced in both full-scene renders. Out: a :class:`Comparison`, core.compare.report's
report of what both backends see of the spheres through the pixel centres, its per-pixel errors, the
heatmaps and, given a ``render`` function, the two full-scene frames.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..backends.analytic import AnalyticBackend
from ..backends.combined import CombinedBackend
from ..backends.mesh import MeshBackend
from ..render.camera import ray_grid
from ..scene import Ellipsoids
from .heatmap import comparison_heatmaps
from .report import PixelErrors, ViewHits, compare_views
from .uvsphere import primitive_uv_meshes


@dataclass
class StandIns:
    """Triangles standing for analytic primitives.

    vertices (V, 3), triangles (T, 3) int64; primitive (T,) int64: the primitive a triangle
    stands for (spheres 0..M-1, then ellipsoids M..M+K-1, as core.backends.analytic numbers them),
    -1 for none; corner_normals (T, 3, 3) or None (flat shading); segments, rings (M,): the UV
    tessellation of each sphere's stand-in, for the report's bounds.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    primitive: np.ndarray
    corner_normals: np.ndarray | None
    segments: np.ndarray
    rings: np.ndarray

    @classmethod
    def uv_spheres(cls, spheres, ellipsoids, segments, rings, normals=None) -> StandIns:
        """Blender UV spheres of every primitive (core.compare.uvsphere.primitive_uv_meshes).

        segments, rings: (M + K,) per primitive, or scalars; normals: None, "exact", "blender".
        """
        m, k = len(spheres), len(ellipsoids)
        segments = np.broadcast_to(np.asarray(segments, np.int64), (m + k,))
        rings = np.broadcast_to(np.asarray(rings, np.int64), (m + k,))
        vertices, triangles, primitive, corner = primitive_uv_meshes(
            spheres.centers, spheres.radii, ellipsoids.matrices, segments, rings, normals
        )
        return cls(vertices, triangles, primitive, corner, segments[:m].copy(), rings[:m].copy())

    def rows_of_spheres(self, m: int) -> np.ndarray:
        """(T,) bool: the triangles standing for one of the first ``m`` primitives (the spheres)."""
        return (self.primitive >= 0) & (self.primitive < m)


@dataclass
class Comparison:
    """report: core.compare.report's JSON-serialisable report; pixels: its
    core.compare.report.PixelErrors; frames: (analytic, mesh) core.frame.Frames of the full scene,
    None when not rendered."""

    report: dict
    pixels: PixelErrors
    frames: tuple | None = None

    @cached_property
    def heatmaps(self) -> dict:
        """core.compare.heatmap.comparison_heatmaps of the pixels: name -> (H + legend, W, 4)
        RGBA."""
        return comparison_heatmaps(self.pixels)


def trace_view(backend, camera, workers=None, sphere_of_primitive=None) -> tuple[ViewHits, float]:
    """Trace a core.scene.Camera's pixel-centre rays through a backend: (ViewHits, seconds)."""
    grid = ray_grid(camera)
    start = time.perf_counter()
    if hasattr(backend, "nearest_grid"):
        hits = backend.nearest_grid(grid, camera.clip_start, camera.clip_end, workers=workers)
    else:
        o, d = grid.rays()
        hits = backend.nearest(o, d, camera.clip_start, camera.clip_end, workers=workers)
    seconds = time.perf_counter() - start
    _, d = grid.rays()
    view = ViewHits.from_hits(hits, d, grid.width, grid.height, sphere_of_primitive)
    return view, seconds


def scene_backends(spheres, ellipsoids, stand_ins: StandIns, others=None, timings=None):
    """(analytic, mesh): full-scene backends of the primitives, exact and as their stand-ins,
    each with the ``others`` backend (core.backends.combined.CombinedBackend) when given.

    The stand-ins carry their primitive's instance id, colour, material row and pass index, so
    both render the same materials and differ in geometry only. timings: a
    {"analytic": {}, "mesh": {}} dict that gets each backend's "build" seconds.
    """
    timings = timings if timings is not None else {"analytic": {}, "mesh": {}}
    colors = np.concatenate([spheres.colors, ellipsoids.colors]).reshape(-1, 3)
    pass_index = np.concatenate([spheres.pass_index, ellipsoids.pass_index])
    object_id = np.concatenate([spheres.object_id, ellipsoids.object_id])
    material = np.concatenate([spheres.material, ellipsoids.material])
    primitive = stand_ins.primitive
    start = time.perf_counter()
    mesh = MeshBackend(
        stand_ins.vertices,
        stand_ins.triangles,
        objects=object_id[primitive],
        corner_normals=stand_ins.corner_normals,
        colors=colors[primitive],
        pass_index=pass_index[primitive],
        materials=material[primitive],
    )
    timings["mesh"]["build"] = time.perf_counter() - start
    start = time.perf_counter()
    analytic = AnalyticBackend(spheres, ellipsoids)
    timings["analytic"]["build"] = time.perf_counter() - start
    if others is None:
        return analytic, mesh
    return CombinedBackend(analytic, others), CombinedBackend(mesh, others)


def compare_spheres(
    spheres,
    stand_ins: StandIns,
    camera,
    *,
    ellipsoids=None,
    others=None,
    render=None,
    workers=None,
    timings: dict | None = None,
    stage: str = "",
) -> Comparison:
    """Compare analytic spheres with their stand-in triangles through ``camera``.

    spheres: core.scene.Spheres (M); stand_ins: their triangles (primitives >= M are ellipsoids,
    traced in the full-scene renders only); ellipsoids: core.scene.Ellipsoids (default none);
    others: a backend of further meshes for the full-scene renders; render: ``render(backend,
    label) -> (Frame, seconds)``, called for the full-scene analytic and mesh backends (None: no
    frames). timings: {"analytic": {stage: s}, "mesh": {stage: s}} so far, copied and extended
    with "build" (the traced backends; with ``render`` the full-scene ones), "render" and
    "trace", each name prefixed with ``stage``.
    """
    ellipsoids = Ellipsoids.empty() if ellipsoids is None else ellipsoids
    timings = {side: dict((timings or {}).get(side, {})) for side in ("analytic", "mesh")}
    build, trace = f"{stage}build", f"{stage}trace"
    frames = None
    if render is not None:
        built = {"analytic": {}, "mesh": {}}
        full_analytic, full_mesh = scene_backends(spheres, ellipsoids, stand_ins, others, built)
        for side in ("analytic", "mesh"):
            timings[side][build] = built[side]["build"]
        analytic_frame, timings["analytic"][f"{stage}render"] = render(
            full_analytic, "analytic render"
        )
        mesh_frame, timings["mesh"][f"{stage}render"] = render(full_mesh, "mesh render")
        frames = (analytic_frame, mesh_frame)

    start = time.perf_counter()
    analytic = AnalyticBackend(spheres)
    analytic_seconds = time.perf_counter() - start
    rows = stand_ins.rows_of_spheres(len(spheres))
    start = time.perf_counter()
    mesh = MeshBackend(
        stand_ins.vertices,
        stand_ins.triangles[rows],
        corner_normals=None if stand_ins.corner_normals is None else stand_ins.corner_normals[rows],
    )
    mesh_seconds = time.perf_counter() - start
    if render is None:
        timings["analytic"][build], timings["mesh"][build] = analytic_seconds, mesh_seconds
    a_view, timings["analytic"][trace] = trace_view(analytic, camera, workers)
    m_view, timings["mesh"][trace] = trace_view(mesh, camera, workers, stand_ins.primitive[rows])
    report, pixels = compare_views(
        a_view,
        m_view,
        spheres.centers,
        spheres.radii,
        stand_ins.segments,
        stand_ins.rings,
        timings,
        return_pixels=True,
    )
    return Comparison(report, pixels, frames)


def compare_uv_spheres(
    spheres, camera, segments: int = 32, rings: int = 16, normals=None, workers=None
) -> Comparison:
    """compare_spheres against Blender UV spheres of one tessellation, their generation timed
    as the mesh side's "mesh" stage. normals: None (flat), "blender" (smooth shaded)."""
    start = time.perf_counter()
    stand_ins = StandIns.uv_spheres(spheres, Ellipsoids.empty(), segments, rings, normals)
    timings = {"analytic": {}, "mesh": {"mesh": time.perf_counter() - start}}
    return compare_spheres(spheres, stand_ins, camera, workers=workers, timings=timings)
