"""Attribute values in bulk, as RGBA rows: what an *Attribute* / *Color Attribute* node reads on
a point cloud's points, a mesh's spheres or triangles, geometry-nodes instances, or an object.

Every reader returns (n, 4) float64: colours as linear RGBA, vectors as (x, y, z, 1), numbers
as (v, v, v, 1); an attribute that is missing reads as zeros, as in Cycles.
"""

from __future__ import annotations

import numpy as np

_KEYS = {
    "FLOAT": ("value", 1),
    "INT": ("value", 1),
    "INT8": ("value", 1),
    "BOOLEAN": ("value", 1),
    "FLOAT_VECTOR": ("vector", 3),
    "FLOAT2": ("vector", 2),
    "FLOAT_COLOR": ("color", 4),
    "BYTE_COLOR": ("color", 4),  # linear, like Cycles reads it
}
COLOR_TYPES = {"FLOAT_COLOR", "BYTE_COLOR"}


def attribute_rgba(attribute) -> np.ndarray | None:
    """(n, 4) rows of one bpy attribute (one foreach_get), None for a type not read here."""
    found = _KEYS.get(attribute.data_type)
    if found is None:
        return None
    key, width = found
    n = len(attribute.data)
    dtype = {"INT": np.int32, "INT8": np.int32, "BOOLEAN": bool}.get(
        attribute.data_type, np.float32
    )
    raw = np.empty(n * width, dtype)
    attribute.data.foreach_get(key, raw)
    values = raw.astype(np.float64).reshape(n, width)
    out = np.ones((n, 4))
    if width == 1:
        out[:, :3] = values
    else:
        out[:, :width] = values
        if width == 2:
            out[:, 2] = 0.0
    return out


def first_color_attribute(data) -> str:
    """The name of the first point-domain colour attribute of a point cloud ('' if none)."""
    n = len(data.points)
    for attribute in data.attributes:
        if (
            attribute.data_type in COLOR_TYPES
            and attribute.domain == "POINT"
            and not attribute.name.startswith(".")
            and len(attribute.data) == n
        ):
            return attribute.name
    return ""


def _named(data, name: str):
    """The attribute a node names on a mesh or point cloud ('' : the default colour one)."""
    if not name:
        colors = getattr(data, "color_attributes", None)
        if colors is not None and hasattr(data, "polygons"):
            index = colors.render_color_index
            if 0 <= index < len(colors):
                return colors[index]
            return None
        name = first_color_attribute(data)
        if not name:
            return None
    return data.attributes.get(name)


def point_values(pointcloud, name: str) -> np.ndarray:
    """(P, 4) values of a point cloud attribute per point (zeros when missing)."""
    n = len(pointcloud.points)
    attribute = _named(pointcloud, name)
    values = attribute_rgba(attribute) if attribute is not None else None
    if values is None or attribute.domain != "POINT" or len(values) != n:
        return np.zeros((n, 4))
    return values


def _mesh_domains(mesh, name: str):
    """(values (D, 4), domain) of a mesh attribute, or None when missing or unreadable."""
    attribute = _named(mesh, name)
    if attribute is None or attribute.domain not in {"POINT", "FACE", "CORNER"}:
        return None
    values = attribute_rgba(attribute)
    return None if values is None else (values, attribute.domain)


def _ints(collection, key: str, n: int) -> np.ndarray:
    out = np.empty(n, np.int32)
    collection.foreach_get(key, out)
    return out


def mesh_part_values(mesh, name: str, labels: np.ndarray, k: int) -> np.ndarray:
    """(k, 4) mean value per sphere of a mesh attribute over the sphere's vertices, faces or
    corners; labels (V,) sphere per vertex (-1: none)."""
    found = _mesh_domains(mesh, name)
    if found is None:
        return np.zeros((k, 4))
    values, domain = found
    if domain == "POINT":
        part = labels
    elif domain == "CORNER":
        part = labels[_ints(mesh.loops, "vertex_index", len(mesh.loops))]
    else:
        starts = _ints(mesh.polygons, "loop_start", len(mesh.polygons))
        part = labels[_ints(mesh.loops, "vertex_index", len(mesh.loops))[starts]]
    keep = part >= 0
    counts = np.maximum(np.bincount(part[keep], minlength=k), 1)
    sums = np.stack([np.bincount(part[keep], values[keep, c], k) for c in range(4)], 1)
    return sums / counts[:, None]


def mesh_triangle_values(mesh, name: str) -> np.ndarray:
    """(T, 4) value per loop triangle of a mesh attribute (the mean of its corners' values)."""
    triangles = mesh.loop_triangles
    t = len(triangles)
    found = _mesh_domains(mesh, name)
    if found is None:
        return np.zeros((t, 4))
    values, domain = found
    if domain == "FACE":
        return values[_ints(triangles, "polygon_index", t)]
    key = "vertices" if domain == "POINT" else "loops"
    corners = np.empty(t * 3, np.int32)
    triangles.foreach_get(key, corners)
    return values[corners.reshape(-1, 3)].mean(axis=1)


def property_rgba(owner, name: str) -> np.ndarray | None:
    """(4,) a custom property or RNA path of an object / datablock as RGBA, None if absent."""
    if owner is None or not name:
        return None
    value = None
    try:
        value = owner[name]
    except (KeyError, TypeError):
        try:
            value = owner.path_resolve(name)
        except (ValueError, TypeError, AttributeError):
            return None
    try:
        floats = np.array([float(v) for v in value], np.float64)
    except TypeError:
        try:
            return np.array([float(value)] * 3 + [1.0])
        except (TypeError, ValueError):
            return None
    except ValueError:
        return None
    out = np.ones(4)
    out[: min(len(floats), 4)] = floats[:4]
    if len(floats) == 1:
        out[:3] = floats[0]
    return out


def object_property(obj, name: str) -> np.ndarray:
    """(4,) an *Attribute* node of type Object: the object's property, else its data's, else 0."""
    for owner in (obj, getattr(obj, "data", None)):
        found = property_rgba(owner, name)
        if found is not None:
            return found
    return np.zeros(4)
