"""Each element's base colour and material row: the placed spheres and ellipsoids (one per
local sphere of an instance) and the triangles of the meshes traced by the mesh backend (one per
loop triangle of an instance), resolved by the collector's materials.MaterialResolver."""

from __future__ import annotations

import numpy as np

from . import attribute_values
from .catalog import entry_values
from .collector import InstanceCollector
from .materials import ElementLookups, clamped_slots
from .mesh_source import face_material_indices
from .records import InstanceTable


def _geometry_values(collector, name, entries, bindings, local) -> np.ndarray:
    """(n, 4) an attribute of n primitives, read from their instance's own datablocks: entries
    (n,), bindings (n,), local (n,) their row in the entry; one read per (entry, binding)."""
    n = len(entries)
    if n == 0:
        return np.zeros((0, 4))
    width = int(bindings.max()) + 1
    keys = entries * width + bindings
    if keys.min() == keys.max():  # one (entry, binding): no grouping pass
        groups, members = keys[:1], [slice(None)]
    else:
        groups, group = np.unique(keys, return_inverse=True)
        members = [group.reshape(-1) == g for g in range(len(groups))]
    out = np.zeros((n, 4))
    for key, chosen in zip(groups.tolist(), members, strict=True):
        entry, binding = divmod(key, width)
        parts = collector.resolver.bindings[binding].parts
        values = entry_values(collector.catalog.entries[entry], name, parts)
        out[chosen] = values[local[chosen]]
    return out


def primitive_styles(collector: InstanceCollector, table: InstanceTable, components, instances):
    """(colors (n, 3), material rows (n,)) of n placed primitives: components (n,) their rows in
    the catalog's local spheres, instances (n,) their rows in ``table``."""
    components = np.asarray(components, np.int64)
    instances = np.asarray(instances, np.int64)
    catalog = collector.catalog
    entries = table.entries[instances]
    bindings = table.bindings[instances]
    local = components - catalog.local_starts()[entries]
    lookups = ElementLookups(
        geometry_of=lambda name: _geometry_values(collector, name, entries, bindings, local),
        instancer_of=lambda name: collector.instance_values(
            name, table.batches[instances], table.batch_rows[instances]
        ),
    )
    slots = catalog.local_slots()[components]
    return collector.resolver.resolve(bindings, slots, lookups)


def triangle_slots(mesh) -> np.ndarray:
    """(T,) int64 the material slot of each loop triangle (its face's, clamped)."""
    triangles = mesh.loop_triangles
    faces = np.empty(len(triangles), np.int32)
    triangles.foreach_get("polygon_index", faces)
    return clamped_slots(face_material_indices(mesh), mesh)[faces]


def triangle_styles(collector: InstanceCollector, mesh, bindings, batches, rows):
    """(colors (k*T, 3), material rows (k*T,)) of every loop triangle of k instances of
    ``mesh`` (instance-major): bindings (k,), batches (k,) / rows (k,) their bulk source."""
    slots = triangle_slots(mesh)
    t, k = len(slots), len(bindings)
    bindings = np.asarray(bindings, np.int64)

    def geometry_of(name):
        out = np.zeros((k, t, 4))
        for b in np.unique(bindings).tolist():
            own = collector.resolver.bindings[b].parts[0]  # the instance's own mesh
            if not hasattr(own, "loop_triangles") or len(own.loop_triangles) != t:
                own = mesh
            out[bindings == b] = attribute_values.mesh_triangle_values(own, name)
        return out.reshape(k * t, 4)

    lookups = ElementLookups(
        geometry_of=geometry_of,
        instancer_of=lambda name: np.repeat(
            collector.instance_values(name, np.asarray(batches), np.asarray(rows)), t, axis=0
        ),
    )
    return collector.resolver.resolve(np.repeat(bindings, t), np.tile(slots, k), lookups)
