"""Coherent ray bundles: camera pixel grids, rays from one point, rays along one direction.

Pinhole pixel grid (``trace_pinhole``, chosen by core.trace.intersect.trace_grid): spheres are
binned into screen tiles by their exact silhouette rectangle (core.trace.footprint); a (sphere,
tile) pair survives only if the sphere's cone can reach the tile's cone and no sphere nearer than
it covers the whole tile. Inside a tile the
quantities of the quadratic are affine in the pixel offset (px, py):
    w = f × d = W0 + px·W1 + py·W2,   b = f·d = b0 + px·b1 + py·b2,   a = |d|² (per pixel),
(f = eye - centre), so one small matrix product per pair against a fixed (3, tile pixels) table
evaluates them; then Δ = r²·a - |w|² (the perpendicular-distance form: |w|² = a·l²) and the roots
q = -(b + copysign(√Δ, b)), t0 = C/q, t1 = q/a with C = (|f| - r)(|f| + r).

Rays along one direction (``ParallelBundle``, chosen by ``intersect_spheres`` automatically):
rays are binned into tiles of the plane across the direction, spheres by their footprint on it,
and each ray is tested, with core.trace.roots.nearest_root, only against its tile's spheres. (Rays
from one point: core.trace.cubemap.)
"""

from __future__ import annotations

import numpy as np

from .binning import bin_boxes, cell_range, key_order
from .footprint import PAD, bin_spheres
from .nearest import NO_HIT
from .pairs import blocks, rounding_slack, test_candidates
from .products import cross, dot
from .raygrid import RayGrid
from .rays import shared_direction
from .roots import choose_root
from .threads import ray_chunks, run_chunks

TILE_W, TILE_H = 16, 8  # pixels per screen tile
PAIR_BUDGET = 8192  # (sphere, tile) pairs one worker evaluates at once: ~80 MB of temporaries
RAYS_PER_TILE = 64  # target rays per tile of a virtual screen
LEVEL_RUNS = 8  # tiles with at most this many pairs are reduced pair by pair
RAY_CHUNK = 1 << 16  # rays one worker takes at a time on a virtual screen
PAIR_BLOCK = 1 << 18  # ray-sphere pairs evaluated at once


def trace_pinhole(grid: RayGrid, centers, radii, t_min, t_max, tmin_px, tmax_px, *, workers=None):
    """Nearest hits of a pinhole pixel grid: (t (height, width), index (height, width) int64).

    centers (M, 3), radii (M,): validated, M > 0, in the dtype of the pixel work. t_min (>= 0),
    t_max: scalars or one value per pixel; tmin_px, tmax_px: the same as (height, width) tables
    in that dtype, None for a scalar (core.trace.raygrid.pixel_table). Memory: O(width·height)
    outputs plus about PAIR_BUDGET · TILE_W · TILE_H · 80 bytes per worker.
    """
    dtype = centers.dtype
    h, w = int(grid.height), int(grid.width)
    tracer = _PinholeTracer(grid, centers, radii, t_min, t_max, tmin_px, tmax_px, dtype)
    shape = (tracer.bins.tiles_y * TILE_H, tracer.bins.tiles_x * TILE_W)
    t = np.full(shape, np.inf, dtype=dtype)
    index = np.full(shape, NO_HIT, dtype=np.int64)
    t_tiles, i_tiles = tracer.tile_view(t), tracer.tile_view(index)
    run_chunks(lambda tiles: tracer.run(tiles, t_tiles, i_tiles), tracer.chunks(), workers)
    return np.ascontiguousarray(t[:h, :w]), np.ascontiguousarray(index[:h, :w])


