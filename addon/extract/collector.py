"""Accumulates object instances while the depsgraph is read, as lists and bulk arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core.detect import renderable
from . import attribute_values
from .catalog import EntryCatalog
from .materials import MaterialResolver, binding_key
from .records import InstanceTable, OtherMesh, ResolvedInstance

# Blender 5 converts a Matrix to numpy fastest; 4.x is ~5x faster extending a flat list with
# its rows.
FAST_MATRIX_ARRAY = bpy.app.version >= (5, 0, 0)


@dataclass
class OtherMeshParts:
    """The instances of one non-analytic (mesh, object) so far: matrices, one (4, 4) or (n, 4, 4)
    array per add; sources, per add, (batch source id or -1, rows (n,) in it)."""

    mesh: object
    binding: int
    pass_index: int
    name: str
    matrices: list = field(default_factory=list)
    sources: list = field(default_factory=list)


class InstanceCollector:
    """Analytic instances (matrix + entry + material binding + pass index + name), non-analytic
    mesh instances, object names and skipped objects with their reasons; the material resolver
    (bindings and rows); instance_sources: the geometry-nodes instances (their point cloud of
    instance attributes) each bulk batch was read from."""

    def __init__(self, tolerance: float):
        self.catalog = EntryCatalog(tolerance)
        self.names: list[str] = []
        self.name_index: dict[str, int] = {}
        self.skipped: dict[str, str] = {}
        self.flat = not FAST_MATRIX_ARRAY
        self.matrices: list = []
        self.flat_rows: list[float] = []
        self.entry_ids: list[int] = []
        self.bindings: list = []
        self.pass_indices: list[int] = []
        self.name_ids: list[int] = []
        self.loop_sources: dict[int, tuple[int, int]] = {}  # loop instance -> (source, row)
        self.host_sources: dict[int, int] = {}  # evaluated host pointer -> instance source id
        self.batches: list[tuple] = []
        self.bulk_instances = 0
        self.style_cache: dict[tuple, tuple] = {}
        self.others: dict[tuple, OtherMeshParts] = {}  # (mesh, original) pointers -> parts
        self.resolver = MaterialResolver()
        self.instance_sources: list = []
        # Geometry sets read in bulk stay referenced until the extraction ends, so the pointers
        # the caches are keyed on cannot be reused by a later geometry set.
        self.keep_alive: list = []

    def name_id(self, name: str) -> int:
        i = self.name_index.get(name)
        if i is None:
            i = self.name_index[name] = len(self.names)
            self.names.append(name)
        return i

    def object_style(self, obj, data, instancer=None) -> tuple[int, int]:
        """(material binding, pass index) of an original object rendering ``data`` (a
        datablock or a tuple of them), cached per (object, data, instancer)."""
        parts = data if isinstance(data, tuple) else (data,)
        key = binding_key(obj, parts, instancer)
        style = self.style_cache.get(key)
        if style is None:
            binding = self.resolver.binding(obj, parts, instancer, key)
            style = (binding, int(obj.pass_index) if obj else 0)
            self.style_cache[key] = style
        return style

    def instance_source(self, instances) -> int:
        """The id of a geometry-nodes instances point cloud (kept alive) batches are read from."""
        self.instance_sources.append(instances)
        return len(self.instance_sources) - 1

    def host_source(self, host) -> int:
        """The instance source id of an evaluated geometry-nodes host's instances (read once;
        -1 where this Blender cannot read them: before 4.5)."""
        key = host.as_pointer()
        found = self.host_sources.get(key)
        if found is None:
            found = -1
            if hasattr(host, "evaluated_geometry"):
                geometry = host.evaluated_geometry()
                self.keep_alive.append(geometry)
                instances = geometry.instances_pointcloud()
                if instances is not None:
                    found = self.instance_source(instances)
            self.host_sources[key] = found
        return found

    def instance_values(self, name: str, batches: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(n, 4) the instance attribute ``name`` of n instances given by their batch source
        (-1: not read in bulk: NaN rows) and row in it (attribute_values)."""
        out = np.full((len(batches), 4), np.nan)
        for source in np.unique(batches[batches >= 0]).tolist():
            instances = self.instance_sources[source]
            chosen = (batches == source) & (rows >= 0) & (rows < len(instances.points))
            attribute = instances.attributes.get(name)
            values = attribute_values.attribute_rgba(attribute) if attribute is not None else None
            if values is None or len(values) != len(instances.points):
                values = np.zeros((len(instances.points), 4))
            out[chosen] = values[rows[chosen]]
        return out

    def skip(self, name: str, reason: str) -> None:
        self.skipped.setdefault(name, reason)

    def _other_parts(self, mesh, original, name: str) -> OtherMeshParts:
        key = (mesh.as_pointer(), original.as_pointer())
        parts = self.others.get(key)
        if parts is None:
            binding, pass_index = self.object_style(original, mesh)
            parts = self.others[key] = OtherMeshParts(mesh, binding, pass_index, name)
        return parts

    def add_other(self, mesh, original, matrix, name: str) -> None:
        """One instance of a mesh object that is not analytic (its triangles are traced in hybrid
        renders); matrix (4, 4) copied now."""
        parts = self._other_parts(mesh, original, name)
        parts.matrices.append(np.array(matrix, dtype=np.float64))
        parts.sources.append((-1, np.zeros(1, np.int64)))

    def add_others(self, mesh, original, matrices, name: str, source=(-1, None)) -> None:
        """Many instances of a mesh that is not analytic at once: matrices (n, 4, 4); source:
        (instance source id, rows (n,) in it) or (-1, None)."""
        parts = self._other_parts(mesh, original, name)
        matrices = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        parts.matrices.append(matrices)
        rows = source[1] if source[1] is not None else np.zeros(len(matrices), np.int64)
        parts.sources.append((source[0], np.asarray(rows, np.int64)))

    def add(self, matrix, entry: int, binding: int, pass_index: int, name: str) -> None:
        """One instance: matrix (4, 4) (array or mathutils Matrix, copied now)."""
        self.add_resolved(matrix, ResolvedInstance(entry, binding, pass_index, self.name_id(name)))

    def add_resolved(self, matrix, resolved: ResolvedInstance, source=None) -> None:
        """One instance of a resolved entry; matrix (4, 4) copied now; source: (instance
        source id, its row there) where its instance attributes are known, else None."""
        if source is not None:
            self.loop_sources[len(self.entry_ids)] = source
        if self.flat:
            extend = self.flat_rows.extend
            extend(matrix[0])
            extend(matrix[1])
            extend(matrix[2])
        else:
            self.matrices.append(np.array(matrix, dtype=np.float64))
        entry, binding, pass_index, name_id = resolved  # unpacked: once per instance
        self.entry_ids.append(entry)
        self.bindings.append(binding)
        self.pass_indices.append(pass_index)
        self.name_ids.append(name_id)

    def add_batch(self, matrices, entries, binding: int, pass_index: int, name: str,
                  source=(-1, None)) -> None:  # fmt: skip
        """Many instances at once: matrices (n, 4, 4), entries (n,) int; source: (instance
        source id, rows (n,) in its instances) or (-1, None)."""
        rows = source[1] if source[1] is not None else np.zeros(len(entries), np.int64)
        self.batches.append(
            (matrices, entries, binding, pass_index, self.name_id(name), source[0], rows)
        )
        self.bulk_instances += len(entries)

    def instance_table(self) -> InstanceTable:
        """Every analytic instance so far: the loop ones, then the bulk batches."""
        if self.flat:
            rows = np.array(self.flat_rows, dtype=np.float64).reshape(-1, 3, 4)
            loop = np.zeros((len(rows), 4, 4))
            loop[:, :3] = rows
            loop[:, 3, 3] = 1.0
        else:
            loop = np.array(self.matrices, dtype=np.float64).reshape(-1, 4, 4)
        n = len(self.entry_ids)
        mats = [loop]
        ent = [np.array(self.entry_ids, dtype=np.int64)]
        bind = [np.array(self.bindings, dtype=np.int64)]
        pas = [np.array(self.pass_indices, dtype=np.int64)]
        nam = [np.array(self.name_ids, dtype=np.int64)]
        src = [np.full(n, -1, np.int64)]
        row = [np.zeros(n, np.int64)]
        if self.loop_sources:
            known = np.fromiter(self.loop_sources, np.int64, len(self.loop_sources))
            pairs = np.array(list(self.loop_sources.values()), np.int64).reshape(-1, 2)
            src[0][known], row[0][known] = pairs[:, 0], pairs[:, 1]
        for matrices, entries, binding, pass_index, name, source, rows in self.batches:
            k = len(entries)
            mats.append(matrices)
            ent.append(entries.astype(np.int64))
            bind.append(np.full(k, binding, np.int64))
            pas.append(np.full(k, pass_index, np.int64))
            nam.append(np.full(k, name, np.int64))
            src.append(np.full(k, source, np.int64))
            row.append(np.asarray(rows, np.int64))
        # One bulk batch and no loop instances: its matrices as they are, not copied.
        mats = mats[1] if len(mats) == 2 and len(mats[0]) == 0 else np.concatenate(mats)
        return InstanceTable(
            mats,
            np.concatenate(ent),
            np.concatenate(bind),
            np.concatenate(pas),
            np.concatenate(nam),
            np.concatenate(src),
            np.concatenate(row),
        )

    def other_meshes(self, first_id: int, styles) -> list[OtherMesh]:
        """One OtherMesh per (mesh, object), object ids numbered on from ``first_id``; instances
        whose matrix cannot be rendered (core.detect.renderable: non-finite, zero scale) are left
        out, and a (mesh, object) with none left too. styles(mesh, bindings (k,), batches (k,),
        rows (k,)) -> (colors (k*T, 3), materials (k*T,)) per triangle."""
        found = []
        for parts in self.others.values():
            # Single instances are (4, 4), bulk ones (n, 4, 4).
            matrices = np.concatenate([m.reshape(-1, 4, 4) for m in parts.matrices])
            batches = np.concatenate([np.full(len(r), s, np.int64) for s, r in parts.sources])
            rows = np.concatenate([r for _, r in parts.sources])
            kept = renderable.instance_reasons(matrices) == renderable.KEPT
            matrices, batches, rows = matrices[kept], batches[kept], rows[kept]
            if not len(matrices):
                continue
            ids = np.arange(first_id, first_id + len(matrices), dtype=np.int64)
            first_id += len(matrices)
            bindings = np.full(len(matrices), parts.binding, np.int64)
            colors, materials = styles(parts.mesh, bindings, batches, rows)
            found.append(
                OtherMesh(
                    parts.mesh, matrices, colors, parts.pass_index, parts.name, ids, materials
                )
            )
        return found
