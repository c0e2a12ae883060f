"""Public ray-sphere queries: nearest hit and occlusion for N rays against M spheres.

``intersect_spheres`` and ``occluded_spheres`` validate their inputs, measure the directions
(t stays in the caller's units), then pick a strategy:

* ``"point"``: every ray starts at one point (camera rays, or shadow rays traced from a point
  light) - spheres are binned by their footprint on a cube map around that point, and each ray
  tests its cell's spheres nearest first (core.cubemap); ``from_point`` reuses a prebuilt map;
* ``"parallel"``: every ray has the same direction (orthographic camera, sun shadows) - spheres
  are binned by their footprint on the plane perpendicular to it (core.bundle);
* ``"grid"``: anything else - a uniform grid over the spheres, traversed by all rays at once
  (core.accel);
* ``"brute"``: every ray against every sphere, in bounded chunks; the reference.

All strategies evaluate the same per-pair arithmetic (core.roots.nearest_root) and the same tie
rule, so "grid" and "point" return exactly what "brute" returns. Memory: besides the (N,) outputs
and the (N,) direction lengths and validity, the "grid", "parallel" and "brute" strategies hold an
(N, 3) copy of the unit directions ("point" divides per step); each worker holds O(chunk)
temporaries, independent of N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .nearest import NO_HIT
from .parallel import CACHE_RAYS, ray_chunks, run_chunks
from .roots import nearest_root, norm3, safe_range
from .spheres import as_interval, as_points, float_dtype, valid_rays, validate_spheres

METHODS = ("auto", "brute", "grid", "point", "parallel")
BRUTE_PAIRS = 1 << 18  # ray-sphere pairs one brute-force block evaluates at once
SMALL_SCENE = 16  # at most this many spheres: brute force is the fastest path


@dataclass
class RaySet:
    """Validated rays: directions plus their lengths; unit directions on demand.

    origins (N, 3), directions (N, 3), length (N,), t_min (N,), t_max (N,) in one float dtype
    (t_min / t_max may be read-only broadcasts of a scalar); ok (N,) bool marks rays that can hit
    anything (finite origin, finite non-zero direction, non-empty interval); length is 1 where
    not ok. ``unit`` (N, 3) = directions / length (0 where not ok) is computed on first use:
    strategies that work in cache-sized steps divide per step instead (the same numbers).
    """

    origins: np.ndarray
    directions: np.ndarray
    length: np.ndarray
    t_min: np.ndarray
    t_max: np.ndarray
    ok: np.ndarray
    scaled: bool = False  # the data leave core.roots.safe_range: use the scaled formulas
    _shared: dict = field(default_factory=dict, repr=False)  # cached unit / bundle detection

    def __len__(self) -> int:
        return len(self.origins)

    @property
    def unit(self) -> np.ndarray:
        if "unit" not in self._shared:
            unit = np.empty_like(self.directions)
            for part in ray_chunks(len(unit), CACHE_RAYS):
                np.divide(self.directions[part], self.length[part, None], out=unit[part])
                unit[part][~self.ok[part]] = 0
            self._shared["unit"] = unit
        return self._shared["unit"]

    def starts_behind(self) -> bool:
        """Whether some valid ray has t_min < 0."""
        if self.t_min.strides == (0,):  # a scalar bound
            return len(self) > 0 and bool(self.t_min[0] < 0) and bool(self.ok.any())
        return bool((self.t_min[self.ok] < 0).any())

    def subset(self, ids) -> RaySet:
        """The rays ids, as a RaySet of their own."""
        arrays = (self.origins, self.directions, self.length, self.t_min, self.t_max, self.ok)
        return RaySet(*(a[ids] for a in arrays), scaled=self.scaled)


def prepare(origins, directions, centers, radii, t_min, t_max, *, sphere_extent=None, workers=1):
    """Validate and convert the public arguments; returns (RaySet, centers, radii); the rays'
    lengths are measured on ``workers`` threads.
    sphere_extent: for spheres validated before (float arrays), their (smallest radius, largest
    |centre coordinate| + largest radius); they are not checked again."""
    dtype = float_dtype(origins, directions, centers, radii)  # t bounds follow the data
    origins = as_points("origins", origins, dtype)
    directions = as_points("directions", directions, dtype)
    if directions.shape != origins.shape:
        raise ValueError(
            f"directions must have the same shape as origins {origins.shape}; "
            f"got {directions.shape}"
        )
    if sphere_extent is not None:
        centers, radii = centers.astype(dtype, copy=False), radii.astype(dtype, copy=False)
    else:
        centers, radii = validate_spheres(centers, radii, dtype)
    n = len(origins)
    t_min = as_interval("t_min", t_min, n, dtype)
    t_max = as_interval("t_max", t_max, n, dtype)
    length, ok, common = direction_lengths(origins, directions, t_min, t_max, workers)
    r_lo, big = safe_range(dtype)
    if len(centers) and ok.any():
        if common is not None:
            reach = float(np.abs(common).max())
        else:
            o = origins if ok.all() else origins[ok]
            reach = max(float(o.max()), -float(o.min()))
        r_min, extent = sphere_extent or (radii.min(), np.abs(centers).max() + radii.max())
        scaled = r_min < r_lo or extent + reach > big
    else:
        scaled = False
    rays = RaySet(origins, directions, length, t_min, t_max, ok, bool(scaled))
    if common is not None:  # found on the way: the rays' one origin (core.bundle.shared_origin)
        rays._shared["origin"] = common
    return rays, centers, radii


def direction_lengths(origins, directions, t_min, t_max, workers=None):
    """(length (N,), ok (N,), common): the directions' lengths and which rays can hit anything
    (finite origin, finite non-zero direction, non-empty interval); length is 1 where not ok;
    common: the one origin (3,) of all rays when they are all ok and share it, else None (no
    such origin, or not known: core.bundle.shared_origin looks). Computed in cache-sized steps
    (on ``workers`` threads), straight into the outputs."""
    n = len(directions)
    length = np.empty(n, dtype=directions.dtype)
    ok = np.empty(n, dtype=bool)
    r_lo, big = safe_range(directions.dtype)
    scalar_bounds = t_min.strides == (0,) and t_max.strides == (0,) and n > 0
    # One scalar interval for all rays (read-only broadcasts): checked once.
    all_in = scalar_bounds and bool(t_min[0] < t_max[0] and not np.isnan(t_min[0]))
    plain_low = r_lo * np.sqrt(3.0)  # |d| above it: its largest component is >= r_lo
    first = origins[0].copy() if n else None
    first_finite = n > 0 and bool(np.isfinite(first).all())
    # first, repeated over a step's flat (contiguous) origins: a compare without broadcasting
    # over rows of 3 (numpy's slow case)
    one_row = n > 1 and origins.strides[0] == 0  # a broadcast of one point
    tiled = np.tile(first, min(n, CACHE_RAYS)) if first_finite and not one_row else None
    shares = []  # per step: True when every ray is ok and starts at ``first``

    def step(part: slice) -> None:
        d = directions[part]
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        with np.errstate(over="ignore", invalid="ignore"):
            l = length[part]  # computed in place: (dx² + dy²) + dz², then the root
            np.multiply(dx, dx, out=l)
            l += dy * dy
            l += dz * dz
            np.sqrt(l, out=l)
            if all_in and l.min() > plain_low and l.max() < big:
                if one_row or not first_finite:
                    same = first_finite
                else:
                    flat = origins[part].reshape(-1)
                    same = bool((flat == tiled[: len(flat)]).all())
                if same or np.isfinite(origins[part].sum()):
                    # the common case, decided per step: every ray valid, squares safe
                    ok[part] = True
                    shares.append(same)
                    return
            shares.append(False)
            good = valid_rays(origins[part], d) & (t_min[part] < t_max[part])
            good &= ~np.isnan(t_min[part])
            # A direction whose largest component is out of the safe range gets scaled norms.
            mag = np.maximum(np.maximum(np.abs(dx), np.abs(dy)), np.abs(dz))
            unsafe = good & ((mag > big) | (mag < r_lo))
            if unsafe.any():
                l = np.where(unsafe, norm3(dx, dy, dz), l)
            good &= np.isfinite(l) & (l > 0)
            length[part] = np.where(good, l, 1)
            ok[part] = good

    run_chunks(step, ray_chunks(n, CACHE_RAYS), workers)
    return length, ok, first if shares and all(shares) else None


def intersect_spheres(
    origins,
    directions,
    centers,
    radii,
    t_min=0.0,
    t_max=np.inf,
    *,
    workers=None,
    method="auto",
):
    """Nearest sphere hit of each ray.

    origins, directions: (N, 3); directions need not be unit length. centers: (M, 3); radii: (M,).
    t_min, t_max: scalars or (N,) arrays; a hit counts when t_min < t < t_max.
    Returns ``(t, index)``: t (N,) in the common floating dtype of the inputs (float32 only if all
    are float32, otherwise float64; computed in that precision), in units of the given direction
    (hit point = o + t·d), inf for a miss; index (N,) int64, -1 for a miss. On equal t the smaller
    sphere index wins. Rays with a non-finite origin or a zero or non-finite direction miss.
    Raises ValueError for wrong shapes and for spheres with a non-finite centre or radius <= 0.
    workers: threads (None: all cores); the result is identical for any number.
    method: "auto" or a strategy named in the module docstring.
    """
    rays, centers, radii = prepare(
        origins, directions, centers, radii, t_min, t_max, workers=workers
    )
    return _answer(
        rays, centers, radii, lambda r: strategy(r, centers, radii, method), False, workers
    )


def occluded_spheres(
    origins,
    directions,
    centers,
    radii,
    t_min=0.0,
    t_max=np.inf,
    *,
    workers=None,
    method="auto",
):
    """Whether each ray hits any sphere with t_min < t < t_max: bool (N,).

    Arguments and validation as in ``intersect_spheres``. The answer equals
    ``intersect_spheres(...)[1] >= 0``; strategies may stop early for a ray once it is blocked.
    """
    rays, centers, radii = prepare(
        origins, directions, centers, radii, t_min, t_max, workers=workers
    )
    return _answer(
        rays, centers, radii, lambda r: strategy(r, centers, radii, method), True, workers
    )


def _answer(rays: RaySet, centers, radii, plan, occlusion: bool, workers):
    """Run the strategy ``plan(rays)`` (None: the usual one) on prepared rays → blocked (N,)
    (occlusion) or (t (N,), index (N,)) of every query function here."""
    n = len(rays)
    if occlusion:
        blocked = np.zeros(n, dtype=bool)
    else:
        t = np.full(n, np.inf, dtype=rays.origins.dtype)
        index = np.full(n, NO_HIT, dtype=np.int64)
    if n and len(centers) and rays.ok.any():
        # inf/NaN in the bookkeeping (rays that miss, scenes near the float limits) is handled
        # by design; numpy's warnings about it would only be noise for the caller.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            chosen = plan(rays)
            if chosen is None:
                chosen = strategy(rays, centers, radii, "auto")
            if occlusion:
                chosen.occluded(rays, centers, radii, blocked, workers)
            else:
                chosen.nearest(rays, centers, radii, t, index, workers)
    return blocked if occlusion else (t, index)


def from_point(
    cubemap, origins, directions, t_min=0.0, t_max=np.inf, *, occlusion, workers=None, same=False
):
    """``intersect_spheres`` (occlusion False: (t, index)) or ``occluded_spheres`` (True:
    blocked) against the spheres of a prebuilt core.cubemap.CubeMap, for rays that start at its
    point (or, for a map with ``reach``, within reach of it): the same answers, with the map
    built once and reused (e.g. by every tile of a frame). Rays that do not all start there, or
    have t_min < 0, take the usual strategies. same: the caller has checked that every origin
    equals the map's point (it is not checked again; ignored for maps with reach)."""
    rays, centers, radii = prepare(
        origins,
        directions,
        cubemap.centers,
        cubemap.radii,
        t_min,
        t_max,
        sphere_extent=cubemap.extent,
        workers=workers,
    )
    if same and cubemap.reach == 0:
        rays._shared["origin"] = cubemap.eye.astype(rays.origins.dtype)

    def plan(rays):
        from .bundle import shared_origin

        if cubemap.reach == 0:
            eye = shared_origin(rays)
            usable = eye is not None and np.array_equal(eye, cubemap.eye)
        else:  # a map for rays from a ball around its point
            usable = cubemap.holds_origins(rays.origins, rays.ok)
        return cubemap if usable and not rays.starts_behind() else None

    return _answer(rays, centers, radii, plan, occlusion, workers)