class _PinholeTracer:
    """The tiled path of trace_pinhole (set-up in float64, pixel work in ``dtype``)."""

    def __init__(self, grid, centers, radii, t_min, t_max, tmin_px, tmax_px, dtype):
        self.grid = grid
        self.dtype = dtype
        self.c = centers.astype(np.float64)
        self.r = radii.astype(np.float64)
        self.eye = np.asarray(grid.origin, np.float64)
        self.d0 = np.asarray(grid.direction, np.float64)
        self.dx = np.asarray(grid.direction_dx, np.float64)
        self.dy = np.asarray(grid.direction_dy, np.float64)
        self.w, self.h = int(grid.width), int(grid.height)
        self.bins = bin_spheres(
            self.eye, self.d0, self.dx, self.dy, self.w, self.h, TILE_W, TILE_H, self.c, self.r
        )
        self.f = self.eye - self.c  # (M, 3) origin minus centre
        self.dist = np.linalg.norm(self.f, axis=1)
        self.t_min, self.t_max = t_min, t_max
        # Largest t_min along the grid, as a distance: decides which spheres may cull others.
        corners = [self.d0 + x * self.dx + y * self.dy for x in (0, self.w) for y in (0, self.h)]
        self.s_min = float(np.max(t_min)) * max(np.linalg.norm(corners, axis=1).max(), 1.0)
        # "Simple" spheres lie wholly in front of the camera plane and beyond every t_min: their
        # hit is always the near root C/q with q = √Δ - b > 0, so they take a shorter path.
        simple = np.zeros(len(self.r), dtype=bool)
        simple[self.bins.items] = True
        simple[self.bins.always] = False
        self.simple = simple & (self.dist - self.r > self.s_min * (1 + PAD))
        self.tmin_px, self.tmax_px = tmin_px, tmax_px
        py, px = np.divmod(np.arange(TILE_W * TILE_H), TILE_W)
        self.px, self.py = px, py
        self.cx, self.cy = (TILE_W - 1) / 2, (TILE_H - 1) / 2
        u, v = px - self.cx, py - self.cy
        self.mono = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v]).astype(dtype)

    def chunks(self):
        """Runs of consecutive tiles holding at most ~PAIR_BUDGET (sphere, tile) pairs."""
        per_tile = np.diff(self.bins.start) + len(self.bins.always)
        n = len(per_tile)
        cum = np.cumsum(per_tile)
        cuts = np.searchsorted(cum, np.arange(PAIR_BUDGET, cum[-1] + PAIR_BUDGET, PAIR_BUDGET))
        edges = np.unique(np.concatenate([[0], np.minimum(cuts + 1, n), [n]]))
        return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]

    def run(self, tiles, t_out, i_out):
        """Trace tiles [tiles[0], tiles[1]) and write their pixels into t_out, i_out (tile
        views of the images, see ``tile_view``)."""
        k0, k1 = tiles
        bins = self.bins
        tile_ids = np.arange(k0, k1)
        n_bin = bins.start[k0 + 1 : k1 + 1] - bins.start[k0:k1]
        count = n_bin + len(bins.always)
        if count.sum() == 0:
            return
        first = np.cumsum(count) - count
        pair_tile = np.repeat(np.arange(len(tile_ids)), count)
        local = np.arange(count.sum()) - first[pair_tile]
        from_bin = local < n_bin[pair_tile]
        sphere = np.empty(len(local), dtype=np.int64)
        sphere[from_bin] = bins.items[(bins.start[k0:k1][pair_tile] + local)[from_bin]]
        if len(bins.always):
            sphere[~from_bin] = bins.always[(local - n_bin[pair_tile])[~from_bin]]

        tx, ty = tile_ids % bins.tiles_x, tile_ids // bins.tiles_x
        x0, y0 = tx * TILE_W, ty * TILE_H
        keep = self._cull(sphere, pair_tile, x0, y0)
        sphere, pair_tile = sphere[keep], pair_tile[keep]
        if len(bins.always):  # keep every tile's run ascending in sphere index
            order = np.lexsort((sphere, pair_tile))
            sphere, pair_tile = sphere[order], pair_tile[order]
        if len(sphere) == 0:
            return
        simple = self.simple[sphere]
        written = False  # this chunk's tiles still hold (inf, NO_HIT)
        for part in (simple, ~simple):
            if part.any():
                t_seg, i_seg, seg_tile = self._evaluate(
                    sphere[part], pair_tile[part], x0, y0, fast=part is simple
                )
                rows = tile_ids[seg_tile]
                ty, tx = np.divmod(rows, bins.tiles_x)
                block = (len(rows), TILE_H, TILE_W)
                if not written:  # nothing to merge with: the misses are (inf, NO_HIT) too
                    t_out[ty, tx] = t_seg.reshape(block)
                    i_out[ty, tx] = i_seg.reshape(block)
                    written = True
                    continue
                old_t, old_i = (
                    t_out[ty, tx].reshape(t_seg.shape),
                    i_out[ty, tx].reshape(i_seg.shape),
                )
                better = (t_seg < old_t) | ((t_seg == old_t) & (i_seg < old_i) & (i_seg >= 0))
                t_out[ty, tx] = np.where(better, t_seg, old_t).reshape(block)
                i_out[ty, tx] = np.where(better, i_seg, old_i).reshape(block)

    def tile_view(self, image):
        """The (tiles_y, tiles_x, TILE_H, TILE_W) view of a padded image: [ty, tx] is a tile
        (writes go to the image; no copy either way)."""
        bins = self.bins
        return image.reshape(bins.tiles_y, TILE_H, bins.tiles_x, TILE_W).transpose(0, 2, 1, 3)

    def _tile_cones(self, x0, y0):
        """Unit axis (T, 3) and half-angle (T,) in radians of each tile's cone of rays."""
        x1, y1 = x0 + TILE_W - 1, y0 + TILE_H - 1
        corners = []  # unit directions of the 4 corner rays, as 3 columns (T,) each
        for x, y in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):  # columns: no rows-of-3 broadcasts
            d = [self.d0[k] + x * self.dx[k] + y * self.dy[k] for k in range(3)]
            length = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            corners.append([c / length for c in d])
        axis = [sum(c[k] for c in corners) for k in range(3)]
        length = np.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        axis = [a / length for a in axis]
        cos_half = np.minimum.reduce(
            [c[0] * axis[0] + c[1] * axis[1] + c[2] * axis[2] for c in corners]
        )
        return np.stack(axis, axis=1), np.arccos(np.clip(cos_half, -1, 1))

    def _cull(self, sphere, pair_tile, x0, y0):
        """(P,) bool: pairs whose sphere can be the nearest hit of some ray in the tile."""
        axis, half = self._tile_cones(x0, y0)
        g = -self.f[sphere]  # eye -> centre
        dist = self.dist[sphere]
        r = self.r[sphere]
        inside = dist <= r * (1 + PAD)
        alpha = np.arcsin(np.clip(r / np.where(inside, 1, dist), 0, 1))
        cosang = np.einsum("pk,pk->p", g, axis[pair_tile]) / np.where(dist > 0, dist, 1)
        ang = np.arccos(np.clip(cosang, -1, 1))
        slack = 1e-7 + PAD * (alpha + half[pair_tile])
        reach = inside | (ang <= alpha + half[pair_tile] + slack)
        # A sphere covering the whole tile, entered after the tile's t_min, hides everything
        # that starts behind its silhouette distance sqrt(D² - r²).
        covers = ~inside & (ang + half[pair_tile] < alpha - slack) & (dist - r > self.s_min)
        cover = np.full(len(x0), np.inf)
        np.minimum.at(
            cover,
            pair_tile[covers],
            np.sqrt(np.maximum((dist - r) * (dist + r), 0))[covers] * (1 + 1e-9),
        )
        hidden = ~inside & (dist - r > cover[pair_tile])
        return reach & ~hidden

    def _evaluate(self, sphere, pair_tile, x0, y0, fast):
        """Per-pixel nearest (t, index, tile) of each tile with pairs: (S, tile pixels) each.

        With (u, v) the pixel's offset from the tile centre, d = Dc + u·Dx + v·Dy, so w = f × d
        and b = f·d are affine in (u, v) and Δ = r²|d|² - |w|² is a quadratic: one (P, 6) by
        (6, tile pixels) product gives Δ and b for every pixel of every pair.
        fast: every sphere is "simple", so the hit is the near root and only t_max rejects it.
        """
        dt = self.dtype
        n = len(sphere)
        f = self.f[sphere]
        centre = self.d0 + (x0 + self.cx)[:, None] * self.dx + (y0 + self.cy)[:, None] * self.dy
        dc = centre[pair_tile]
        wc, w1, w2 = cross(f, dc), cross(f, self.dx), cross(f, self.dy)
        a_coef = self._quadratic(dc, self.dx, self.dy)  # (P, 6): |d|²
        w_coef = self._quadratic(wc, w1, w2)  # (P, 6): |w|²
        r = self.r[sphere]
        coef = np.zeros((n, 2, 6))
        coef[:, 0] = (r * r)[:, None] * a_coef - w_coef
        coef[:, 1, 0] = np.einsum("pk,pk->p", f, dc)
        coef[:, 1, 1] = dot(f, self.dx)
        coef[:, 1, 2] = dot(f, self.dy)
        # einsum, not @: no BLAS threads competing with the tile workers, and deterministic.
        vals = np.einsum("pk,kn->pn", coef.astype(dt).reshape(-1, 6), self.mono)
        vals = vals.reshape(n, 2, -1)
        disc, b = vals[:, 0], vals[:, 1]
        dist = self.dist[sphere]
        c = ((dist - r) * (dist + r)).astype(dt)[:, None]

        hit = disc >= 0
        root = np.sqrt(np.maximum(disc, 0))
        starts = np.flatnonzero(np.r_[True, pair_tile[1:] != pair_tile[:-1]])
        if fast:
            root -= b  # q = √Δ - b > 0 for every hit
            with np.errstate(divide="ignore"):
                t = np.divide(c, root, out=root)
            np.copyto(t, np.inf, where=~hit)
        else:
            a = np.einsum("pk,kn->pn", a_coef.astype(dt), self.mono)
            q = -(b + np.copysign(root, b))
            with np.errstate(divide="ignore", invalid="ignore"):
                t0 = c / q
            t0 = np.where(q == 0, 0, t0)
            t_lo, t_hi = self._bounds(x0, y0, pair_tile)
            t = choose_root(hit, t0, q / a, t_lo, t_hi)
        t_seg, i_seg = self._reduce(t, sphere, starts)
        if fast:
            t_hi = self._bounds(x0, y0, pair_tile[starts])[1]
            beyond = t_seg >= t_hi
            t_seg[beyond] = np.inf
            i_seg[beyond] = NO_HIT
        return t_seg, i_seg, pair_tile[starts]

    @staticmethod
    def _quadratic(p0, pu, pv):
        """Coefficients (P, 6) of |p0 + u·pu + v·pv|² on the monomials 1, u, v, u², uv, v²."""
        out = np.empty((len(p0), 6))
        for k, (x, y, m) in enumerate(
            ((p0, p0, 1), (p0, pu, 2), (p0, pv, 2), (pu, pu, 1), (pu, pv, 2), (pv, pv, 1))
        ):
            out[:, k] = m * (x * y).sum(axis=-1)
        return out

    def _reduce(self, t, sphere, starts):
        """Nearest (t, index) per pixel over each run of pairs: (S, tile pixels) each.

        Runs are ascending in sphere index and mostly short after culling (one pair, often), so
        the k-th pair of every run longer than k is folded in at once for k < LEVEL_RUNS, keeping
        the earlier pair on equal t (the smaller index wins) and tracking only the winning level.
        What is left of longer runs (dense scenes) is reduced in one pass and merged the same way.
        """
        lengths = np.diff(np.r_[starts, len(t)])
        t_seg = t[starts]
        level = np.zeros(t_seg.shape, dtype=np.int32)
        for k in range(1, min(int(lengths.max()), LEVEL_RUNS)):
            seg = np.flatnonzero(lengths > k)
            tk, bt = t[starts[seg] + k], t_seg[seg]
            better = tk < bt
            t_seg[seg] = np.minimum(tk, bt)
            level[seg] = np.where(better, np.int32(k), level[seg])
        i_seg = sphere[starts[:, None] + level]
        long = np.flatnonzero(lengths > LEVEL_RUNS)
        if len(long):
            rest = lengths[long] - LEVEL_RUNS
            first = np.cumsum(rest) - rest
            rows = np.repeat(starts[long] + LEVEL_RUNS - first, rest) + np.arange(rest.sum())
            sub_t, sub_i = t[rows], sphere[rows]
            best_t = np.minimum.reduceat(sub_t, first, axis=0)
            seg = np.repeat(np.arange(len(long)), rest)
            cand = np.where(sub_t == best_t[seg], sub_i[:, None], np.iinfo(np.int64).max)
            best_i = np.minimum.reduceat(cand, first, axis=0)
            better = best_t < t_seg[long]  # equal t: the earlier, smaller index stays
            t_seg[long] = np.where(better, best_t, t_seg[long])
            i_seg[long] = np.where(better, best_i, i_seg[long])
        i_seg[~np.isfinite(t_seg)] = NO_HIT
        return t_seg, i_seg

    def _bounds(self, x0, y0, pair_tile):
        """t_min, t_max for the pairs' pixels: scalars, or (P, tile pixels) tables."""
        out = []
        for scalar, table in ((self.t_min, self.tmin_px), (self.t_max, self.tmax_px)):
            if table is None:
                out.append(np.asarray(scalar, dtype=self.dtype))
                continue
            pad = np.pad(table, ((0, TILE_H), (0, TILE_W)), constant_values=np.nan)
            rows = y0[:, None] + self.py
            cols = x0[:, None] + self.px
            out.append(pad[rows, cols][pair_tile])
        return out


