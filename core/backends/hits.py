"""The hit record every backend (core.backends.protocol.Backend: analytic spheres, triangles)
fills."""

from __future__ import annotations

import numpy as np


class Hits:
    """Nearest hits of N rays.

    t (N,): ray parameter in units of the ray's direction, inf for a miss.
    primitive (N,) int64: the index of what was hit in its backend's primitive list (sphere index
    for the analytic backend, triangle index for the mesh backend), -1 for a miss.
    object (N,) int64: the scene object (sphere / mesh object) the primitive belongs to, -1 miss.
    position (N, 3): world-space hit point (undefined where missed: zeros).
    normal (N, 3): world-space unit shading normal facing outward from the surface (zeros where
    missed).

    A backend gives position and normal either as these (N, 3) arrays or only at the hits:
    ``rows`` = (index (K,) ascending indices of the rays that hit, position (K, 3), normal
    (K, 3)). Each form is made from the other on first use (``at_hits``; the renderer reads
    only the hits, and so never fills the misses' zeros).
    """

    def __init__(self, t, primitive, object, position=None, normal=None, *, rows=None):
        if rows is None and (position is None or normal is None):
            raise ValueError("Hits needs position and normal, or rows")
        self.t = t
        self.primitive = primitive
        self.object = object
        self._position = position
        self._normal = normal
        self._rows = rows

    @property
    def position(self) -> np.ndarray:
        if self._position is None:
            self._position = self._full(1)
        return self._position

    @position.setter
    def position(self, value: np.ndarray) -> None:
        self._position, self._normal, self._rows = value, self.normal, None

    @property
    def normal(self) -> np.ndarray:
        if self._normal is None:
            self._normal = self._full(2)
        return self._normal

    @normal.setter
    def normal(self, value: np.ndarray) -> None:
        self._normal, self._position, self._rows = value, self.position, None

    def _full(self, which: int) -> np.ndarray:
        """(N, 3) from the rows form: the hits' rows, zeros for the misses."""
        index, values = self._rows[0], self._rows[which]
        out = np.zeros((len(self.t), 3), dtype=values.dtype)
        out[index] = values
        return out

    def at_hits(self):
        """(index (K,), position (K, 3), normal (K, 3)) of the rays that hit, ascending."""
        if self._rows is None:
            h = np.flatnonzero(self.primitive >= 0)
            self._rows = (h, np.take(self.position, h, axis=0), np.take(self.normal, h, axis=0))
        return self._rows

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
