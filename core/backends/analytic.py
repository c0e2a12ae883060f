"""The analytic backend: exact spheres and ellipsoids behind the renderer's
core.backends.protocol.Backend.

Primitive numbering (Hits.primitive): spheres 0..M-1, then ellipsoids M..M+K-1. Hits.object is the
primitive's ``object_id`` (the instance / sphere id of core.scene). Hit points are reprojected onto
the surface (p = c + r·normalize(p - c); ellipsoids likewise in their unit-sphere frame) and
normals are the exact outward unit normals. Besides the protocol it declares every optional
capability: camera grids, surfaces by primitive, restricted views (per-tile culling), culled
shadow occluders (core.backends.shadow_culling) and per-frame cube maps.
"""

from __future__ import annotations

import copy
import threading

import numpy as np

from ..kernels import loader as kernel_loader
from ..kernels.camera_grid import trace_grid_compiled
from ..kernels.grid_hit_rows import grid_hit_rows_compiled
from ..scene import Ellipsoids, Scene, Spheres
from ..trace.cubemap import CubeMap
from ..trace.grid import Grid
from ..trace.intersect import (
    from_cone,
    from_grid,
    from_point,
    intersect_spheres,
    occluded_spheres,
    trace_grid,
)
from ..trace.raygrid import RayGrid
from ..trace.rays import shared_row
from ..trace.threads import run_chunks
from . import ellipsoids as ell
from .hits import Hits
from .protocol import Capabilities, Surface, default_surface
from .shadow_culling import SphereOccluders, sphere_occluders

POINT_MAP_SPHERES = 64  # from this many spheres, rays from one point use a kept cube map
CAMERA_MAP_SPHERES = (
    20_000  # ... and pinhole camera grids too (fewer: core.trace.intersect.trace_grid)
)
MAP_CELLS = (16384, 1 << 16)  # a kept map's cells: 16 per sphere, within these bounds (measured)


