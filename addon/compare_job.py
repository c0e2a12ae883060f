"""The panel's Compare: the analytic spheres against their own UV-sphere meshes through the scene
camera's pixel centres (core.compare.comparison), with the three heatmaps.

Only spheres whose mesh is a Blender UV sphere (segments x rings inferred by extraction) are
compared: the report's bounds need the tessellation. Ellipsoids, ico spheres and point clouds
are rendered but not compared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core.compare import comparison
from .core.scene import Spheres
from .mesh_backend import sphere_mesh_parts, world_triangles

IMAGE_NAMES = {
    "depth_error": "Analytic Spheres Depth Error",
    "normal_error": "Analytic Spheres Normal Error",
    "silhouette": "Analytic Spheres Silhouette",
}


@dataclass
class Comparison:
    """report: core.compare.report's JSON-serialisable report; heatmaps: name -> (H + legend, W, 4)
    RGBA top-first; spheres: how many spheres were compared (of ``total``)."""

    report: dict
    heatmaps: dict
    spheres: int
    total: int


def triangle_spheres(extraction, known: np.ndarray, objects, vertices, triangles) -> np.ndarray:
    """(T,) index into the compared spheres (``known`` sphere indices) of each sphere-mesh
    triangle, -1 for triangles of spheres not compared (and of ellipsoids).

    objects (T,): the triangle's instance id. An instance holding several spheres (an array
    modifier's copies) gives each triangle to the sphere whose centre is nearest its centroid.
    """
    spheres = extraction.scene.spheres
    n_inst = int(max(objects.max(initial=-1), spheres.object_id.max(initial=-1))) + 1
    compared = np.full(len(spheres), -1, np.int64)
    compared[known] = np.arange(len(known))
    per_instance = np.bincount(spheres.object_id, minlength=n_inst)
    single = np.full(n_inst, -1, np.int64)
    ones = per_instance[spheres.object_id] == 1
    single[spheres.object_id[ones]] = compared[ones]
    result = single[objects]
    multi = np.flatnonzero(per_instance > 1)
    if multi.size:
        centroid = vertices[triangles].mean(axis=1)
        for inst in multi:  # a loop per multi-sphere instance, not per triangle
            rows = np.flatnonzero(objects == inst)
            own = np.flatnonzero(spheres.object_id == inst)
            d = np.linalg.norm(centroid[rows, None] - spheres.centers[own][None], axis=2)
            result[rows] = compared[own[np.argmin(d, axis=1)]]
    return result


def compare_spheres(extraction, timings: dict, workers=None) -> Comparison:
    """Report and heatmaps of the analytic spheres vs their meshes. timings: {"analytic":
    {stage: s}, "mesh": {stage: s}} of the renders so far (extended with the comparison's own
    "compare build" and "compare trace"). Raises ValueError when no sphere has a known UV
    tessellation."""
    scene = extraction.scene
    segments, rings = extraction.sphere_tessellation
    known = np.flatnonzero(segments > 0)
    if known.size == 0:
        raise ValueError(
            "Compare needs UV spheres (Add > Mesh > UV Sphere): none of the "
            f"{len(scene.spheres)} spheres has a known segments x rings tessellation"
        )
    spheres = Spheres(scene.spheres.centers[known], scene.spheres.radii[known])
    arrays = world_triangles(sphere_mesh_parts(extraction))
    sphere = triangle_spheres(
        extraction, known, arrays["objects"], arrays["vertices"], arrays["triangles"]
    )
    stand_ins = comparison.StandIns(
        arrays["vertices"],
        arrays["triangles"],
        sphere,
        arrays["corner_normals"],
        segments[known],
        rings[known],
    )
    result = comparison.compare_spheres(
        spheres, stand_ins, scene.camera, workers=workers, timings=timings, stage="compare "
    )
    return Comparison(result.report, result.heatmaps, int(known.size), len(scene.spheres))
