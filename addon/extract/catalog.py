"""The entries of an extraction: each datablock's local spheres, fitted once.

Entries are cached per datablock (and override mode), and meshes with identical vertices,
topology and face material indices share one fit through a content hash, so a thousand
duplicates cost one fit.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..core.detect import spherefit
from ..core.detect.instances import LocalSpheres
from . import attribute_values
from .materials import slot_count
from .mesh_source import face_material_indices, mesh_spheres, read_mesh
from .pointcloud_source import pointcloud_spheres
from .records import SphereEntry


def entry_values(entry: SphereEntry, name: str, data: tuple) -> np.ndarray:
    """(K, 4) an attribute per sphere of an entry (attribute_values), read from ``data`` (the
    instance's own datablocks, one per part: entries are shared by meshes of equal geometry):
    a point cloud's per point, a mesh's mean over each sphere's elements, a combined entry's
    parts concatenated."""
    parts = entry.parts or (entry,)
    found = []
    for part, datablock in zip(parts, data, strict=False):
        k = len(part.radii)
        if part.mesh is not None and hasattr(datablock, "polygons"):
            labels = part.labels
            if labels is None:
                labels = np.zeros(len(datablock.vertices), np.int64)
            found.append(attribute_values.mesh_part_values(datablock, name, labels, k))
        elif hasattr(datablock, "points"):
            found.append(attribute_values.point_values(datablock, name))
        else:
            found.append(np.zeros((k, 4)))
    return np.concatenate(found) if found else np.zeros((len(entry.radii), 4))


class EntryCatalog:
    """Entry ids (into ``entries``) of datablocks, or why a datablock has no spheres (str).
    tolerance: the sphere detection's, relative to the radius."""

    def __init__(self, tolerance: float):
        self.tolerance = tolerance
        self.entries: list[SphereEntry] = []
        self.cache: dict[tuple, int | str] = {}

    def _add(self, entry: SphereEntry | str) -> int | str:
        if isinstance(entry, str):
            return entry
        self.entries.append(entry)
        return len(self.entries) - 1

    def mesh_entry(self, mesh, mode: str) -> int | str:
        """Entry id for a mesh datablock (cached per datablock and mode) or why it is none."""
        key = ("MESH", mesh.as_pointer(), mode)
        found = self.cache.get(key)
        if found is None:
            arrays = read_mesh(mesh)
            faces = face_material_indices(mesh)
            slots = hashlib.blake2b(faces.tobytes(), digest_size=8).hexdigest()
            content = ("CONTENT", spherefit.content_key(arrays), mode, slots)
            found = self.cache.get(content)
            if found is None:
                found = self._add(mesh_spheres(arrays, mode, self.tolerance, mesh, faces))
                self.cache[content] = found
            self.cache[key] = found
        return found

    def pointcloud_entry(self, pointcloud) -> int | str:
        """Entry id for a point cloud datablock (cached); its points that cannot be rendered are
        left out when placed."""
        key = ("POINTCLOUD", pointcloud.as_pointer())
        found = self.cache.get(key)
        if found is None:
            found = self.cache[key] = self._add(pointcloud_spheres(pointcloud))
        return found

    def combined_entry(self, key: tuple, entry_ids: list[int]) -> int:
        """One entry concatenating several (a geometry with a mesh and a point cloud); each
        part's slots follow the slots of the parts before it."""
        found = self.cache.get(key)
        if found is None:
            parts = [self.entries[i] for i in entry_ids]
            offsets = np.cumsum([0] + [slot_count(p.data) for p in parts[:-1]])
            found = self._add(
                SphereEntry(
                    np.concatenate([p.centers for p in parts]),
                    np.concatenate([p.radii for p in parts]),
                    tessellations=np.concatenate([p.tessellation_rows() for p in parts]),
                    slots=np.concatenate(
                        [p.slot_rows() + o for p, o in zip(parts, offsets, strict=True)]
                    ),
                    parts=tuple(parts),
                )
            )
            self.cache[key] = found
        return found

    def local_spheres(self) -> LocalSpheres:
        """Every entry's spheres, concatenated in entry order (colours: resolved later)."""
        entries = self.entries
        return LocalSpheres.concatenate(
            [e.centers for e in entries], [e.radii for e in entries], [None for e in entries]
        )

    def local_tessellations(self) -> np.ndarray:
        """(M, 2) int64 (segments, rings) per local sphere, rows as in ``local_spheres``."""
        rows = [e.tessellation_rows() for e in self.entries]
        return np.concatenate(rows) if rows else np.zeros((0, 2), np.int64)

    def local_slots(self) -> np.ndarray:
        """(M,) int64 material slot per local sphere, rows as in ``local_spheres``."""
        rows = [e.slot_rows() for e in self.entries]
        return np.concatenate(rows) if rows else np.zeros(0, np.int64)

    def local_starts(self) -> np.ndarray:
        """(E,) int64 the first local-sphere row of each entry."""
        counts = [len(e.radii) for e in self.entries]
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