def from_cone(
    origins, directions, centers, radii, t_min, t_max, axis, half_angle, *, occlusion, workers=None
):
    """``intersect_spheres`` (occlusion False) or ``occluded_spheres`` (True) for rays whose
    directions all lie within ``half_angle`` (radians, < π/2) of ``axis`` (3,) (shadow rays
    towards a sun with an angle): the same answers, through a parallel bundle whose footprints
    grow by the rays' possible drift (core.bundle.ParallelBundle). Rays outside the cone, or
    with t_min < 0, take the usual strategies."""
    rays, centers, radii = prepare(
        origins, directions, centers, radii, t_min, t_max, workers=workers
    )

    def plan(rays):
        from .bundle import ParallelBundle

        u = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        unit = rays.unit[rays.ok]
        cos = unit[:, 0] * u[0] + unit[:, 1] * u[1] + unit[:, 2] * u[2]
        inside = 0 <= half_angle < np.pi / 2 and bool((cos >= np.cos(half_angle)).all())
        if inside and not rays.starts_behind():
            return ParallelBundle.for_rays(rays, centers, radii, u, half_angle)
        return None

    return _answer(rays, centers, radii, plan, occlusion, workers)


def strategy(rays: RaySet, centers, radii, method: str):
    """The strategy object for ``method`` ("auto" inspects the rays)."""
    from . import accel, bundle, cubemap

    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    if method == "auto":
        if len(centers) <= SMALL_SCENE:
            method = "brute"
        elif bundle.shared_origin(rays) is not None:
            method = "point"
        elif bundle.shared_direction(rays) is not None:
            method = "parallel"
        else:
            method = "grid"
    if method == "brute":
        return BruteForce()
    if method == "grid":
        return accel.Grid.build(centers, radii)
    if method == "point":
        if bundle.shared_origin(rays) is None:
            raise ValueError('method="point" needs rays that all start at one point')
        if rays.starts_behind():  # the cube map only sees ahead of the point
            return accel.Grid.build(centers, radii)
        return cubemap.CubeMap.for_rays(rays, centers, radii)
    if bundle.shared_direction(rays) is None:
        raise ValueError('method="parallel" needs rays that all have one direction')
    return bundle.ParallelBundle.for_rays(rays, centers, radii)


