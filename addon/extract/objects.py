"""One object instance of a sphere source (a mesh or point cloud object): its entry and style,
or why it is skipped, or its triangles for hybrid renders."""

from __future__ import annotations

from .collector import InstanceCollector
from .records import ResolvedInstance
from .sources import SPHERE_SOURCES, traced_as_triangles


def resolve_object(
    collector: InstanceCollector, obj, data, original, name: str, mode: str, instancer=None
) -> ResolvedInstance | None:
    """How an instance of a sphere-source object's data is drawn, or None: not a sphere (then
    reported as skipped) or empty; instancer: the original object instancing it, if any."""
    source = SPHERE_SOURCES[obj.type]
    if source.silent_when_empty and source.size(data) == 0:
        return None  # e.g. a geometry-nodes object whose output is only instances
    entry = source.entry(collector.catalog, data, mode)
    if isinstance(entry, str):
        collector.skip(name, entry)
        return None
    binding, pass_index = collector.object_style(original, data, instancer)
    return ResolvedInstance(entry, binding, pass_index, collector.name_id(name))


def is_other_mesh(collector: InstanceCollector, obj_type: str, data, name: str, mode: str):
    """Whether a sphere-source instance that did not resolve is traced as triangles in hybrid
    renders: a mesh with vertices, overridden Never or skipped as no sphere."""
    not_analytic = mode == "NEVER" or name in collector.skipped
    return traced_as_triangles(obj_type, data) and not_analytic


def add_object_instance(collector: InstanceCollector, obj, matrix, name: str, mode: str) -> None:
    """One instance (world matrix (4, 4)) of a sphere-source object: analytic, or kept as
    triangles for hybrid renders when it is no sphere or overridden Never."""
    if mode != "NEVER":
        resolved = resolve_object(collector, obj, obj.data, obj.original, name, mode)
        if resolved is not None:
            collector.add_resolved(matrix, resolved)
            return
    if is_other_mesh(collector, obj.type, obj.data, name, mode):
        collector.add_other(obj.data, obj.original, matrix, name)
