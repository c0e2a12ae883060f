"""Mesh datablocks as a sphere source: read in bulk, fitted with core.detect.spherefit, and their UV
sphere tessellation recognised with core.detect.uvtopology."""

from __future__ import annotations

import numpy as np

from ..core.detect import spherefit, uvtopology
from ..core.detect.spherefit import MeshArrays
from .materials import clamped_slots
from .records import SphereEntry


def _attribute(mesh, name: str, width: int, dtype, key: str):
    """A built-in attribute's data with one foreach_get (fast path), or None if absent."""
    attribute = mesh.attributes.get(name)
    if attribute is None:
        return None
    out = np.empty(len(attribute.data) * width, dtype)
    attribute.data.foreach_get(key, out)
    return out


def read_mesh(mesh) -> MeshArrays:
    """All arrays of a bpy Mesh with foreach_get (no Python loop per element). Reads the
    built-in attributes (position, .edge_verts, .corner_vert, .corner_edge: Blender 4.x/5.x,
    ~100x faster) and falls back to the element collections."""
    nv, ne, nl, nf = len(mesh.vertices), len(mesh.edges), len(mesh.loops), len(mesh.polygons)
    co = _attribute(mesh, "position", 3, np.float32, "vector")
    if co is None or len(co) != nv * 3:
        co = np.empty(nv * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
    edges = _attribute(mesh, ".edge_verts", 2, np.int32, "value")
    if edges is None or len(edges) != ne * 2:
        edges = np.empty(ne * 2, np.int32)
        mesh.edges.foreach_get("vertices", edges)
    loop_vertex = _attribute(mesh, ".corner_vert", 1, np.int32, "value")
    if loop_vertex is None or len(loop_vertex) != nl:
        loop_vertex = np.empty(nl, np.int32)
        mesh.loops.foreach_get("vertex_index", loop_vertex)
    loop_edge = _attribute(mesh, ".corner_edge", 1, np.int32, "value")
    if loop_edge is None or len(loop_edge) != nl:
        loop_edge = np.empty(nl, np.int32)
        mesh.loops.foreach_get("edge_index", loop_edge)
    loop_start = np.empty(nf, np.int32)
    mesh.polygons.foreach_get("loop_start", loop_start)
    loop_total = np.diff(np.append(loop_start, nl)).astype(np.int32)
    return MeshArrays(
        co.reshape(-1, 3).astype(np.float64),
        edges.reshape(-1, 2),
        loop_vertex,
        loop_edge,
        loop_start,
        loop_total,
    )


def face_material_indices(mesh) -> np.ndarray:
    """(F,) int32 ``material_index`` of each face (zeros without the attribute), one
    foreach_get."""
    faces = np.zeros(len(mesh.polygons), np.int32)
    attribute = mesh.attributes.get("material_index")
    if attribute is not None and attribute.domain == "FACE" and len(attribute.data) == len(faces):
        attribute.data.foreach_get("value", faces)
    return faces


def sphere_slots(arrays: MeshArrays, faces: np.ndarray, labels, k: int, mesh) -> np.ndarray:
    """(k,) the material slot most faces of each sphere use (ties: the lower slot); faces (F,)
    material_index, labels (V,) sphere per vertex (None: one sphere)."""
    slots = clamped_slots(faces, mesh)
    if len(slots) == 0:
        return np.zeros(k, np.int64)
    part = np.zeros(len(slots), np.int64) if labels is None else labels[
        arrays.loop_vertex[arrays.loop_start]]  # fmt: skip
    keep = part >= 0
    width = int(slots.max()) + 1
    counts = np.bincount(part[keep] * width + slots[keep], minlength=k * width)
    return counts.reshape(k, width).argmax(axis=1)


def mesh_spheres(arrays: MeshArrays, mode: str, tolerance: float, mesh, faces) -> SphereEntry | str:
    """The spheres of a mesh read by ``read_mesh`` (mode "ALWAYS": the enclosing spheres of its
    parts, else the detected ones at ``tolerance`` x radius), or why it has none; faces (F,) the
    faces' material_index (``face_material_indices``)."""
    if mode == "ALWAYS":
        fit = spherefit.enclosing_spheres(arrays)
    else:
        fit = spherefit.detect_spheres(arrays, tolerance)
    if not fit.ok:
        return fit.reason
    uv = uvtopology.uv_tessellation(arrays, len(fit.radii)) or (0, 0)
    rows = np.tile(np.array(uv, np.int64), (len(fit.radii), 1))
    k = len(fit.radii)
    labels = fit.labels if k > 1 else None
    return SphereEntry(
        fit.centers,
        fit.radii,
        data=mesh,
        mesh=mesh,
        tessellations=rows,
        slots=sphere_slots(arrays, faces, labels, k, mesh),
        labels=labels,
    )
