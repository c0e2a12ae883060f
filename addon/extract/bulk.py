"""The fast path over a depsgraph: plain objects from ``depsgraph.objects`` and geometry-nodes
instances read in bulk (Blender 4.5+), for scenes without other instancers."""

from __future__ import annotations

import bpy
import numpy as np

from .collector import InstanceCollector
from .geometry_nodes import read_geometry_nodes
from .lights import light_from_blender
from .objects import add_object_instance
from .overrides import override_mode
from .sources import is_sphere_source
from .visibility import RenderVisibility


def has_geometry_nodes(original) -> bool:
    """Whether an object has a geometry-nodes modifier enabled in renders."""
    return any(m.type == "NODES" and m.show_render for m in original.modifiers)


def world_matrices(objects, count: int) -> np.ndarray:
    """(count, 4, 4) float64 world matrices of a collection of objects (``depsgraph.objects``)
    with one foreach_get, in the collection's order (Blender stores them column by column)."""
    flat = np.empty(count * 16, np.float64)
    objects.foreach_get("matrix_world", flat)
    return flat.reshape(count, 4, 4).transpose(0, 2, 1)


def collect_bulk(
    collector: InstanceCollector, depsgraph, visibility: RenderVisibility, lights: list
) -> bool:
    """Fill ``collector`` and ``lights``; False when the scene needs the instance iterator (the
    collector is then partly filled: discard it)."""
    if not hasattr(bpy.types.Object, "evaluated_geometry"):
        return False
    objects = list(depsgraph.objects)
    if any(o.is_instancer for o in objects):
        return False
    matrices = world_matrices(depsgraph.objects, len(objects))
    for obj, matrix in zip(objects, matrices, strict=True):
        original = obj.original
        if obj.type == "LIGHT":
            if visibility(original, True, geometry=False):
                lights.append(light_from_blender(obj.data, obj.matrix_world))
            continue
        if not is_sphere_source(obj.type) or not visibility(original, True):
            continue
        mode = override_mode(original)
        if obj.type == "MESH" and has_geometry_nodes(original):
            if not read_geometry_nodes(collector, obj):
                return False  # the caller starts over with a fresh collector
        add_object_instance(collector, obj, matrix, original.name, mode)
    return True
