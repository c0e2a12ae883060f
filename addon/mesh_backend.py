"""The Mesh (embreex) backend for the panel: the analytic objects' real triangles, traced by
core.backends.mesh.MeshBackend, with each triangle's own base colour and material row (its face's
material, as Cycles), and the spheres' pass indices and instance ids.
``read_triangles`` / ``world_triangles`` are shared with the hybrid meshes (hybrid.py)."""

from __future__ import annotations

import numpy as np

from .core.backends.mesh import INSTALL_HINT, MeshBackend, embreex_available, instance_mesh


def read_triangles(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bpy Mesh's vertices (V, 3), loop triangles (T, 3) and their corner split normals
    (T, 3, 3), local space, with foreach_get."""
    vertices = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", vertices)
    triangles = mesh.loop_triangles
    tris = np.empty(len(triangles) * 3, np.int32)
    triangles.foreach_get("vertices", tris)
    normals = np.empty(len(triangles) * 9, np.float32)
    triangles.foreach_get("split_normals", normals)
    return vertices.reshape(-1, 3), tris.reshape(-1, 3), normals.reshape(-1, 3, 3)


def world_triangles(parts) -> dict:
    """MeshBackend arguments (vertices, triangles, objects, corner_normals, colors, pass_index,
    materials) of several instanced meshes: parts = iterable of (vertices (V, 3), triangles
    (T, 3), corner normals (T, 3, 3), matrices (k, 4, 4), colors (k*T, 3) and materials (k*T,)
    per triangle (instance-major), pass_index (k,), ids (k,)), local space."""
    vertices, triangles, objects, normals, colors, pass_index, materials = ([] for _ in range(7))
    offset = 0
    for v, t, n, matrices, color, material, passes, ids in parts:
        world, tris, instance, corner = instance_mesh(v, t, matrices, n)
        vertices.append(world)
        triangles.append(tris + offset)
        offset += len(world)
        objects.append(np.asarray(ids, np.int64)[instance])
        normals.append(corner)
        colors.append(np.asarray(color, np.float64).reshape(-1, 3))
        materials.append(np.asarray(material, np.int64).reshape(-1))
        pass_index.append(np.asarray(passes, np.int64)[instance])
    return {
        "vertices": np.concatenate(vertices),
        "triangles": np.concatenate(triangles),
        "objects": np.concatenate(objects),
        "corner_normals": np.concatenate(normals),
        "colors": np.concatenate(colors),
        "pass_index": np.concatenate(pass_index),
        "materials": np.concatenate(materials),
    }


def sphere_mesh_parts(extraction) -> list[tuple]:
    """world_triangles parts of the analytic objects that came from a mesh."""
    parts = []
    for item in extraction.triangles():
        v, t, n = read_triangles(item.mesh)
        parts.append(
            (v, t, n, item.matrices, item.colors, item.materials, item.pass_index, item.object_ids)
        )
    return parts


def mesh_backend(extraction) -> MeshBackend:
    """One MeshBackend for every analytic object instance of ``extraction`` that came from a
    mesh. Raises ValueError when embreex is missing or there are no triangles."""
    if not embreex_available():
        raise ValueError(INSTALL_HINT)
    parts = sphere_mesh_parts(extraction)
    if not parts:
        raise ValueError("No mesh spheres to trace with the mesh backend (point clouds only)")
    return MeshBackend(**world_triangles(parts))