class _CandidateBins:
    """Rays binned into tiles of a virtual screen, spheres into the same tiles.

    Each tile's spheres are sorted by ``key``, a lower bound of the distance at which a ray can
    meet the sphere (minus the ray's own ``offset``). Rays test their candidates in rounds of
    growing size, nearest first, and stop once their best hit (or their interval's end) lies
    before the next candidate's bound: no later candidate can be nearer, nor tie.
    """

    def __init__(self, ray_tile, start, items, key, offset):
        self.ray_tile = ray_tile  # (N,) int64 tile of each valid ray, -1 for invalid rays
        self.start = start  # (T + 1,) CSR into items
        self.items = items  # (K,) sphere indices, sorted by key within each tile
        self.key = key  # (K,) float64 distance bound of each item
        self.offset = offset  # (N,) float64 or scalar: subtracted from key for each ray

    @classmethod
    def from_boxes(cls, ray_tile, listed, lo, hi, shape, sphere_key, offset):
        """Build from the tile boxes (lo, hi: first and last tile per axis, (M,) each, see
        core.trace.binning) of the spheres where ``listed`` (M,) bool; sphere_key (M,) is each
        sphere's distance bound: a tile lists its spheres by ascending (key, index)."""
        by_key = key_order(sphere_key)[0]
        sel = by_key[listed[by_key]]
        box = [a[sel] for a in lo], [b[sel] for b in hi]
        items, start = bin_boxes(sel, *box, shape)
        return cls(ray_tile, start, items, sphere_key[items], offset)

    def _run(self, rays, centers, radii, t, index, blocked, workers):
        valid = np.flatnonzero(self.ray_tile >= 0)

        def test(ids, start, count, items):
            for b in blocks(count, PAIR_BLOCK):
                test_candidates(
                    rays,
                    ids[b],
                    start[b],
                    count[b],
                    items,
                    centers,
                    radii,
                    t,
                    index,
                    blocked,
                )

        def work(ids):
            tile = self.ray_tile[ids]
            start = self.start[tile]
            end = self.start[tile + 1]
            offset = self.offset if np.ndim(self.offset) == 0 else self.offset[ids]
            s_max = rays.t_max[ids] * rays.length[ids]
            slack = rounding_slack(rays, ids, centers, radii)
            take = 2
            while len(ids):
                count = np.minimum(end - start, take)
                has = count > 0
                if has.any():
                    test(ids[has], start[has], count[has], self.items)
                start = start + count
                more = start < end
                bound = np.full(len(ids), np.inf)
                bound[more] = self.key[start[more]] - (
                    offset if np.ndim(offset) == 0 else offset[more]
                )
                bound[more] -= slack[more] + 1e-9 * np.abs(bound[more])
                if blocked is not None:
                    done = blocked[ids]
                else:
                    done = t[ids] * rays.length[ids] < bound
                done |= ~more | (bound >= s_max)
                keep = ~done
                ids, start, end, s_max = ids[keep], start[keep], end[keep], s_max[keep]
                slack = slack[keep]
                if np.ndim(offset):
                    offset = offset[keep]
                take *= 2

        run_chunks(work, [valid[s] for s in ray_chunks(len(valid), RAY_CHUNK)], workers)

    def nearest(self, rays, centers, radii, t, index, workers=None):
        self._run(rays, centers, radii, t, index, None, workers)

    def occluded(self, rays, centers, radii, blocked, workers=None):
        self._run(rays, centers, radii, None, None, blocked, workers)


