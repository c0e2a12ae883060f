"""Several backends as one: hybrid scenes of analytic spheres and embreex triangle meshes."""

from __future__ import annotations

import numpy as np

from .hits import Hits
from .protocol import Backend, Capabilities, Surface


class CombinedBackend:
    """Several core.backends.protocol.Backend as one (nearest hit wins, shadows cast between all).

    nearest: the nearest hit over all backends (on equal t the earlier backend wins); occluded:
    blocked by any. Hits.primitive is offset so that backend i's primitives follow those of
    backends 0..i-1 (``offsets``); Hits.object is each backend's own object id. ``surface``
    dispatches every hit to the backend that made it. Shadow-ray lifting (core.render.shading): the
    declared shadow_epsilon is the smallest of the backends'; each hit's Surface.scale is
    rescaled by its backend's epsilon over that, so every surface is lifted as its own backend
    requires.
    """

    def __init__(self, *backends):
        if not backends:
            raise ValueError("CombinedBackend needs at least one backend")
        for i, b in enumerate(backends):
            if not isinstance(b, Backend):
                raise ValueError(
                    f"backend {i} ({type(b).__name__}) is not a core.backends.protocol.Backend"
                )
        self.backends = tuple(backends)
        sizes = [len(b) for b in backends]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        eps = [float(b.capabilities.shadow_epsilon) for b in backends]
        self.epsilons = np.array(eps)
        self.capabilities = Capabilities(shadow_epsilon=float(min(eps)), camera_grid=True)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def nearest(self, origins, directions, t_min=0.0, t_max=np.inf, workers=None) -> Hits:
        """Nearest hit over all backends; each later backend only searches up to the best t."""
        o = np.asarray(origins)
        n = len(o)
        hi = np.broadcast_to(np.asarray(t_max, dtype=np.float64), (n,)).copy()
        best = None
        for i, backend in enumerate(self.backends):
            hits = backend.nearest(origins, directions, t_min, hi, workers=workers)
            best = self._merge(best, hits, i)
            hi = np.minimum(hi, np.asarray(best.t, dtype=np.float64))
        return best

    def nearest_grid(self, grid, t_min=0.0, t_max=np.inf, workers=None) -> Hits:
        """Camera grid: the first backend's grid path if it declares one, the rest as plain
        rays."""
        first = self.backends[0]
        if first.capabilities.camera_grid:
            best = self._merge(None, first.nearest_grid(grid, t_min, t_max, workers=workers), 0)
        else:
            o, d = grid.rays()
            best = self._merge(None, first.nearest(o, d, t_min, t_max, workers=workers), 0)
        if len(self.backends) == 1:
            return best
        o, d = grid.rays()
        hi = np.minimum(np.broadcast_to(np.asarray(t_max, np.float64), (len(o),)), best.t)
        for i, backend in enumerate(self.backends[1:], start=1):
            best = self._merge(best, backend.nearest(o, d, t_min, hi, workers=workers), i)
            hi = np.minimum(hi, np.asarray(best.t, dtype=np.float64))
        return best

    def occluded(self, origins, directions, t_min=0.0, t_max=np.inf, workers=None) -> np.ndarray:
        """(N,) bool: blocked by any backend (later backends only see still-open rays)."""
        o, d = np.asarray(origins), np.asarray(directions)
        n = len(o)
        lo = np.broadcast_to(np.asarray(t_min, dtype=np.float64), (n,))
        hi = np.broadcast_to(np.asarray(t_max, dtype=np.float64), (n,))
        blocked = np.zeros(n, dtype=bool)
        for backend in self.backends:
            open_ = np.flatnonzero(~blocked)
            if open_.size == 0:
                break
            blocked[open_] = backend.occluded(
                o[open_], d[open_], lo[open_], hi[open_], workers=workers
            )
        return blocked

    def surface(self, hits: Hits) -> Surface:
        """core.backends.protocol.Surface of combined hits, each from the backend that made it."""
        n = len(hits.t)
        color = np.zeros((n, 3))
        pass_index = np.zeros(n, dtype=np.int64)
        object_id = np.full(n, -1, dtype=np.int64)
        scale = np.zeros(n)
        material = np.zeros(n, dtype=np.int64)
        owner = np.searchsorted(self.offsets, hits.primitive, side="right") - 1
        for i, backend in enumerate(self.backends):
            rows = np.flatnonzero((hits.primitive >= 0) & (owner == i))
            if rows.size == 0:
                continue
            part = Hits(
                t=hits.t[rows],
                primitive=hits.primitive[rows] - self.offsets[i],
                object=hits.object[rows],
                position=hits.position[rows],
                normal=hits.normal[rows],
            )
            s = backend.surface(part)
            color[rows] = s.color
            pass_index[rows] = s.pass_index
            object_id[rows] = s.object_id
            material[rows] = s.materials()
            own = np.linalg.norm(part.position, axis=1) if s.scale is None else s.scale
            scale[rows] = own * (self.epsilons[i] / self.capabilities.shadow_epsilon)
        return Surface(color, pass_index, object_id, scale, material)

    def _merge(self, best: Hits | None, hits: Hits, i: int) -> Hits:
        """best with the rays where backend i's hits are strictly nearer replaced by them."""
        prim = np.where(hits.primitive >= 0, hits.primitive + self.offsets[i], -1)
        hits = Hits(hits.t, prim, hits.object, hits.position, hits.normal)
        if best is None:
            return hits
        nearer = hits.t < best.t
        for name in ("t", "primitive", "object", "position", "normal"):
            a, b = getattr(best, name), getattr(hits, name)
            mask = nearer if a.ndim == 1 else nearer[:, None]
            setattr(best, name, np.where(mask, b, a).astype(a.dtype, copy=False))
        return best
