"""Validated rays for the sphere queries: the RaySet every strategy takes, and how it is made.

``prepare`` checks and converts the public arguments once and measures the directions (t stays in
the caller's units); ``shared_origin`` / ``shared_direction`` detect the coherent ray sets that
the bundle strategies serve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .roots import norm3, safe_range
from .spheres import as_interval, as_points, float_dtype, valid_rays, validate_spheres
from .threads import CACHE_RAYS, ray_chunks, run_chunks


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
    scaled: bool = False  # the data leave core.trace.roots.safe_range: use the scaled formulas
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
    if common is not None:  # found on the way: the rays' one origin (shared_origin)
        rays._shared["origin"] = common
    return rays, centers, radii


def direction_lengths(origins, directions, t_min, t_max, workers=None):
    """(length (N,), ok (N,), common): the directions' lengths and which rays can hit anything
    (finite origin, finite non-zero direction, non-empty interval); length is 1 where not ok;
    common: the one origin (3,) of all rays when they are all ok and share it, else None (no
    such origin, or not known: shared_origin looks). Computed in cache-sized steps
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


def shared_origin(rays) -> np.ndarray | None:
    """The one origin (3,) every valid ray starts at, or None (kept in the RaySet)."""
    if "origin" not in rays._shared:
        rays._shared["origin"] = shared_row(rays.origins, rays.ok)
    return rays._shared["origin"]


def shared_direction(rays) -> np.ndarray | None:
    """The one unit direction (3,) of every valid ray, or None (kept in the RaySet)."""
    if "direction" not in rays._shared:
        rays._shared["direction"] = shared_row(rays.unit, rays.ok)
    return rays._shared["direction"]


def shared_row(a, ok):
    """a[k] if every row a[ok] equals it, else None (checked in cache-sized steps, stopping at
    the first step that differs)."""
    if not ok.any():
        return None
    first = a[np.argmax(ok)]
    for part in ray_chunks(len(a), CACHE_RAYS):
        rows = a[part]
        same = (rows[:, 0] == first[0]) & (rows[:, 1] == first[1]) & (rows[:, 2] == first[2])
        if not (same | ~ok[part]).all():
            return None
    return first.copy()
