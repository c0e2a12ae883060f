"""Rays from one point: spheres binned on a cube map around it, tested nearest first.

For rays that all start at one point e (camera rays given as arbitrary directions, shadow rays
traced from a point light), direction space is the six faces of a cube around e. A direction d
with major axis k (|d_k| largest) and sign s lies on face (k, s) at the gnomonic coordinates
    u = d_{k+1} / |d_k|,   v = d_{k+2} / |d_k|      (|u|, |v| <= 1, axes cyclic).
The cube may be turned first (``cube_rotation``) so that a bundle within one cone lies on one
face. Every face the spheres reach carries a grid of cells over the box of their footprints:
rays off the grids meet nothing.

Which directions of a face can meet sphere (c, r)? Project onto the plane of axes (k+1, k): the
ball becomes a disk of radius r around (g_{k+1}, s·g_k), g = c - e, and a direction's projection
meets it only if its angle lies within asin(r / ρ) of the centre's angle (ρ = the disk centre's
distance from e). That gives the exact tangent range of u (the silhouette's bounding lines), and
likewise of v; the sphere is listed in the cells of that rectangle. Spheres holding e cover
everything.

Rays from anywhere within a ball of radius ``reach`` around e (shadow rays traced from the
samples of a light with a size) use the same map built for the spheres grown by reach: a ray
from o that meets sphere (c, r) has a parallel from e that meets (c, r + reach), no nearer than
|c - e| - r - reach; each pair then forms o - c from its own ray's origin.

Each cell lists its spheres by ``key`` = |g| - r (- reach), a lower bound of any hit's
distance. Rays test their cell's list one candidate per round, nearest key first, with the exact
per-pair arithmetic of core.roots (so results equal brute force bit for bit), and stop as soon
as their best hit (or their interval's end) lies before the next key: nothing later can be
nearer, nor tie. So a ray usually tests one or two spheres, however deep its cell's list. Rays
keep their order (no sort of the rays) and are processed in cache-sized steps; each round
gathers from small tables only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .footprint import PAD
from .nearest import NO_HIT
from .parallel import ray_chunks, run_chunks
from .products import cross, transform
from .rays import shared_origin
from .roots import near_root_outside, nearest_root_xyz, norm3, sphere_c_term

RAYS_PER_CELL = 64  # target rays per cell when the grid is sized for a ray set (measured best)
MAX_CELLS = 1 << 22  # cells over all faces, at most
# Rays per step of a query: larger steps spend less (GIL-holding) Python time per ray, smaller
# ones keep their temporaries in cache; measured best for 2 M rays on 1 and 2 threads.
STEP_RAYS = 1 << 17


@dataclass(frozen=True)
class FaceGrid:
    """The cell grid of one cube face: face = 2·axis + (sign > 0); cells [u0 + i·du, ...)."""

    face: int
    u0: float
    v0: float
    du: float
    dv: float
    nx: int
    ny: int
    offset: int  # id of the face's first cell

    @property
    def axes(self):
        axis = self.face // 2
        return axis, (axis + 1) % 3, (axis + 2) % 3

    @property
    def sign(self) -> float:
        return 1.0 if self.face % 2 else -1.0


def ray_faces(d):
    """Face (N,) int64 of each direction (N, 3); -1 for a zero or non-finite direction."""
    major = np.abs(d).argmax(axis=1)  # the first of equal components, as the cube map's rule
    along = np.take_along_axis(d, major[:, None], axis=1)[:, 0]
    face = 2 * major + (along > 0)
    return np.where(np.isfinite(along) & (along != 0), face, -1)


def face_coordinates(d, face):
    """Gnomonic (u, v) (N,) each of directions d (N, 3) on faces face (N,) (>= 0)."""
    major = face // 2
    rows = np.arange(len(d))
    along = np.abs(d[rows, major])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d[rows, (major + 1) % 3] / along
        v = d[rows, (major + 2) % 3] / along
    return u, v


def cube_rotation(directions) -> np.ndarray | None:
    """A rotation R (3, 3) (d' = d @ R) whose +z face holds most of ``directions`` (K, 3), when
    they gather in one cone (their mean unit vector has length > 0.5) that spans faces of the
    unrotated cube: then one face, not two or three, takes the rays, and the cheap one-face path
    serves them. None: keep the axes."""
    d = np.asarray(directions, np.float64)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
    u = u[np.isfinite(u).all(axis=1)]  # zero, tiny-underflowing or non-finite rows drop out
    m = u.mean(axis=0) if len(u) else np.zeros(3)
    if np.linalg.norm(m) <= 0.5 or len(np.unique(ray_faces(u))) == 1:
        return None  # spread out, or on one face of the unrotated cube already
    e3 = m / np.linalg.norm(m)
    e1 = cross(e3, np.eye(3)[np.argmin(np.abs(e3))])
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, cross(e3, e1), e3])


def rotated(d, rotation):
    """Directions d (K, 3) in the cube's frame (float64)."""
    return d if rotation is None else transform(d, rotation)


def sphere_grids(eye, centers, radii, cells: int):
    """(grids, rotation): about ``cells`` cells over the box of the spheres' footprints on each
    face, in the frame of ``cube_rotation`` of the directions to the spheres: grids that hold
    every direction from eye that can meet a sphere (rays off them miss), for any ray set."""
    g = np.asarray(centers, np.float64) - np.asarray(eye, np.float64)
    r = np.asarray(radii, np.float64)
    rotation = cube_rotation(g[:: max(1, len(g) // 4096)])
    g = rotated(g, rotation)
    boxes, counts = {}, {}
    for f in range(6):
        _, lo_u, hi_u, lo_v, hi_v = face_footprints(f, g, r, (-1.0, 1.0, -1.0, 1.0))
        if len(lo_u):
            boxes[f] = (lo_u.min(), hi_u.max(), lo_v.min(), hi_v.max())
            counts[f] = len(lo_u)
    total = max(1, sum(counts.values()))
    grids, offset = [], 0
    for f in sorted(boxes):
        grid = _grid(f, *boxes[f], max(1, cells * counts[f] // total), offset)
        grids.append(grid)
        offset += grid.nx * grid.ny
    return grids, rotation


def _covered_share(grids, d):
    """The share of the grids' area inside the (u, v) box of directions d (K, 3) on each face."""
    if not grids or len(d) == 0:
        return 0.0
    faces = ray_faces(d)
    u, v = face_coordinates(d, np.maximum(faces, 0))
    covered = total = 0.0
    for g in grids:
        u1, v1 = g.u0 + g.nx * g.du, g.v0 + g.ny * g.dv
        total += (u1 - g.u0) * (v1 - g.v0)
        on = faces == g.face
        if on.any():
            w = min(u[on].max(), u1) - max(u[on].min(), g.u0)
            h = min(v[on].max(), v1) - max(v[on].min(), g.v0)
            covered += max(w, 0.0) * max(h, 0.0)
    return covered / total if total > 0 else 0.0


def face_footprints(face, g, r, box):
    """(sel, lo_u, hi_u, lo_v, hi_v): the spheres sel (K,) that can meet directions of ``face``
    within box = (u_lo, u_hi, v_lo, v_hi), and their tangent ranges (K,) each, within the box.

    g (M, 3) centres minus the eye, r (M,) radii. A ball meets the face's pyramid
    s·d_k >= |d_a1|, |d_a2| only if s·g_k + r >= |g_a1| - r and >= |g_a2| - r (a point of the
    ball in the pyramid shows it), a cheap filter before the exact ranges.
    """
    k, a1, a2 = face // 2, (face // 2 + 1) % 3, (face // 2 + 2) % 3
    axis = g[:, k] if face % 2 else -g[:, k]
    reach = axis + 2 * r
    sel = np.flatnonzero(
        (axis + r >= 0) & (np.abs(g[:, a1]) <= reach) & (np.abs(g[:, a2]) <= reach)
    )
    gs, rs, ax = g[sel], r[sel], axis[sel]
    lo_u, hi_u, ok_u = tangent_range(gs[:, a1], ax, rs, box[0], box[1])
    lo_v, hi_v, ok_v = tangent_range(gs[:, a2], ax, rs, box[2], box[3])
    on = np.flatnonzero(ok_u & ok_v)
    return sel[on], lo_u[on], hi_u[on], lo_v[on], hi_v[on]


def _grid(face, lo_u, hi_u, lo_v, hi_v, cells, offset) -> FaceGrid:
    """About ``cells`` cells over [lo_u, hi_u] × [lo_v, hi_v] (slightly widened)."""
    span_u = max(hi_u - lo_u, 1e-12)
    span_v = max(hi_v - lo_v, 1e-12)
    lo_u, lo_v = lo_u - 1e-9 * span_u, lo_v - 1e-9 * span_v
    span_u, span_v = span_u * (1 + 2e-9), span_v * (1 + 2e-9)
    nx = int(np.clip(np.sqrt(cells * span_u / span_v), 1, 4096))
    ny = int(np.clip(cells // nx, 1, 4096))
    return FaceGrid(face, float(lo_u), float(lo_v), span_u / nx, span_v / ny, nx, ny, offset)


def grid_cells(grids, d, ok):
    """Cell ids (K,) int64 of directions d (K, 3) on ``grids``; -1 off them or where ~ok."""
    table = np.full((7, 7), np.nan)  # per face: u0, v0, du, dv, nx, ny, offset; 6: none
    for g in grids:
        table[g.face] = (g.u0, g.v0, g.du, g.dv, g.nx, g.ny, g.offset)
    faces = ray_faces(d)
    faces[~ok] = -1
    u, v = face_coordinates(d, np.maximum(faces, 0))
    per_ray = table[np.where(faces >= 0, faces, 6)]  # (K, 7): one gather
    u0, v0, du, dv, nx, ny, off = per_ray.T
    u, v = u.astype(np.float64, copy=False), v.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        ix = np.floor((u - u0) / du)
        iy = np.floor((v - v0) / dv)
        inside = (faces >= 0) & (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        cell = off + iy * nx + ix
    return np.where(inside, cell, -1).astype(np.int64)


def ring_slots(g: FaceGrid, d):
    """Slots (K,) int32 of directions d (K, 3) in face grid g framed by a ring of slots:
    cell (ix, iy) is slot (iy + 1)·(nx + 2) + ix + 1. Directions off the grid, zero, non-finite
    or pointing away from the face (their gnomonic coordinates are inf or NaN) land on the ring.

    The cell of a direction may differ from ``grid_cells``' only where it lies within rounding
    of a cell border (a multiply by 1/du instead of a division); every sphere's cells extend
    beyond its tangent range by far more (core.footprint.PAD), so both cells list it."""
    k = g.face // 2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        side = d[:, k] if g.face % 2 else np.negative(d[:, k])
        along = np.maximum(side, 0.0, dtype=np.float64)
        inv = np.reciprocal(along, out=along)  # inf where the direction is not on this side
        slots = None
        for axis, lo, step, n in (((k + 1) % 3, g.u0, g.du, g.nx), ((k + 2) % 3, g.v0, g.dv, g.ny)):
            x = d[:, axis] * inv
            x -= lo - step  # ring column / row 0 lies one cell before the grid
            x *= 1.0 / step
            np.fmax(x, 0.0, out=x)  # NaN -> 0: the ring
            np.fmin(x, n + 1.0, out=x)
            i = x.astype(np.int32)
            slots = i if slots is None else slots + i * np.int32(g.nx + 2)
    return slots


def ring_heads(g: FaceGrid, head) -> np.ndarray:
    """(slots,) int32: per ring slot of face grid g (``ring_slots``) its cell's ``head`` entry,
    -1 on the ring."""
    ring = np.full((g.ny + 2, g.nx + 2), -1, np.int32)
    ring[1:-1, 1:-1] = head[g.offset : g.offset + g.nx * g.ny].reshape(g.ny, g.nx)
    return ring.reshape(-1)


def tangent_range(g_side, g_axis, r, lo, hi):
    """Range [a, b] of u = side / axis of the directions that can meet each sphere, within
    [lo, hi] (a face's u extent, finite): (a, b, ok) (M,) each, ok False where there are none.

    g_side, g_axis: the sphere centres' components across and along the face axis; r radii.
    """
    rho = np.hypot(g_side, g_axis)
    theta = np.arctan2(g_side, g_axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arcsin(np.clip(r / rho, 0, 1))
    lim_lo, lim_hi = np.arctan(lo), np.arctan(hi)
    a = np.maximum(theta - beta, lim_lo)
    b = np.minimum(theta + beta, lim_hi)
    full = rho <= r * (1 + PAD)
    pad = PAD * (np.abs(a) + np.abs(b) + 1) + 1e-9
    ok = full | (a <= b + pad)
    a = np.where(full, lo, np.tan(np.clip(a - pad, lim_lo, lim_hi)))
    b = np.where(full, hi, np.tan(np.clip(b + pad, lim_lo, lim_hi)))
    return a, b, ok


class CubeMap:
    """Spheres binned around one point (see the module docstring); traces rays from that point.

    ``start`` (cells + 1,) is CSR into ``items`` (K,) sphere indices and ``key`` (K,) |g| - r,
    each cell's list ascending in (key, index). ``nearest`` / ``occluded`` follow the strategy
    protocol of core.intersect. Memory: O(K + M + cells), about 48 bytes per item and 80 per
    sphere once a dtype's tables are built (~165 MB for 1 M spheres seen from outside), plus
    O(STEP_RAYS) per worker while a query runs.
    """

    def __init__(self, eye, centers, radii, grids, rotation=None, reach=0.0):
        """eye (3,), centers (M, 3), radii (M,) (validated); grids: FaceGrids that hold every
        direction that can meet a sphere grown by ``reach`` (``sphere_grids``), in the cube
        frame d' = d @ rotation (None: the world axes): rays off the grids meet nothing.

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
        g = c - self.eye
        dist = norm3(g[:, 0], g[:, 1], g[:, 2])  # no overflow at the ends of the float range
        r_grown = r + self.reach
        key = dist - r_grown
        n_cells = sum(gr.nx * gr.ny for gr in grids)
        m = len(r)
        order = np.lexsort((np.arange(m), key))  # rank -> sphere
        rank = np.empty(m, np.int64)
        rank[order] = np.arange(m)
        packed = []
        g_cube = rotated(g, rotation)
        for gr in grids:
            cell, sphere = self._footprints(gr, g_cube, r_grown)
            packed.append(cell * m + rank[sphere])
        packed = np.sort(np.concatenate(packed)) if packed else np.zeros(0, np.int64)
        cell, item_rank = np.divmod(packed, max(m, 1))
        self.items = order[item_rank]
        self.key = key[self.items]
        self.start = np.searchsorted(cell, np.arange(n_cells + 1)).astype(np.int64)
        self.radii = radii
        self.sphere_key = key  # (M,) float64
        self.holds_eye = dist <= r_grown * (1 + PAD)  # (a ray's origin may lie in the sphere)
        self.scale = float(
            np.abs(self.eye).max() + self.reach + np.abs(c).max(initial=0) + r.max(initial=0)
        )
        self.extent = (
            float(r.min(initial=np.inf)),
            float(np.abs(c).max(initial=0) + r.max(initial=0)),
        )
        self._cache = {}  # lookup tables of _run, per dtype (and s_min)

    @classmethod
    def around(cls, eye, centers, radii, cells: int, reach: float = 0.0) -> CubeMap:
        """The cube map of all spheres for rays from eye (reach 0) or from within ``reach`` of
        it, with about ``cells`` cells over the (grown) spheres' footprints."""
        eye = np.asarray(eye, np.float64)
        grown = np.asarray(radii, np.float64) + float(reach)
        return cls(eye, centers, radii, *sphere_grids(eye, centers, grown, cells), reach=reach)

    def holds_origins(self, origins, ok) -> bool:
        """Whether every ok origin (N, 3) lies within ``reach`` of eye (reach 0: is eye)."""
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
        share = _covered_share(grids, rotated(sample, rotation))
        if 0 < share < 0.5:
            cells = max(1, min(MAX_CELLS, int(cells / share)))
            grids, rotation = sphere_grids(eye, centers, radii, cells)
        return cls(eye, centers, radii, grids, rotation)

    @staticmethod
    def _footprints(gr, g, r):
        """(cell, sphere) pairs (P,) each: the cells of each sphere's tangent rectangle."""
        box = (gr.u0, gr.u0 + gr.nx * gr.du, gr.v0, gr.v0 + gr.ny * gr.dv)
        sel, lo_u, hi_u, lo_v, hi_v = face_footprints(gr.face, g, r, box)

        def cells(lo, hi, origin, step, n):
            a = np.clip(np.floor((lo - origin) / step), 0, n - 1).astype(np.int64)
            b = np.clip(np.floor((hi - origin) / step), 0, n - 1).astype(np.int64)
            return a, b

        x0, x1 = cells(lo_u, hi_u, gr.u0, gr.du, gr.nx)
        y0, y1 = cells(lo_v, hi_v, gr.v0, gr.dv, gr.ny)
        sx, sy = x1 - x0 + 1, y1 - y0 + 1
        count = sx * sy
        j = np.repeat(np.arange(len(sel)), count)
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        cx = x0[j] + local % sx[j]
        cy = y0[j] + local // sx[j]
        return gr.offset + cy * gr.nx + cx, sel[j]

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
        """Nearest hits of rays (a core.rays.RaySet starting at ``eye``) written into t,
        index (N,), which hold (inf, NO_HIT) on entry (rays that meet nothing keep them)."""
        self._run(rays, t, index, None, workers)

    def occluded(self, rays, centers, radii, blocked, workers=None):
        """Set blocked (N,) where a ray hits any sphere inside its interval."""
        self._run(rays, None, None, blocked, workers)

    def _slack(self, dtype) -> float:
        """A distance covering the rounding of any hit computed in ``dtype``: 16 ulp of the
        coordinates' scale (as core.pairs.rounding_slack)."""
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
        if key not in self._cache:
            radii = np.asarray(self.radii, dtype)
            if self.reach == 0:  # o - c as every pair of brute force forms it, in this dtype
                f = self.eye.astype(dtype) - np.asarray(self.centers, dtype)
                fx, fy, fz = (np.ascontiguousarray(f[:, k]) for k in range(3))
                c_term = sphere_c_term(fx, fy, fz, radii)
            else:  # -c: each pair adds its ray's origin (o + (-c) is o - c, bit for bit)
                fx, fy, fz = (-np.asarray(self.centers, dtype)[:, k] for k in range(3))
                c_term = np.full(len(radii), np.nan, dtype)
            # First item of each cell, -1 for an empty cell (and for cell -1: the last entry).
            head = np.where(self.start[1:] > self.start[:-1], self.start[:-1], -1)
            # One row per sphere: what a round needs of it, in one cache line (large scenes).
            rows = np.stack([fx, fy, fz, radii, c_term], axis=1)
            head = np.append(head, -1).astype(np.int32)
            if len(self.grids) == 1:  # one face: looked up by ring slot (cheaper than cells)
                head = ring_heads(self.grids[0], head)
            self._cache[key] = (
                rows,
                self.items.astype(np.int32),
                self._next_bounds(dtype).astype(dtype),
                head,
            )
        return self._cache[key]

    def _run(self, rays, t, index, blocked, workers):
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