class BruteForce:
    """Every ray against every sphere, in blocks of at most BRUTE_PAIRS pairs."""

    def nearest(self, rays, centers, radii, t, index, workers=None):
        m = len(centers)
        ray_block = max(1, BRUTE_PAIRS // m)
        sphere_block = min(m, BRUTE_PAIRS)

        def work(rs: slice):
            best_t = t[rs]
            best_i = index[rs]
            for s0 in range(0, m, sphere_block):
                ss = slice(s0, min(s0 + sphere_block, m))
                tt = pair_matrix(rays, rs, centers[ss], radii[ss])
                j = np.argmin(tt, axis=1)
                tj = tt[np.arange(len(j)), j]
                better = tj < best_t  # earlier blocks hold smaller indices: strict keeps ties
                best_t[better] = tj[better]
                best_i[better] = j[better] + s0

        run_chunks(work, ray_chunks(len(rays), ray_block), workers)

    def occluded(self, rays, centers, radii, blocked, workers=None):
        m = len(centers)
        ray_block = max(1, BRUTE_PAIRS // m)
        sphere_block = min(m, BRUTE_PAIRS)

        def work(rs: slice):
            out = blocked[rs]
            for s0 in range(0, m, sphere_block):
                ss = slice(s0, min(s0 + sphere_block, m))
                out |= np.isfinite(pair_matrix(rays, rs, centers[ss], radii[ss])).any(axis=1)
                if out.all():
                    break

        run_chunks(work, ray_chunks(len(rays), ray_block), workers)


def pair_matrix(rays: RaySet, rs: slice, centers, radii):
    """t (K, m) of rays[rs] against every sphere given; inf where missed or the ray is invalid."""
    f = rays.origins[rs, None, :] - centers[None, :, :]
    t = nearest_root(
        f,
        rays.unit[rs, None, :],
        radii[None, :],
        rays.length[rs, None],
        rays.t_min[rs, None],
        rays.t_max[rs, None],
        rays.scaled,
    )
    t[~rays.ok[rs]] = np.inf
    return t
