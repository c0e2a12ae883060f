"""The hit record both backends (analytic spheres, embreex triangles) fill."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Hits:
    """Nearest hits of N rays.

    t (N,): ray parameter in units of the ray's direction, inf for a miss.
    primitive (N,) int64: the index of what was hit in its backend's primitive list (sphere index
    for the analytic backend, triangle index for the mesh backend), -1 for a miss.
    object (N,) int64: the scene object (sphere / mesh object) the primitive belongs to, -1 miss.
    position (N, 3): world-space hit point (undefined where missed: zeros).
    normal (N, 3): world-space unit shading normal facing outward from the surface (zeros where
    missed).
    """

    t: np.ndarray
    primitive: np.ndarray
    object: np.ndarray
    position: np.ndarray
    normal: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(N,) bool: rays that hit something."""
        return self.primitive >= 0

    @classmethod
    def empty(cls, n: int, dtype=np.float64) -> Hits:
        """N misses."""
        return cls(
            t=np.full(n, np.inf, dtype=dtype),
            primitive=np.full(n, -1, dtype=np.int64),
            object=np.full(n, -1, dtype=np.int64),
            position=np.zeros((n, 3), dtype=dtype),
            normal=np.zeros((n, 3), dtype=dtype),
        )
