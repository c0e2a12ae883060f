"""The object types whose data holds spheres: the one table of sphere sources."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class SphereSource:
    """One object type that holds spheres. size(data): its vertices / points; entry(catalog,
    data, mode): its entry id in an EntryCatalog or why it has none; has_triangles: instances
    that are not analytic are traced as triangles in hybrid renders; silent_when_empty: an object
    of no elements is passed over unreported (a geometry-nodes host whose output is only
    instances) instead of being skipped as no sphere."""

    type: str
    size: Callable
    entry: Callable
    has_triangles: bool
    silent_when_empty: bool


SPHERE_SOURCES = {
    source.type: source
    for source in (
        SphereSource(
            "MESH",
            size=lambda mesh: len(mesh.vertices),
            entry=lambda catalog, mesh, mode: catalog.mesh_entry(mesh, mode),
            has_triangles=True,
            silent_when_empty=True,
        ),
        SphereSource(
            "POINTCLOUD",
            size=lambda pointcloud: len(pointcloud.points),
            entry=lambda catalog, pointcloud, mode: catalog.pointcloud_entry(pointcloud),
            has_triangles=False,
            silent_when_empty=False,
        ),
    )
}


def is_sphere_source(object_type: str) -> bool:
    """Whether objects of ``object_type`` ("MESH", "LIGHT", ...) may hold spheres."""
    return object_type in SPHERE_SOURCES


def traced_as_triangles(object_type: str, data) -> bool:
    """Whether a non-analytic instance of this data is traced as triangles in hybrid renders."""
    source = SPHERE_SOURCES[object_type]
    return source.has_triangles and source.size(data) > 0
