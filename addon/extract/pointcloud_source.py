"""Point clouds as a sphere source: every point a sphere, read in bulk."""

from __future__ import annotations

import numpy as np

from .materials import clamped_slots
from .records import SphereEntry

DEFAULT_POINT_RADIUS = 0.01  # Cycles' radius for point clouds without a radius attribute


def pointcloud_spheres(pointcloud) -> SphereEntry:
    """Every point a sphere: 'position', 'radius' (default DEFAULT_POINT_RADIUS) and the
    'material_index' slot. Points without a finite position and a finite radius > 0 are kept
    here: placing them (core.detect.instances) leaves them out and counts them per object."""
    n = len(pointcloud.points)
    position = np.empty(n * 3, np.float32)
    pointcloud.attributes["position"].data.foreach_get("vector", position)
    radius_attribute = pointcloud.attributes.get("radius")
    radii = np.full(n, DEFAULT_POINT_RADIUS, np.float32)
    if radius_attribute is not None and radius_attribute.data_type == "FLOAT":
        radius_attribute.data.foreach_get("value", radii)
    slots = None
    index_attribute = pointcloud.attributes.get("material_index")
    if index_attribute is not None and index_attribute.data_type == "INT":
        indices = np.empty(n, np.int32)
        index_attribute.data.foreach_get("value", indices)
        slots = clamped_slots(indices, pointcloud)
    return SphereEntry(
        position.reshape(-1, 3).astype(np.float64),
        radii.astype(np.float64),
        data=pointcloud,
        slots=slots,
    )