class AnalyticBackend:
    """Spheres (core.scene.Spheres) and ellipsoids (core.scene.Ellipsoids), traced exactly.

    With at least POINT_MAP_SPHERES spheres, rays that share an origin (pinhole camera rays,
    shadow rays traced from a point light), or start within a light's ball (``occluded``'s
    ``near``: shadow rays traced from the samples of a light with a size), go through one
    core.trace.cubemap.CubeMap per origin (and reach), built on first use and kept by the backend
    (and its restricted views) for all later calls, such as the other tiles of a frame;
    restricted views then trace all spheres: their restriction is a culling hint that changes
    no hit. Camera grids go through the compiled kernel where it is loaded (core.kernels), which
    traces a restricted view's spheres only (no map to share). Otherwise camera rays of fewer
    spheres take the tiled pixel-grid path (core.trace.intersect.trace_grid), faster there
    (measured, full 1920x1080 frame of the render benchmark, 2 threads: 1000 spheres 0.06 s
    against 0.19 s; 1 M spheres 4.4 s against 1.7 s).
    """

    capabilities = Capabilities(
        shadow_epsilon=2.0**-40,  # relative shadow-ray lift for float64 hits (core.render.shading)
        camera_grid=True,
        surface_by_primitive=True,
        restrictable=True,
        culls_occluders=True,
        prepares_frame=True,
        sphere_grid=True,
    )
    cone_queries = True  # shadow rays towards a sun with an angle carry a ``cone`` hint
    near_queries = True  # camera rays from a lens carry a ``near`` hint

    def __init__(self, spheres: Spheres, ellipsoids: Ellipsoids | None = None):
        self.spheres = spheres
        self.ellipsoids = Ellipsoids.empty() if ellipsoids is None else ellipsoids
        self.m = len(spheres)
        self.k = len(self.ellipsoids)
        e = self.ellipsoids
        self.colors = _joined(spheres.colors, e.colors).reshape(-1, 3)
        self.pass_index = _joined(spheres.pass_index, e.pass_index, np.int64)
        self.object_id = _joined(spheres.object_id, e.object_id, np.int64)
        self.material = _joined(spheres.material, e.material, np.int64)
        m = e.matrices
        self.maps = ell.inverse_maps(m)
        self._object_or_none = np.append(self.object_id, -1)
        self.scale = _joined(
            np.linalg.norm(spheres.centers, axis=1) + spheres.radii,
            np.linalg.norm(m[:, :3, 3], axis=1) + np.linalg.norm(m[:, :3, :3], axis=(1, 2)),
        )
        self.active = None  # sphere indices this view traces (None: all); see ``restricted``
        self._maps = {}  # origin (3 floats) -> CubeMap, shared with restricted views
        self._maps_lock = threading.Lock()
        self._grid = []  # the kept Grid of all spheres, once built (see ``kept_grid``)
        self._grid_lock = threading.Lock()

    @property
    def point_maps(self) -> bool:
        """Whether rays from one point take kept cube maps (see the class docstring)."""
        return self.m >= POINT_MAP_SPHERES

    def point_map(self, origin, reach: float = 0.0) -> CubeMap:
        """The kept cube map of all spheres around ``origin`` (3,), for rays from it (reach 0)
        or from within ``reach`` of it (core.trace.cubemap.CubeMap), built on first use (maps of
        different points may be built by different threads at once)."""
        key = (*(float(x) for x in origin), float(reach))
        with self._maps_lock:
            entry = self._maps.setdefault(key, [threading.Lock(), None])
        with entry[0]:
            if entry[1] is None:
                c, r = self.spheres.centers, self.spheres.radii
                cells = int(np.clip(16 * self.m, *MAP_CELLS))
                cube = CubeMap.around(key[:3], c, r, cells, reach)
                cube.prepare(np.float64)  # this backend queries in float64
                entry[1] = cube
        return entry[1]

    def kept_grid(self) -> Grid:
        """The uniform grid of all spheres (core.trace.grid.Grid), built on first use and kept
        for every later query of arbitrary rays (world light and AO rays of every tile)."""
        with self._grid_lock:
            if not self._grid:
                self._grid.append(Grid.build(self.spheres.centers, self.spheres.radii))
            return self._grid[0]

    def sphere_grid(self):
        """(kept grid, centers (M, 3), radii (M,)) of all spheres, or None where the backend
        traces ellipsoids too, or no spheres."""
        if self.k or not self.m:
            return None
        return self.kept_grid(), self.spheres.centers, self.spheres.radii

    def prepare_frame(self, eye, pinhole: bool, lights, workers=None) -> None:
        """Build, at once on ``workers`` threads, the cube maps a frame will ask for: the
        camera's at ``eye`` (pinhole cameras, large scenes) and one per (position, reach) in
        ``lights`` (the lights whose shadow rays are traced from the light: reach 0 for a point
        or spot light without size, else the distance its samples may lie from its position).
        The map of a light without size also marks at once the spheres nothing shades from it
        (CubeMap.unshadowed, which the shadow culling asks for without ellipsoids): its
        temporaries then come and go before the tiles', not on top of them."""
        maps = []
        if self.point_maps:
            free = not self.k  # core.backends.shadow_culling asks only then
            maps = [(np.asarray(p, np.float64), float(q), free and q == 0) for p, q in lights]
        # (the compiled camera kernel needs no map; should it decline, nearest_grid builds one)
        if pinhole and self.m >= CAMERA_MAP_SPHERES and kernel_loader.kernels() is None:
            maps.append((np.asarray(eye, np.float64), 0.0, False))
        run_chunks(lambda job: self._prepared_map(*job), maps, workers)

    def _prepared_map(self, origin, reach: float, unshadowed: bool) -> None:
        """Build the kept map around ``origin`` (``point_map``) and, where asked, its
        unshadowed spheres."""
        cube = self.point_map(origin, reach)
        if unshadowed:
            cube.unshadowed()

    def _shared_origin(self, origins):
        """The one finite origin of all rays (N, 3) when point maps are on, else None."""
        if not self.point_maps or len(origins) == 0:
            return None
        if origins.strides[0] == 0:  # a broadcast of one point
            eye = origins[0].copy()
        else:
            eye = shared_row(origins, np.ones(len(origins), dtype=bool))
        return eye if eye is not None and np.isfinite(eye).all() else None

    def restricted(self, spheres: np.ndarray) -> AnalyticBackend:
        """The same backend tracing only the given spheres (sorted indices; ellipsoids all):
        the renderer's per-tile culling. Primitive ids stay global, so hits are unchanged for
        rays that can only meet those spheres."""
        view = copy.copy(self)
        view.active = np.asarray(spheres, dtype=np.int64)
        return view

    def _spheres(self):
        """(centers, radii, global ids or None) of the active spheres."""
        if self.active is None:
            return self.spheres.centers, self.spheres.radii, None
        a = self.active
        return np.take(self.spheres.centers, a, axis=0), np.take(self.spheres.radii, a), a

    @classmethod
    def from_scene(cls, scene: Scene) -> AnalyticBackend:
        return cls(scene.spheres, scene.ellipsoids)

    def __len__(self) -> int:
        return self.m + self.k

    # -- the Backend protocol ---------------------------------------------------------------

    def nearest(self, origins, directions, t_min, t_max, workers=None, near=None) -> Hits:
        """Nearest hits of rays (N, 3) with t in (t_min, t_max) ((N,) or scalars). Hint, which
        never changes an answer: near (point (3,), reach): every ray starts within reach of
        point (camera rays from a lens): with point maps on, they go through its kept cube
        map."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        t, prim = self.nearest_primitives(o, d, t_min, t_max, workers, near)
        h = np.flatnonzero(prim >= 0)
        return self._hits(h, o[h], d[h], t, prim)

    def nearest_primitives(self, origins, directions, t_min, t_max, workers=None, near=None):
        """``nearest``'s (t (N,) float64, primitive (N,) int64: -1 where nothing is hit) alone,
        without the hit record (for callers that make the record themselves)."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        n = len(o)
        t = np.full(n, np.inf)
        prim = np.full(n, -1, dtype=np.int64)
        centers, radii, ids = self._spheres()
        eye = None if near is not None else self._shared_origin(o)
        if near is not None and self.point_maps and n:
            t, prim = from_point(
                self.point_map(*near), o, d, t_min, t_max, occlusion=False, workers=workers
            )
            t = t.astype(np.float64)
        elif eye is not None:
            t, prim = from_point(
                self.point_map(eye), o, d, t_min, t_max, occlusion=False, workers=workers, same=True
            )
            t = t.astype(np.float64)
        elif ids is None and self.point_maps and n:  # all spheres: the kept grid serves
            t, prim = from_grid(
                self.kept_grid(), o, d, centers, radii, t_min, t_max, occlusion=False,
                workers=workers,
            )  # fmt: skip
            t = t.astype(np.float64)
        elif len(centers):
            t, prim = intersect_spheres(o, d, centers, radii, t_min, t_max, workers=workers)
            t = t.astype(np.float64)
            prim = _globalize(prim, ids)
        self._merge_ellipsoids(o, d, t, prim, t_min, t_max, workers)
        return t, prim

    def nearest_grid(self, grid: RayGrid, t_min, t_max, workers=None) -> Hits:
        """Nearest hits of a camera grid, flattened row-major (grid row 0 first). The compiled
        kernel (core.kernels.camera_grid) traces the spheres where it is loaded and applies,
        giving brute force's exact answers; else the numpy paths below. Without ellipsoids the
        hits' positions and normals come from the compiled core.kernels.grid_hit_rows where it
        is loaded, bit for bit those of ``_hits``."""
        n = grid.width * grid.height
        t = np.full(n, np.inf)
        prim = np.full(n, -1, dtype=np.int64)
        centers, radii, ids = self._spheres()
        traced = self.compiled_grid(grid, t_min, t_max, workers)
        if traced is not None:
            t, prim = traced
        elif self.m >= CAMERA_MAP_SPHERES and grid.pinhole and np.min(t_min) >= 0:
            o, d = grid.rays()
            eye = np.asarray(grid.origin, np.float64)
            tt, prim = from_point(  # grid.rays() of a pinhole grid all start at its origin
                self.point_map(eye), o, d, t_min, t_max, occlusion=False, workers=workers, same=True
            )
            t = tt.astype(np.float64)
            self._merge_ellipsoids(o, d, t, prim, t_min, t_max, workers)
            h = np.flatnonzero(prim >= 0)
            return self._hits(h, o[h], d[h], t, prim)
        elif len(centers):
            tg, ig = trace_grid(grid, centers, radii, t_min, t_max, workers=workers)
            t = np.asarray(tg, dtype=np.float64).reshape(-1)
            prim = _globalize(np.asarray(ig, dtype=np.int64).reshape(-1), ids)
        if self.k:
            o, d = grid.rays()
            self._merge_ellipsoids(o, d, t, prim, t_min, t_max, workers)
            h = np.flatnonzero(prim >= 0)
            return self._hits(h, o[h], d[h], t, prim)
        h = np.flatnonzero(prim >= 0)
        rows = grid_hit_rows_compiled(
            grid, h, t, prim, self.spheres.centers, self.spheres.radii, workers=workers
        )
        if rows is not None:  # the compiled hit record: _hits' arithmetic, bit for bit
            obj = np.take(self._object_or_none, prim)
            return Hits(t=t, primitive=prim, object=obj, rows=(h, *rows))
        o, d = grid_rays(grid, h)
        return self._hits(h, o, d, t, prim)

    def compiled_grid(self, grid: RayGrid, t_min, t_max, workers=None):
        """(t (N,) float64, primitive (N,) int64) of a camera grid's nearest sphere hits,
        flattened row-major (ellipsoids not traced), from the compiled kernel
        (core.kernels.camera_grid), or None where it is not loaded or does not apply: the
        sphere hits ``nearest_grid`` finds."""
        centers, radii, ids = self._spheres()
        if len(centers) == 0:
            return None
        traced = trace_grid_compiled(grid, centers, radii, t_min, t_max, workers=workers)
        if traced is None:
            return None
        tg, ig = traced
        return tg.reshape(-1), _globalize(ig.reshape(-1), ids)

    def occluded(
        self, origins, directions, t_min, t_max, workers=None, near=None, cone=None
    ) -> np.ndarray:
        """(N,) bool: something lies on the ray with t in (t_min, t_max). Hints, which never
        change an answer (rays that do not fit them take the usual paths):
        near: (point (3,), reach): every ray starts within reach of point (shadow rays traced
        from the samples of a light with a size): with point maps on, they go through its kept
        cube map;
        cone: (axis (3,), half_angle): every direction lies within half_angle of axis (shadow
        rays towards a sun with an angle): a parallel bundle with drift (core.trace.intersect)."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        blocked = np.zeros(len(o), dtype=bool)
        centers, radii, ids = self._spheres()
        eye = None if near is not None else self._shared_origin(o)
        if near is not None and self.point_maps and len(o):
            cube = self.point_map(*near)
            blocked = from_point(cube, o, d, t_min, t_max, occlusion=True, workers=workers)
        elif eye is not None:
            blocked = from_point(
                self.point_map(eye), o, d, t_min, t_max, occlusion=True, workers=workers, same=True
            )
        elif cone is not None and len(centers):
            blocked = from_cone(
                o, d, centers, radii, t_min, t_max, *cone, occlusion=True, workers=workers
            )
        elif ids is None and self.point_maps and len(o):  # all spheres: the kept grid serves
            blocked = from_grid(
                self.kept_grid(), o, d, centers, radii, t_min, t_max, occlusion=True,
                workers=workers,
            )  # fmt: skip
        elif len(centers):
            blocked = occluded_spheres(o, d, centers, radii, t_min, t_max, workers=workers)
        if self.k and not blocked.all():
            free = np.flatnonzero(~blocked)
            lo = np.broadcast_to(np.asarray(t_min, np.float64), (len(o),))[free]
            hi = np.broadcast_to(np.asarray(t_max, np.float64), (len(o),))[free]
            _, j = ell.intersect_ellipsoids(
                o[free], d[free], self.ellipsoids.matrices, lo, hi, maps=self.maps
            )
            blocked[free] = j >= 0
        return blocked

    def occluders(self, points, light=None, distance=None) -> SphereOccluders:
        """What can block rays from points (N, 3) towards ``light``, or, light None, rays
        shorter than ``distance`` from them (core.backends.shadow_culling)."""
        return sphere_occluders(self, points, light, distance)

    def surface(self, hits: Hits) -> Surface:
        """Base colour, pass index and object id of each hit (misses: 0, 0, -1)."""
        if len(self) == 0:
            return default_surface(hits)
        h = np.flatnonzero(hits.primitive >= 0)
        n = len(hits.primitive)
        out = Surface(
            np.zeros((n, 3)),
            np.zeros(n, np.int64),
            np.full(n, -1, np.int64),
            np.zeros(n),
            np.zeros(n, np.int64),
        )
        at = self.surface_at(hits.primitive[h])
        for name in ("color", "pass_index", "object_id", "scale", "material"):
            getattr(out, name)[h] = getattr(at, name)
        return out

    def surface_at(self, primitive: np.ndarray) -> Surface:
        """The Surface of hits on the given primitives (K,) (ids >= 0, no misses): what
        ``surface`` gives for them, without the rows of the misses (the renderer's path)."""
        return Surface(
            color=np.take(self.colors, primitive, axis=0),
            pass_index=np.take(self.pass_index, primitive),
            object_id=np.take(self.object_id, primitive),
            scale=np.take(self.scale, primitive),
            material=np.take(self.material, primitive),
        )

    # -- helpers ------------------------------------------------------------------------------

    def _merge_ellipsoids(self, o, d, t, prim, t_min, t_max, workers):
        """Fold ellipsoid hits into (t, prim) in place; spheres win exact ties."""
        if not self.k:
            return
        n = len(o)
        lo = np.broadcast_to(np.asarray(t_min, np.float64), (n,))
        hi = np.minimum(np.broadcast_to(np.asarray(t_max, np.float64), (n,)), t)  # prune
        te, je = ell.intersect_ellipsoids(
            o, d, self.ellipsoids.matrices, lo, hi, workers, maps=self.maps
        )
        better = je >= 0
        t[better] = te[better]
        prim[better] = je[better] + self.m

    def _hits(self, h, o, d, t, prim) -> Hits:
        """The Hits record of N rays given their nearest (t, prim) and the rays o, d (K, 3) of the
        K hits h (ascending indices into N); position and normal are given at the hits only."""
        position = np.empty((len(h), 3))
        normal = np.empty((len(h), 3))
        ph = np.take(prim, h)
        sph = ph < self.m
        every = bool(sph.all())
        if every:
            s, os_, ds, ps = h, o, d, ph
        else:
            s, os_, ds, ps = h[sph], o[sph], d[sph], ph[sph]
        if len(s):
            # column by column (numpy's (K, 1) x (K, 3) broadcasts are its slow case)
            c = np.take(self.spheres.centers, ps, axis=0)
            ts, rs = np.take(t, s), np.take(self.spheres.radii, ps)
            v = [(os_[:, k] - c[:, k]) + ts * ds[:, k] for k in range(3)]
            length = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            length[length == 0] = 1.0
            if every:  # straight into the record
                nrm, pos = normal, position
            else:
                nrm, pos = np.empty((len(s), 3)), np.empty((len(s), 3))
            for k in range(3):
                nrm[:, k] = v[k] / length
                pos[:, k] = nrm[:, k] * rs + c[:, k]
            if not every:
                normal[sph] = nrm
                position[sph] = pos
        if not every:
            e = ~sph
            pe, ne = ell.surface(
                o[e], d[e], t[h[e]], ph[e] - self.m, self.ellipsoids.matrices, self.maps
            )
            position[e] = pe
            normal[e] = ne
        obj = np.take(self._object_or_none, prim)  # a miss (-1) takes the appended -1
        return Hits(t=t, primitive=prim, object=obj, rows=(h, position, normal))


def _joined(spheres: np.ndarray, ellipsoids: np.ndarray, dtype=None) -> np.ndarray:
    """The spheres' rows, then the ellipsoids' (as ``dtype``): the spheres' array itself, not a
    copy, where there are no ellipsoids and it has that dtype."""
    if len(ellipsoids) == 0:
        return spheres if dtype is None else spheres.astype(dtype, copy=False)
    joined = np.concatenate([spheres, ellipsoids])
    return joined if dtype is None else joined.astype(dtype, copy=False)


def _globalize(prim: np.ndarray, ids) -> np.ndarray:
    """Local sphere indices of a restricted view → global ones (-1 stays -1: it takes the
    appended -1, one gather instead of a select)."""
    if ids is None:
        return prim
    return np.take(np.append(ids, -1), prim)


def grid_rays(grid: RayGrid, index: np.ndarray):
    """(origins (K, 3), directions (K, 3)) of the grid rays with the given flat indices (K,)."""
    y, x = np.divmod(np.asarray(index, np.int64), grid.width)
    y, x = y.astype(np.float64), x.astype(np.float64)
    d = _grid_field(grid.direction, grid.direction_dx, grid.direction_dy, x, y)
    if not (np.any(grid.origin_dx) or np.any(grid.origin_dy)):  # pinhole: one origin
        return np.broadcast_to(grid.origin, (len(index), 3)), d
    return _grid_field(grid.origin, grid.origin_dx, grid.origin_dy, x, y), d


def _grid_field(base, dx, dy, x, y) -> np.ndarray:
    """(base + y·dy) + x·dx (K, 3) at pixels x, y (K,)."""
    field = np.empty((len(x), 3))
    for k in range(3):  # column by column (numpy's (K, 1) x (3,) broadcasts are its slow case)
        field[:, k] = (base[k] + y * dy[k]) + x * dx[k]
    return field
