"""Rays from one point: spheres binned on a cube map around it, tested nearest first.

For rays that all start at one point e (camera rays given as arbitrary directions, shadow rays
traced from a point light), each sphere is listed in the cells of its footprint on the faces of
a cube around e: the exact tangent rectangle of its silhouette (core.trace.cubefaces).

Rays from anywhere within a ball of radius ``reach`` around e (shadow rays traced from the
samples of a light with a size) use the same map built for the spheres grown by reach: a ray
from o that meets sphere (c, r) has a parallel from e that meets (c, r + reach), no nearer than
|c - e| - r - reach; each pair then forms o - c from its own ray's origin.

Each cell lists its spheres by ``key`` = |c - e| - r (- reach), a lower bound of any hit's
distance. Rays test their cell's list one candidate per round, nearest key first, with the exact
per-pair arithmetic of core.trace.roots (so results equal brute force bit for bit), and stop as soon
as their best hit (or their interval's end) lies before the next key: nothing later can be
nearer, nor tie. So a ray usually tests one or two spheres, however deep its cell's list. Rays
keep their order (no sort of the rays) and are processed in cache-sized steps; each round
gathers from small tables only. Where the compiled kernels are loaded, float64 queries run ray
by ray in numba instead (core.kernels.cubemap_query), with the same tables and answers.
"""

from __future__ import annotations

import numpy as np

from ..kernels.cubemap_build import build_compiled, key_order_compiled
from ..kernels.cubemap_query import farthest_compiled, kernel_tables, trace_compiled
from ..kernels.cubemap_tables import query_tables_compiled, unshadowed_compiled
from .binning import box_cells, cell_lists, cell_range, key_order
from .cubefaces import (
    covered_share,
    cube_frame,
    face_footprints,
    footprint_grids,
    grid_cells,
    ring_heads,
    ring_slots,
    rotated,
    sphere_grids,
)
from .footprint import PAD
from .nearest import NO_HIT
from .rays import shared_origin
from .roots import near_root_outside, nearest_root_xyz, norm3, sphere_c_term
from .threads import ray_chunks, run_chunks

RAYS_PER_CELL = 64  # target rays per cell when the grid is sized for a ray set (measured best)
MAX_CELLS = 1 << 22  # cells over all faces, at most
# Rays per step of a query: larger steps spend less (GIL-holding) Python time per ray, smaller
# ones keep their temporaries in cache; measured best for 2 M rays on 1 and 2 threads.
STEP_RAYS = 1 << 17


