"""Hybrid scenes: the mesh objects that are not spheres (a ground plane, a cube, Suzanne) traced
through embreex together with the analytic spheres in one image
(core.backends.combined.CombinedBackend: nearest hit wins, shadows cast between both ways). Without
embreex: spheres only, and a message saying what was left out and what to install."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core.backends.analytic import AnalyticBackend
from .core.backends.combined import CombinedBackend
from .core.backends.mesh import INSTALL_HINT, MeshBackend, embreex_available
from .mesh_backend import mesh_backend, read_triangles, world_triangles


@dataclass
class SceneBackend:
    """What renders a scene: backend (None: the analytic spheres alone), the number of other
    mesh objects traced, and ``left_out`` (a user message, '' when nothing was left out)."""

    backend: object
    traced: int = 0
    left_out: str = ""
    build_seconds: float = 0.0


def other_mesh_backend(extraction) -> MeshBackend | None:
    """One MeshBackend of every non-analytic mesh object instance of ``extraction`` (world-space
    loop triangles, corner normals, each triangle's colour and material row, pass indices);
    None when there are no triangles. Needs embreex (core.backends.mesh.EmbreexMissingError
    otherwise)."""
    parts = []
    for item in extraction.others():
        v, t, n = read_triangles(item.mesh)
        if len(t) == 0:
            continue
        k = len(item.matrices)
        parts.append(
            (
                v,
                t,
                n,
                item.matrices,
                item.colors,
                item.materials,
                np.full(k, item.pass_index),
                item.object_ids,
            )
        )
    if not parts:
        return None
    return MeshBackend(**world_triangles(parts))


def left_out_message(names: list[str], first: int = 3) -> str:
    """'2 mesh objects left out (Cube, Plane): <what to install>' or '' without names."""
    if not names:
        return ""
    shown = ", ".join(names[:first]) + (", ..." if len(names) > first else "")
    plural = "s" if len(names) != 1 else ""
    return f"{len(names)} mesh object{plural} left out ({shown}): {INSTALL_HINT}"


def scene_backend(extraction, kind: str = "ANALYTIC", trace_meshes: bool = True) -> SceneBackend:
    """The backend of a render: kind "ANALYTIC" (exact spheres) or "MESH" (the spheres' own
    triangles), plus the other meshes when ``trace_meshes`` and embreex is importable.

    Raises ValueError for "MESH" without embreex or without mesh spheres (a scene without any
    spheres renders its other meshes and the world, as with "ANALYTIC")."""
    import time

    start = time.perf_counter()
    primary = mesh_backend(extraction) if kind == "MESH" and extraction.primitive_count else None
    names = extraction.other_names()
    if not trace_meshes or not names:
        return SceneBackend(primary, 0, "", time.perf_counter() - start)
    if not embreex_available():
        return SceneBackend(primary, 0, left_out_message(names), time.perf_counter() - start)
    others = other_mesh_backend(extraction)
    if others is None:
        return SceneBackend(primary, 0, "", time.perf_counter() - start)
    first = AnalyticBackend.from_scene(extraction.scene) if primary is None else primary
    return SceneBackend(CombinedBackend(first, others), len(names), "", time.perf_counter() - start)
