"""Accumulates object instances while the depsgraph is read, as lists and bulk arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np

from .. import colors
from ..core.detect import renderable
from .catalog import EntryCatalog
from .records import InstanceTable, OtherMesh, ResolvedInstance

# Blender 5 converts a Matrix to numpy fastest; 4.x is ~5x faster extending a flat list with
# its rows.
FAST_MATRIX_ARRAY = bpy.app.version >= (5, 0, 0)


@dataclass
class OtherMeshParts:
    """The instances of one non-analytic (mesh, object) so far: matrices, one (4, 4) or (n, 4, 4)
    array per add."""

    mesh: object
    color: tuple
    pass_index: int
    name: str
    matrices: list = field(default_factory=list)


class InstanceCollector:
    """Analytic instances (matrix + entry + colour + pass index + name), non-analytic mesh
    instances, object names and skipped objects with their reasons."""

    def __init__(self, tolerance: float):
        self.catalog = EntryCatalog(tolerance)
        self.names: list[str] = []
        self.name_index: dict[str, int] = {}
        self.skipped: dict[str, str] = {}
        self.flat = not FAST_MATRIX_ARRAY
        self.matrices: list = []
        self.flat_rows: list[float] = []
        self.entry_ids: list[int] = []
        self.colors: list = []
        self.pass_indices: list[int] = []
        self.name_ids: list[int] = []
        self.batches: list[tuple] = []
        self.bulk_instances = 0
        self.style_cache: dict[tuple, tuple] = {}
        self.others: dict[tuple, OtherMeshParts] = {}  # (mesh, original) pointers -> parts
        # Geometry sets read in bulk stay referenced until the extraction ends, so the pointers
        # the caches are keyed on cannot be reused by a later geometry set.
        self.keep_alive: list = []

    def name_id(self, name: str) -> int:
        i = self.name_index.get(name)
        if i is None:
            i = self.name_index[name] = len(self.names)
            self.names.append(name)
        return i

    def object_style(self, obj, data) -> tuple[tuple, int]:
        """(colour, pass index) of an object, cached per (object, data)."""
        key = (obj.as_pointer() if obj is not None else 0, data.as_pointer())
        style = self.style_cache.get(key)
        if style is None:
            style = (colors.object_color(obj, data), int(obj.pass_index) if obj else 0)
            self.style_cache[key] = style
        return style

    def skip(self, name: str, reason: str) -> None:
        self.skipped.setdefault(name, reason)

    def _other_parts(self, mesh, original, name: str) -> OtherMeshParts:
        key = (mesh.as_pointer(), original.as_pointer())
        parts = self.others.get(key)
        if parts is None:
            color, pass_index = self.object_style(original, mesh)
            parts = self.others[key] = OtherMeshParts(mesh, color, pass_index, name)
        return parts

    def add_other(self, mesh, original, matrix, name: str) -> None:
        """One instance of a mesh object that is not analytic (its triangles are traced in hybrid
        renders); matrix (4, 4) copied now."""
        self._other_parts(mesh, original, name).matrices.append(np.array(matrix, dtype=np.float64))

    def add_others(self, mesh, original, matrices, name: str) -> None:
        """Many instances of a mesh that is not analytic at once: matrices (n, 4, 4)."""
        parts = self._other_parts(mesh, original, name)
        parts.matrices.append(np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4))

    def add(self, matrix, entry: int, color, pass_index: int, name: str) -> None:
        """One instance: matrix (4, 4) (array or mathutils Matrix, copied now)."""
        self.add_resolved(matrix, ResolvedInstance(entry, color, pass_index, self.name_id(name)))

    def add_resolved(self, matrix, resolved: ResolvedInstance) -> None:
        """One instance of a resolved entry; matrix (4, 4) copied now."""
        if self.flat:
            extend = self.flat_rows.extend
            extend(matrix[0])
            extend(matrix[1])
            extend(matrix[2])
        else:
            self.matrices.append(np.array(matrix, dtype=np.float64))
        entry, color, pass_index, name_id = resolved  # unpacked: once per instance
        self.entry_ids.append(entry)
        self.colors.append(color)
        self.pass_indices.append(pass_index)
        self.name_ids.append(name_id)

    def add_batch(self, matrices, entries, color, pass_index: int, name: str) -> None:
        """Many instances at once: matrices (n, 4, 4), entries (n,) int."""
        self.batches.append((matrices, entries, color, pass_index, self.name_id(name)))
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
        mats = [loop]
        ent = [np.array(self.entry_ids, dtype=np.int64)]
        col = [np.array(self.colors, dtype=np.float64).reshape(-1, 3)]
        pas = [np.array(self.pass_indices, dtype=np.int64)]
        nam = [np.array(self.name_ids, dtype=np.int64)]
        for matrices, entries, color, pass_index, name in self.batches:
            n = len(entries)
            mats.append(matrices)
            ent.append(entries.astype(np.int64))
            col.append(np.broadcast_to(np.asarray(color, np.float64), (n, 3)))
            pas.append(np.full(n, pass_index, np.int64))
            nam.append(np.full(n, name, np.int64))
        # One bulk batch and no loop instances: its matrices as they are, not copied.
        mats = mats[1] if len(mats) == 2 and len(mats[0]) == 0 else np.concatenate(mats)
        return InstanceTable(
            mats, np.concatenate(ent), np.concatenate(col), np.concatenate(pas), np.concatenate(nam)
        )

    def other_meshes(self, first_id: int) -> list[OtherMesh]:
        """One OtherMesh per (mesh, object), object ids numbered on from ``first_id``; instances
        whose matrix cannot be rendered (core.detect.renderable: non-finite, zero scale) are left
        out, and a (mesh, object) with none left too."""
        found = []
        for parts in self.others.values():
            # Single instances are (4, 4), bulk ones (n, 4, 4).
            matrices = np.concatenate([m.reshape(-1, 4, 4) for m in parts.matrices])
            matrices = matrices[renderable.instance_reasons(matrices) == renderable.KEPT]
            if not len(matrices):
                continue
            ids = np.arange(first_id, first_id + len(matrices), dtype=np.int64)
            first_id += len(matrices)
            found.append(
                OtherMesh(parts.mesh, matrices, parts.color, parts.pass_index, parts.name, ids)
            )
        return found
