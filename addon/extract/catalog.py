"""The entries of an extraction: each datablock's local spheres, fitted once.

Entries are cached per datablock (and override mode), and meshes with identical vertices and
topology share one fit through a content hash, so a thousand duplicates cost one fit.
"""

from __future__ import annotations

import numpy as np

from ..core.detect import spherefit
from ..core.detect.instances import LocalSpheres
from .mesh_source import mesh_spheres, read_mesh
from .pointcloud_source import pointcloud_spheres
from .records import SphereEntry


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
            content = ("CONTENT", spherefit.content_key(arrays), mode)
            found = self.cache.get(content)
            if found is None:
                found = self._add(mesh_spheres(arrays, mode, self.tolerance, mesh))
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
        """One entry concatenating several (a geometry with a mesh and a point cloud)."""
        found = self.cache.get(key)
        if found is None:
            parts = [self.entries[i] for i in entry_ids]
            colors = None
            if any(p.colors is not None for p in parts):
                colors = np.concatenate(
                    [
                        p.colors if p.colors is not None else np.full((len(p.radii), 3), np.nan)
                        for p in parts
                    ]
                )
            found = self._add(
                SphereEntry(
                    np.concatenate([p.centers for p in parts]),
                    np.concatenate([p.radii for p in parts]),
                    colors,
                    tessellations=np.concatenate([p.tessellation_rows() for p in parts]),
                )
            )
            self.cache[key] = found
        return found

    def local_spheres(self) -> LocalSpheres:
        """Every entry's spheres, concatenated in entry order."""
        entries = self.entries
        return LocalSpheres.concatenate(
            [e.centers for e in entries], [e.radii for e in entries], [e.colors for e in entries]
        )

    def local_tessellations(self) -> np.ndarray:
        """(M, 2) int64 (segments, rings) per local sphere, rows as in ``local_spheres``."""
        rows = [e.tessellation_rows() for e in self.entries]
        return np.concatenate(rows) if rows else np.zeros((0, 2), np.int64)
