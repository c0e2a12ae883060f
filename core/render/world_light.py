"""The world as a light: a uniform environment lighting Lambert surfaces, and the AO fraction.

A uniform world of radiance L (the World's colour × strength, W/(m²·sr) per channel) seen by a
Lambert surface of albedo ρ returns
    L_out = ρ · L · F,   F = ∫ V(ω) cos θ dω / π,
the unoccluded fraction of the cosine-weighted hemisphere (V(ω) = 0 where a ray from the point
along ω meets any surface). That is what Cycles renders at Max Bounces 0: its BSDF-sampled rays
that reach the world add its light, those stopped by the next surface add nothing.

F is estimated from cosine-weighted directions (``core.lights.cosine_hemisphere``), stratified
and Cranley-Patterson rotated per point by a hash of its global sample key, so results do not
depend on tiles or threads. The rays start at the point lifted along its normal (as the shadow
rays of core.render.shading) and may be cut at a distance: unbounded for the world light, the
World's AO distance for Blender's AO pass (which holds F within that distance).
"""

from __future__ import annotations

import numpy as np

from .. import lights as lt
from ..backends.protocol import occluders
from ..scene import RenderSettings, World
from .sampling import hash_uniform, rotated, stratified

#: Sample streams: the world light's directions and the AO pass's are independent.
WORLD_STREAM = 997
AO_STREAM = 999


def world_radiance(world: World) -> np.ndarray:
    """(3,) the world's uniform radiance: colour × strength."""
    return np.asarray(world.color, np.float64) * world.strength


def lights_surfaces(world: World, settings: RenderSettings) -> bool:
    """Whether the world lights surfaces: world samples asked for and a world that is not
    black."""
    return settings.world_samples > 0 and bool(np.any(world_radiance(world) > 0))


def unoccluded_fraction(
    backend, points, normals, lift, keys, count, seed, stream, distance=np.inf, workers=1
) -> np.ndarray:
    """(N,) fraction F of ``count`` cosine-weighted directions from points (N, 3) with unit
    normals (N, 3) along which nothing in ``backend`` (a core.backends.protocol.Backend) lies within
    ``distance``. lift (N,): how far the rays start off the surface along the normal; keys (N,)
    integer sample keys seeding each point's directions; seed and stream pick the sample set."""
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    if len(p) == 0:
        return np.zeros(0)
    base = stratified(count, seed * 1000003 + stream)
    shift = hash_uniform(keys, stream=seed * 7 + stream)
    blockers = occluders(backend, p, None, distance)
    basis = lt.orthonormal_basis(n)
    origins = p + n * np.asarray(lift, np.float64)[:, None]
    t_min, t_max = np.zeros(len(p)), np.full(len(p), distance)
    free = np.zeros(len(p))
    for k in range(count):
        u = rotated(base[k : k + 1], shift)[:, 0]  # (N, 2): one stratum per point
        d = lt.cosine_hemisphere(n, u, basis)
        free += ~blockers.occluded(origins, d, t_min, t_max, workers=workers)
    return free / count


def world_lighting(
    backend, world: World, settings: RenderSettings, points, normals, albedo, lift, keys, workers=1
) -> np.ndarray:
    """(N, 3) radiance ρ · L · F that a uniform ``world`` sends back from Lambert points (N, 3)
    with unit normals (N, 3) and albedo (N, 3), F from settings.world_samples directions per
    point, unbounded (see unoccluded_fraction for lift and keys)."""
    radiance = world_radiance(world)
    fraction = unoccluded_fraction(
        backend,
        points,
        normals,
        lift,
        keys,
        settings.world_samples,
        settings.seed,
        WORLD_STREAM,
        workers=workers,
    )
    out = np.asarray(albedo, np.float64) * fraction[:, None]
    for k in range(3):
        out[:, k] *= radiance[k]
    return out


def ambient_occlusion(backend, settings: RenderSettings, points, normals, lift, keys, workers=1):
    """(N,) Blender's AO pass value at points (N, 3) with unit normals (N, 3): the unoccluded
    fraction within settings.ao_distance, from settings.ao_samples directions per point."""
    return unoccluded_fraction(
        backend,
        points,
        normals,
        lift,
        keys,
        settings.ao_samples,
        settings.seed,
        AO_STREAM,
        settings.ao_distance,
        workers,
    )