class CubeMap:
    """Spheres binned around one point (see the module docstring); traces rays from that point.

    ``start`` (cells + 1,) is CSR into ``items`` (K,) sphere indices and ``key`` (K,) |g| - r,
    each cell's list ascending in (key, index). ``nearest`` / ``occluded`` follow the strategy
    protocol of core.trace.intersect. Memory: O(K + M + cells), about 48 bytes per item and 80 per
    sphere once a dtype's tables are built (~165 MB for 1 M spheres seen from outside), plus
    O(STEP_RAYS) per worker while a query runs.
    """

    def __init__(self, eye, centers, radii, grids, rotation=None, reach=0.0, offsets=None):
        """eye (3,), centers (M, 3), radii (M,) (validated); grids: FaceGrids that hold every
        direction that can meet a sphere grown by ``reach`` (``sphere_grids``), in the cube
        frame d' = d @ rotation (None: the world axes): rays off the grids meet nothing.
        offsets: (g, g_cube, kept, keyed), the centres minus eye (M, 3) float64, the same in
        the cube's frame (``turned_offsets``), and for the compiled build what it may reuse of
        the grids' footprints (``footprint_grids``' kept) and the spheres' keys and key order
        (core.kernels.cubemap_build.key_order_compiled), or None, where the caller has them;
        else computed here.

        reach > 0: the rays start anywhere within ``reach`` of eye (shadow rays traced from the
        points of a light with a size). A ray from o, |o - eye| <= reach, that meets sphere
        (c, r) has a parallel from eye that meets the ball (c, r + reach), at no smaller
        distance than |c - eye| - r - reach: so spheres are binned and keyed grown by reach,
        and each pair forms f = o - c from its own ray's origin."""
        self.eye = np.asarray(eye, np.float64)
        self.reach = float(reach)
        self.grids = grids
        self.rotation = rotation
        self.centers = centers
        c = np.asarray(centers, np.float64)
        r = np.asarray(radii, np.float64)
        if offsets is None:
            g = c - self.eye
            offsets = g, rotated(g, rotation), None, None
        g, g_cube, kept, keyed = offsets
        r_grown = r + self.reach
        built = build_compiled(grids, g, g_cube, r_grown, kept, keyed)
        if built is None:
            key, self.holds_eye = self._numpy_lists(g, g_cube, r_grown)
        else:  # the same lists, compiled
            self.items, self.start, self.key, key, self.holds_eye = built
        self.radii = radii
        self.sphere_key = key  # (M,) float64
        self.scale = float(
            np.abs(self.eye).max() + self.reach + np.abs(c).max(initial=0) + r.max(initial=0)
        )
        self.extent = (
            float(r.min(initial=np.inf)),
            float(np.abs(c).max(initial=0) + r.max(initial=0)),
        )
        self._cache = {}  # lookup tables of _run, per dtype (and s_min)

    def _numpy_lists(self, g, g_cube, r_grown):
        """Set ``items``, ``start`` and ``key`` (the cell lists, see the class docstring) in
        numpy, from g (M, 3) the centres minus eye, g_cube the same in the cube's frame and the
        grown radii (M,); returns (key (M,), holds_eye (M,) bool: the sphere may hold eye)."""
        dist = norm3(g[:, 0], g[:, 1], g[:, 2])  # no overflow at the ends of the float range
        key = dist - r_grown
        n_cells = sum(gr.nx * gr.ny for gr in self.grids)
        # The spheres taken by ascending (key, index): each cell lists them in that order.
        by_key = key_order(key)[0]
        g_cube, r_cube = g_cube[by_key], r_grown[by_key]
        pairs = [self._footprints(gr, g_cube, r_cube) for gr in self.grids]
        pairs = pairs or [(np.zeros(0, np.int64), np.zeros(0, np.int64))]
        cell, item = (np.concatenate(p) for p in zip(*pairs, strict=True))
        ranks, self.start = cell_lists(cell, item, n_cells)
        self.items = by_key[ranks]
        self.key = key[self.items]
        return key, dist <= r_grown * (1 + PAD)  # (a ray's origin may lie in the sphere)

    @classmethod
    def around(cls, eye, centers, radii, cells: int, reach: float = 0.0) -> CubeMap:
        """The cube map of all spheres for rays from eye (reach 0) or from within ``reach`` of
        it, with about ``cells`` cells over the (grown) spheres' footprints. The grids and the
        compiled key order (when loaded) are made at once, on threads of their own."""
        eye = np.asarray(eye, np.float64)
        grown = np.asarray(radii, np.float64) + float(reach)
        g = np.asarray(centers, np.float64) - eye
        parts = {}

        def frame():
            rotation, g_cube = cube_frame(g)
            parts["frame"] = (rotation, g_cube, *footprint_grids(g_cube, grown, cells))

        def keys():
            parts["keyed"] = key_order_compiled(g, grown)

        run_chunks(lambda job: job(), [frame, keys])
        rotation, g_cube, grids, kept = parts["frame"]
        offsets = (g, g_cube, kept, parts["keyed"])
        return cls(eye, centers, radii, grids, rotation, reach, offsets=offsets)

    def holds_origins(self, origins, ok) -> bool:
        """Whether every ok origin (N, 3) lies within ``reach`` of eye (reach 0: is eye)."""
        worst = farthest_compiled(origins, ok, self.eye)  # None: numpy
        if worst is not None:
            return bool(np.sqrt(worst) <= self.reach)
        worst = 0.0
        for part in ray_chunks(len(origins), STEP_RAYS):
            o = origins[part][ok[part]]
            if len(o):
                q = [o[:, k] - self.eye[k] for k in range(3)]
                worst = max(worst, float(np.max(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])))
        return bool(np.sqrt(worst) <= self.reach)

    @classmethod
    def for_rays(cls, rays, centers, radii):
        """The cube map for a RaySet whose valid rays share one origin.

        Its grids cover the spheres' footprints (every direction that can meet a sphere, so no
        pass over the rays is needed first), with about RAYS_PER_CELL rays per cell where a
        sample of the rays lies: the cell count grows by the share of the grids' area that the
        sample's box leaves empty.
        """
        eye = shared_origin(rays)
        ok = rays.ok
        n = int(np.count_nonzero(ok))
        step = max(1, len(ok) // 4096)
        sample = rays.directions[::step][ok[::step]]
        cells = max(1, min(MAX_CELLS, n // RAYS_PER_CELL))
        grids, rotation = sphere_grids(eye, centers, radii, cells)
        share = covered_share(grids, rotated(sample, rotation))
        if 0 < share < 0.5:
            cells = max(1, min(MAX_CELLS, int(cells / share)))
            grids, rotation = sphere_grids(eye, centers, radii, cells)
        return cls(eye, centers, radii, grids, rotation)

    @staticmethod
    def _footprints(gr, g, r):
        """(cell, sphere) pairs (P,) each, sphere by sphere: the cells of each sphere's tangent
        rectangle on face grid gr (g (M, 3) centres minus the eye in the cube's frame, r (M,))."""
        box = (gr.u0, gr.u0 + gr.nx * gr.du, gr.v0, gr.v0 + gr.ny * gr.dv)
        sel, lo_u, hi_u, lo_v, hi_v = face_footprints(gr.face, g, r, box)
        x0, x1, _ = cell_range(lo_u, hi_u, gr.u0, gr.du, gr.nx)
        y0, y1, _ = cell_range(lo_v, hi_v, gr.v0, gr.dv, gr.ny)
        cell, sphere = box_cells(sel, (x0, y0), (x1, y1), (gr.nx, gr.ny))
        return cell + gr.offset, sphere

    def unshadowed(self) -> np.ndarray:
        """(M,) bool, kept: spheres i that no other sphere can shade from ``eye`` (a point light
        of a map with reach 0): no sphere j != i lies on a ray from eye to a point of i that
        faces eye, nor to such a point lifted off the surface by a shadow offset (<< 1e-9 of
        the coordinates' scale).

        Such points lie within sqrt(|c_i - eye|² - r_i²) of eye, so a blocker j must be keyed
        (|c_j - eye| - r_j) below that bound and listed in a cell of i's footprint (as every
        sphere on a ray of that cell's directions is). Each cell lists its spheres by ascending
        key: i has a rival in a cell when an item comes before it there, or the item right
        after it is keyed within i's bound."""
        if self.reach != 0:
            raise ValueError("unshadowed: only for maps of rays from the point itself")
        if "unshadowed" not in self._cache:
            self._cache["unshadowed"] = unshadowed_compiled(
                self.eye, self.centers, self.radii, self.start, self.items, self.key,
                self.holds_eye,
            )  # fmt: skip
        if self._cache["unshadowed"] is None:  # numpy
            c = np.asarray(self.centers, np.float64)
            r = np.asarray(self.radii, np.float64)
            g = c - self.eye
            dist = norm3(g[:, 0], g[:, 1], g[:, 2])
            slack = 1e-9 * (dist + np.abs(self.eye).max() + np.abs(c).max(axis=1) + r)
            bound = np.sqrt(np.maximum((dist - r) * (dist + r), 0.0)) + slack
            k = len(self.items)
            cell = np.repeat(np.arange(len(self.start) - 1), np.diff(self.start))
            after = np.arange(1, k + 1)
            has_next = after < self.start[cell + 1]
            nxt = np.where(has_next, self.key[np.minimum(after, k - 1)], np.inf)
            rival = (np.arange(k) > self.start[cell]) | (nxt <= bound[self.items])
            shaded = np.zeros(len(r), dtype=bool)
            shaded[self.items[rival]] = True
            self._cache["unshadowed"] = ~shaded & ~self.holds_eye
        return self._cache["unshadowed"]

    def nearest(self, rays, centers, radii, t, index, workers=None):
        """Nearest hits of rays (a core.trace.rays.RaySet starting at ``eye``) written into t,
        index (N,), which hold (inf, NO_HIT) on entry (rays that meet nothing keep them)."""
        self._run(rays, t, index, None, workers)

    def occluded(self, rays, centers, radii, blocked, workers=None):
        """Set blocked (N,) where a ray hits any sphere inside its interval."""
        self._run(rays, None, None, blocked, workers)

    def _slack(self, dtype) -> float:
        """A distance covering the rounding of any hit computed in ``dtype``: 16 ulp of the
        coordinates' scale (as core.trace.pairs.rounding_slack)."""
        return 16 * float(np.finfo(dtype).eps) * self.scale + 1e-300

    def _outside(self, dtype, s_min) -> np.ndarray:
        """(M,) spheres whose hit is always the near root: the origin is outside, and the
        sphere starts beyond s_min, every ray's t_min as a distance (with the rounding slack).
        Kept per dtype and s_min rounded up to a power of two (a larger s_min only marks fewer
        spheres, which then take the general root)."""
        if not np.isfinite(s_min):
            return np.zeros(len(self.sphere_key), dtype=bool)
        if s_min > 0:
            s_min = float(2.0 ** np.ceil(np.log2(s_min)))
        key = (np.dtype(dtype).str, s_min)
        if key not in self._cache:
            entered = self.sphere_key > s_min * (1 + PAD) + self._slack(dtype)
            self._cache[key] = ~self.holds_eye & entered
        return self._cache[key]

    def _next_bounds(self, dtype):
        """(K,) for each item, the next item's key lowered by the rounding slack (plus 1e-9
        relative); inf for a cell's last item."""
        slack = self._slack(dtype)
        nxt = np.full(len(self.key), np.inf)
        last = np.zeros(len(self.key), dtype=bool)
        last[self.start[1:][self.start[1:] > self.start[:-1]] - 1] = True
        k = self.key[1:]
        nxt[:-1] = np.where(last[:-1], np.inf, k - (slack + 1e-9 * np.abs(k)))
        # Rounded down to float32 (a lower bound stays one), so float32 tables can hold it.
        low = nxt.astype(np.float32)
        return np.where(low > nxt, np.nextafter(low, np.float32(-np.inf)), low)

    def prepare(self, dtype) -> None:
        """Build the lookup tables of queries in ``dtype`` now (else the first query does)."""
        self._tables(dtype)

    def _tables(self, dtype):
        """The lookup tables of a query in ``dtype``, computed once per dtype and kept: a kept
        map serves many calls."""
        key = np.dtype(dtype).str
        if key not in self._cache and np.dtype(dtype) == np.float64:
            compiled = query_tables_compiled(
                self.eye, self.centers, self.radii, self.reach, self.start, self.items, self.key,
                self._slack(dtype),
            )  # fmt: skip
            if compiled is not None:  # the same tables, compiled
                rows, items, next_bound = compiled
                self._cache[key] = (rows, items, next_bound, self._heads())
        if key not in self._cache:
            radii = np.asarray(self.radii, dtype)
            if self.reach == 0:  # o - c as every pair of brute force forms it, in this dtype
                f = self.eye.astype(dtype) - np.asarray(self.centers, dtype)
                fx, fy, fz = (np.ascontiguousarray(f[:, k]) for k in range(3))
                c_term = sphere_c_term(fx, fy, fz, radii)
            else:  # -c: each pair adds its ray's origin (o + (-c) is o - c, bit for bit)
                fx, fy, fz = (-np.asarray(self.centers, dtype)[:, k] for k in range(3))
                c_term = np.full(len(radii), np.nan, dtype)
            # One row per sphere: what a round needs of it, in one cache line (large scenes).
            rows = np.stack([fx, fy, fz, radii, c_term], axis=1)
            self._cache[key] = (
                rows,
                self.items.astype(np.int32),
                self._next_bounds(dtype).astype(dtype),
                self._heads(),
            )
        return self._cache[key]

    def _heads(self) -> np.ndarray:
        """(cells + 1,) int32: each cell's first item, -1 for an empty cell (and for cell -1:
        the last entry); with one face grid, per ring slot instead (``ring_heads``)."""
        head = np.where(self.start[1:] > self.start[:-1], self.start[:-1], -1)
        head = np.append(head, -1).astype(np.int32)
        if len(self.grids) == 1:  # one face: looked up by ring slot (cheaper than cells)
            head = ring_heads(self.grids[0], head)
        return head

    def kernel_tables(self):
        """The map's core.kernels.cubemap_query.KernelTables (for the compiled float64
        queries), built on first use and kept; they share the float64 query tables."""
        if "kernel" not in self._cache:
            tables = kernel_tables(
                self.eye, self.reach, self.grids, self.rotation, self.start,
                self._tables(np.float64),
            )  # fmt: skip
            self._cache.setdefault("kernel", tables)
        return self._cache["kernel"]

    def _run(self, rays, t, index, blocked, workers):
        if trace_compiled(self, rays, t, index, blocked, workers):
            return  # the compiled kernel answered (core.kernels.cubemap_query)
        dtype = rays.origins.dtype
        ok = rays.ok
        s_min = float(np.max(rays.t_min, initial=0)) * float(np.max(rays.length, initial=0))
        table, items, next_bound, head = self._tables(dtype)
        outside = self._outside(dtype, s_min)
        short = outside.all() and not rays.scaled  # every pair takes the near-root path
        nearest = blocked is None
        scalar_hi = rays.t_max.strides == (0,) and len(rays) > 0  # one t_max: kept a scalar

        all_ok = bool(ok.all())
        ball = self.reach > 0  # rays from within reach of eye: f from each ray's origin
        take = np.take  # 1-D gathers: np.take is faster than fancy indexing

        def work(part: slice):
            d_cube = rotated(rays.directions[part], self.rotation)
            if len(self.grids) == 1:
                pos = take(head, ring_slots(self.grids[0], d_cube))
                if not all_ok:
                    pos[~ok[part]] = -1
            else:
                pos = take(head, grid_cells(self.grids, d_cube, ok[part]))
            # rays off the grids (cell -1, the ring) meet no sphere
            loc = np.flatnonzero(pos >= 0)  # rays of the part still going
            if len(loc) == 0:
                return
            pos = take(pos, loc)
            length = take(rays.length[part], loc)
            directions = rays.directions[part]
            dx, dy, dz = (directions[loc, k] / length for k in range(3))  # = rays.unit
            if ball:  # each ray's own origin
                origins = rays.origins[part]
                ox, oy, oz = (origins[loc, k] for k in range(3))
            t_lo = None if short else take(rays.t_min[part], loc)
            t_hi = rays.t_max[0] if scalar_hi else take(rays.t_max[part], loc)
            s_max = np.inf if scalar_hi and np.isinf(t_hi) else t_hi * length
            if nearest:  # the caller's (inf, NO_HIT) arrays, written in place
                t_loc, i_loc = t[part], index[part]
            else:
                b_loc = blocked[part]
            first = True
            while True:
                s = take(items, pos)
                row = take(table, s, axis=0)
                f, radius, c_term = (row[:, 0], row[:, 1], row[:, 2]), row[:, 3], row[:, 4]
                if ball:
                    f = (ox + f[0], oy + f[1], oz + f[2])
                    c_term = None if rays.scaled else sphere_c_term(*f, radius)
                bound = take(next_bound, pos)
                if short or outside[s].all() and not rays.scaled:
                    tt = near_root_outside(f, (dx, dy, dz), radius, c_term, length, t_hi)
                else:
                    if t_lo is None:
                        t_lo = take(rays.t_min[part], loc)
                    c = None if rays.scaled else c_term
                    tt = nearest_root_xyz(
                        f, (dx, dy, dz), radius, length, t_lo, t_hi, rays.scaled, c
                    )
                go_on = bound < s_max
                if nearest:
                    if first:
                        t_loc[loc] = tt
                        i_loc[loc] = np.where(tt < np.inf, s, NO_HIT)
                        best = tt
                    else:
                        bt, bi = take(t_loc, loc), take(i_loc, loc)
                        better = (tt < bt) | ((tt == bt) & (s < bi) & (tt < np.inf))
                        best = np.where(better, tt, bt)
                        t_loc[loc] = best
                        i_loc[loc] = np.where(better, s, bi)
                    go_on &= best * length >= bound
                else:
                    hit = np.isfinite(tt)
                    b_loc[loc[hit]] = True
                    go_on &= ~hit
                keep = np.flatnonzero(go_on)
                if len(keep) == 0:
                    break
                first = False
                loc, pos = take(loc, keep), take(pos, keep) + 1
                dx, dy, dz = take(dx, keep), take(dy, keep), take(dz, keep)
                if ball:
                    ox, oy, oz = take(ox, keep), take(oy, keep), take(oz, keep)
                length = take(length, keep)
                if not scalar_hi:
                    t_hi = take(t_hi, keep)
                if np.ndim(s_max):
                    s_max = take(s_max, keep)
                if t_lo is not None:
                    t_lo = take(t_lo, keep)

        run_chunks(work, ray_chunks(len(rays), STEP_RAYS), workers)