def _screen_grid(u, v, n_rays):
    """A grid of about n_rays / RAYS_PER_TILE cells over the box of points (u, v)."""
    u0, u1, v0, v1 = u.min(), u.max(), v.min(), v.max()
    scale = max(u1 - u0, v1 - v0, np.abs([u0, u1, v0, v1]).max() * 1e-9, 1e-300)
    span_u, span_v = max(u1 - u0, scale * 1e-6), max(v1 - v0, scale * 1e-6)
    n_tiles = max(1, n_rays // RAYS_PER_TILE)
    nx = int(np.clip(np.sqrt(n_tiles * span_u / span_v), 1, 4096))
    ny = int(np.clip(n_tiles // nx, 1, 4096))
    return u0, v0, span_u / nx, span_v / ny, nx, ny


class ParallelBundle(_CandidateBins):
    """Rays along one direction: the plane across it is the virtual screen (2-D grid).

    Or rays whose directions lie within ``half_angle`` of an ``axis`` (a sun with an angle): a
    ray that meets sphere (c, r) has come at most (c·u + r - o·u)·tan(half_angle) off its
    origin's place on the screen, so each sphere's footprint grows by that for the lowest o·u;
    a hit still lies no nearer than c·u - r - o·u along the ray."""

    @classmethod
    def for_rays(cls, rays, centers, radii, axis=None, half_angle: float = 0.0):
        if axis is None:
            d = shared_direction(rays).astype(np.float64)
        else:
            d = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        e1 = cross(d, np.eye(3)[np.argmin(np.abs(d))])
        e1 /= np.linalg.norm(e1)
        e2 = cross(d, e1)
        valid = rays.ok
        o = np.where(valid[:, None], rays.origins, 0).astype(np.float64)
        u, v = dot(o, e1), dot(o, e2)
        u0, v0, du, dv, nx, ny = _screen_grid(u[valid], v[valid], int(valid.sum()))
        ix = np.clip(np.floor((u - u0) / du), 0, nx - 1).astype(np.int64)
        iy = np.clip(np.floor((v - v0) / dv), 0, ny - 1).astype(np.int64)
        ray_tile = np.where(valid, iy * nx + ix, -1)

        c = centers.astype(np.float64)
        r = radii.astype(np.float64)
        scale = max(nx * du, ny * dv, np.abs(c).max(), np.abs(o[valid]).max())
        reach = r * (1 + PAD) + PAD * scale
        drift = 0.0
        if half_angle > 0:  # the rays' lateral drift until they pass each sphere
            low = float(dot(o[valid], d).min())
            slope = np.tan(min(half_angle * (1 + PAD), np.pi / 2 - 1e-6))
            drift = np.maximum(dot(c, d) + reach - low, 0.0) * slope * (1 + PAD)
        cu, cv = dot(c, e1), dot(c, e2)
        grown = reach + drift
        x0, x1, ok_x = cell_range(cu - grown, cu + grown, u0, du, nx)
        y0, y1, ok_y = cell_range(cv - grown, cv + grown, v0, dv, ny)
        # Along the ray, sphere j starts no nearer than c·d - r - o·d.
        depth = dot(c, d) - reach
        offset = np.where(valid, dot(o, d), 0.0)
        return cls.from_boxes(ray_tile, ok_x & ok_y, (x0, y0), (x1, y1), (nx, ny), depth, offset)
