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
    bindings = table.bindings[instances]

    def geometry_of(name):  # each primitive's entry and row there: read only when asked
        entries = table.entries[instances]
        local = components - catalog.local_starts()[entries]
        return _geometry_values(collector, name, entries, bindings, local)

    lookups = ElementLookups(
        geometry_of=geometry_of,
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


class TriangleStyles:
    """The base colour and material row of every loop triangle of k instances of one mesh
    (k*T rows, instance-major): ``colors`` (k*T, 3) and ``materials`` (k*T,), made when first
    read. Where a triangle's material depends only on its instance and its face's slot, they
    are kept as one value per (instance, slot in use) until then (pair_colors (k*u, 3),
    pair_rows (k*u,); slot_of (T,) each triangle's slot among the u in use), so an F12 of the
    analytic spheres never spreads them over a million triangles."""

    def __init__(self, pair_colors, pair_rows, slot_of=None, used: int = 1):
        self.pair_colors, self.pair_rows = pair_colors, pair_rows
        self.slot_of, self.used = slot_of, used
        self._expanded = None

    def _expand(self) -> tuple[np.ndarray, np.ndarray]:
        if self._expanded is None:
            if self.slot_of is None:  # one value per triangle already
                self._expanded = (self.pair_colors, self.pair_rows)
            else:
                k = len(self.pair_rows) // self.used
                index = (np.arange(k)[:, None] * self.used + self.slot_of[None, :]).reshape(-1)
                self._expanded = (self.pair_colors[index], self.pair_rows[index])
        return self._expanded

    @property
    def colors(self) -> np.ndarray:
        return self._expand()[0]

    @property
    def materials(self) -> np.ndarray:
        return self._expand()[1]


def triangle_styles(collector: InstanceCollector, mesh, bindings, batches, rows) -> TriangleStyles:
    """The TriangleStyles of every loop triangle of k instances of ``mesh``: bindings (k,),
    batches (k,) / rows (k,) their bulk source. Resolved once per (instance, slot in use) when
    no material there reads the triangles' own attributes, else once per triangle."""
    slots = triangle_slots(mesh)
    t, k = len(slots), len(bindings)
    bindings = np.asarray(bindings, np.int64)
    resolver = collector.resolver
    used, slot_of = np.unique(slots, return_inverse=True)
    if t and not resolver.reads_geometry(np.unique(bindings).tolist(), used.tolist()):
        u = len(used)
        lookups = ElementLookups(
            geometry_of=None,  # never asked: no material here reads the geometry
            instancer_of=lambda name: np.repeat(
                collector.instance_values(name, np.asarray(batches), np.asarray(rows)), u, axis=0
            ),
        )
        colors, materials = resolver.resolve(np.repeat(bindings, u), np.tile(used, k), lookups)
        return TriangleStyles(colors, materials, slot_of.reshape(-1), u)

    def geometry_of(name):
        out = np.zeros((k, t, 4))
        for b in np.unique(bindings).tolist():
            own = resolver.bindings[b].parts[0]  # the instance's own mesh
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
    return TriangleStyles(*resolver.resolve(np.repeat(bindings, t), np.tile(slots, k), lookups))
