"""Direct lighting of Lambert surfaces, with shadows, and the false-colour shading modes.

Radiance towards the camera of a hit with albedo ρ (linear RGB base colour):
    L = ρ/π · Σ_lights color·power · mean_s(w_s · V_s)  (+ ρ · world · AO, when enabled)
with the light sample weights w of core.lights and V the visibility of the sample (shadow ray).
This is what Cycles computes with max bounces 0 (direct light only) and converges to.

Shadows, without acne or leaks (DESIGN.md): spheres and ellipsoids are convex, so a point whose
normal faces the light cannot be shadowed by its own primitive. Shadow rays therefore start (or
end) at the hit point moved along its normal by a tiny bound on the rounding error,
    offset = ε · (scale + |light position|),  scale = |centre| + radius of the hit primitive,
ε = the backend's ``shadow_epsilon`` (2⁻⁴⁰ for the float64 analytic backend),
beyond which the own surface is never re-hit, at any angle and any scale; only occluders closer
than ``offset`` (≈1e-12 relative) to the surface are missed.
Shadow rays towards a point or spot light of radius 0 are traced FROM the light (one shared
origin, t in (0, 1)); towards a sun of angle 0 along one shared direction — the coherent bundle
paths of core.intersect; points of spheres that no other sphere can shade from a point or spot
light (core.cubemap.CubeMap.unshadowed) trace none. Lights with extent use
``settings.light_samples`` stratified samples per shading point, Cranley-Patterson rotated per
point by a hash of its key (deterministic, and independent of tiling and threads).

Ambient occlusion (settings.ambient_occlusion, off by default) approximates world lighting: the
world colour × strength as uniform radiance, times the fraction of cosine-weighted rays that are
not blocked within ``ao_distance``. Without it surfaces get no world light.
"""

from __future__ import annotations

import numpy as np

from . import lights as lt
from .products import dot
from .sampling import hash_uniform, rotated, splitmix64, stratified
from .scene import RenderSettings, Scene, SunLight

OFFSET = 2.0**-40  # relative shadow-ray offset for float64 hits (see the module docstring)
UNKNOWN_BACKEND_OFFSET = 2.0**-16  # for backends that do not say (float32-class, e.g. embree)


def shadow_offset(scale, light_position=None, epsilon=OFFSET) -> np.ndarray:
    """(N,) distance to move shadow-ray ends off the surface along the normal: epsilon × (scale +
    |light_position|). Backends computing in lower precision set a larger ``shadow_epsilon``."""
    extra = 0.0 if light_position is None else float(np.linalg.norm(light_position))
    return epsilon * (np.asarray(scale, dtype=np.float64) + extra) + 1e-300


def epsilon_of(backend) -> float:
    """The backend's relative shadow-ray offset: its ``shadow_epsilon``, else 2⁻¹⁶ (safe for
    float32 geometry such as embree's)."""
    return float(getattr(backend, "shadow_epsilon", UNKNOWN_BACKEND_OFFSET))


def light_extent(light) -> float:
    """How far the samples of a point, spot or area light lie from its position at most: its
    radius, or half its rectangle's diagonal."""
    if isinstance(light, lt.AreaLight):
        _, len_u, _, len_v, _ = lt.area_extent(light)
        return 0.5 * float(np.hypot(len_u, len_v))
    return float(light.radius)


def shadow_ball(light):
    """(position (3,), reach) of the ball that holds every sample of a point, spot or area light
    (reach 0 for a point or spot light without size): their shadow rays are traced from the
    light, and start within reach of its position. None for a sun."""
    if isinstance(light, SunLight):
        return None
    extent = light_extent(light)
    if extent == 0:
        return light.position, 0.0
    position = np.asarray(light.position, np.float64)
    # widened past the samples' rounding (they lie on or inside the light)
    return position, extent * (1 + 1e-6) + 1e-12 * (float(np.abs(position).max()) + extent)


def shadow_candidates(backend, light, points, distance=None):
    """A restricted view of an analytic backend holding only the spheres that can block rays
    from ``points`` (N, 3) to ``light`` (or, with ``light`` None, rays shorter than ``distance``
    from them: ambient occlusion); ``backend`` itself when it cannot be restricted or culling is
    not possible (a sun with an angle). Conservative: the rays lie in a capsule around the segment
    (or half-line) from the points' bounding ball to the light, with the radius of the larger of
    the ball and the light."""
    if not callable(getattr(backend, "restricted", None)) or backend.active is not None:
        return backend
    from_light = light is not None and not isinstance(light, SunLight)
    if from_light and getattr(backend, "point_maps", False):
        return backend  # its shadow rays start at (or near) the light: a kept cube map culls
    centers, radii = backend.spheres.centers, backend.spheres.radii
    if len(centers) == 0 or len(points) == 0:
        return backend
    q = points.mean(axis=0)
    rho = float(np.sqrt(np.max(np.einsum("ij,ij->i", points - q, points - q))))
    slack = 1e-7 * (float(np.abs(q).max()) + rho) + 1e-300
    f = centers - q
    if light is None:  # a ball around the points
        keep = np.einsum("ij,ij->i", f, f) < (radii + rho + distance + slack) ** 2
        return backend.restricted(np.flatnonzero(keep))
    if isinstance(light, SunLight):
        if light.angle > 0:
            return backend
        u = -light.direction  # towards the sun
        s = np.maximum(dot(f, u), 0.0)  # half-line from q towards the sun
        radius = rho
    else:
        extent = light_extent(light)
        axis = light.position - q
        length2 = float(axis @ axis)
        if length2 == 0:
            return backend
        s = np.clip(dot(f, axis) / length2, 0.0, 1.0)
        u = axis
        radius = max(rho, extent)
        slack += 1e-7 * float(np.abs(light.position).max())
    closest = f - s[:, None] * u
    keep = np.einsum("ij,ij->i", closest, closest) < (radii + radius + slack) ** 2
    return backend.restricted(np.flatnonzero(keep))


def direct_lighting(
    backend,
    scene: Scene,
    settings: RenderSettings,
    points,
    normals,
    albedo,
    scale,
    keys,
    workers=1,
    receivers=None,
) -> np.ndarray:
    """Outgoing radiance (N, 3) of Lambert points (N, 3) with unit normals (N, 3), albedo (N, 3),
    error scale (N,) (see module docstring) and integer keys (N,) seeding their samples (None
    will do when no light has extent and ambient occlusion is off: nothing is sampled).
    receivers: the backend's primitive (N,) under each point (camera hits), if known: shadow
    rays to points of spheres that nothing can shade are then skipped."""
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    radiance = np.zeros((len(p), 3))
    if len(p) == 0:
        return radiance
    for index, light in enumerate(scene.lights):
        shadows = settings.shadows and light.cast_shadow
        blockers = shadow_candidates(backend, light, p) if shadows else backend
        if lt.is_delta(light):
            s = lt.sample(light, p, n)
            irr = s.weight * visible_delta(
                blockers, light, s, p, n, scale, shadows, workers, receivers
            )
        else:
            irr = soft_irradiance(
                blockers, light, index, settings, p, n, scale, keys, shadows, workers
            )
        for k, power in enumerate(lt.radiant_scale(light)):  # columns: no (K, 1) broadcasts
            radiance[:, k] += irr * power
    radiance *= np.asarray(albedo, dtype=np.float64) / np.pi
    if settings.ambient_occlusion:
        world = scene.world.color * scene.world.strength
        if np.any(world > 0):
            blockers = shadow_candidates(backend, None, p, settings.ao_distance)
            ao = ambient_occlusion(blockers, settings, p, n, scale, keys, workers)
            radiance += np.asarray(albedo) * world[None, :] * ao[:, None]
    return radiance


def visible_delta(backend, light, s, p, n, scale, shadows, workers, receivers=None):
    """(N,) visibility 0/1 of a delta light's single sample. receivers (N,): the primitive under
    each point, or None (see direct_lighting)."""
    vis = (s.weight > 0).astype(np.float64)
    if not shadows:
        return vis
    free = unshadowed_points(backend, light, s, receivers)
    lit = np.flatnonzero(s.weight > 0 if free is None else (s.weight > 0) & ~free)
    if len(lit) == 0:
        return vis
    if s.position is not None:  # point / spot: trace from the light to the lifted point
        pos = light.position
        off = shadow_offset(scale, pos, epsilon_of(backend))
        directions = lifted(p, n, off, lit, pos)  # light -> p + off·n
        origins = np.broadcast_to(np.asarray(pos, np.float64), directions.shape)  # no copies
        t_min, t_max = 0.0, 1.0
    else:  # sun: one shared direction
        origins = lifted(p, n, shadow_offset(scale, None, epsilon_of(backend)), lit)
        directions = np.broadcast_to(s.direction[0], origins.shape)
        t_min, t_max = np.zeros(len(lit)), np.full(len(lit), np.inf)
    blocked = backend.occluded(origins, directions, t_min, t_max, workers=workers)
    vis[lit[blocked]] = 0.0
    return vis


def lifted(p, n, off, rows, minus=None) -> np.ndarray:
    """(p + off·n - minus)[rows] (K, 3) of points p (N, 3), normals n (N, 3), offsets off (N,):
    column by column over all N, then one gather of the rows (several times faster than
    gathering p and n first, and the same bits)."""
    out = np.empty_like(p)
    for k in range(3):
        out[:, k] = n[:, k] * off + p[:, k]
        if minus is not None:
            out[:, k] -= minus[k]
    return np.take(out, rows, axis=0)


def unshadowed_points(backend, light, s, receivers):
    """(N,) bool: points on spheres that no other sphere can shade from a point or spot light
    (core.cubemap.CubeMap.unshadowed of the light's kept map; a sphere never shades its own lit
    points), whose shadow rays need not be traced; None where that is not known (no receivers,
    a sun, no kept maps, ellipsoids in the scene)."""
    if receivers is None or s.position is None or not getattr(backend, "point_maps", False):
        return None
    if backend.k:
        return None
    return np.take(backend.point_map(light.position).unshadowed(), receivers)


def soft_irradiance(backend, light, index, settings, p, n, scale, keys, shadows, workers):
    """(N,) mean over settings.light_samples samples of w·V for a light with extent."""
    count = settings.light_samples
    base = stratified(count, settings.seed * 1000003 + index)
    shift = hash_uniform(keys, stream=settings.seed * 7 + 1 + index)
    total = np.zeros(len(p))
    finite = not isinstance(light, SunLight)
    extra = light.position if finite else None
    lift = p + n * shadow_offset(scale, extra, epsilon_of(backend))[:, None]
    # Rays towards a finite light are traced from its sample to the lifted point (t in (0, 1)),
    # like a point light's: they all start within the light's ball, whose kept cube map serves
    # them where the backend keeps maps.
    hint = {}
    if finite and getattr(backend, "point_maps", False):
        hint = {"near": shadow_ball(light)}
    elif not finite and getattr(backend, "cone_queries", False):  # a sun with an angle
        hint = {"cone": (-light.direction, 0.5 * light.angle * (1 + 1e-6) + 1e-12)}
    for k in range(count):
        s = lt.sample(light, p, n, rotated(base[k : k + 1], shift)[:, 0])
        w = s.weight
        if shadows:
            lit = np.flatnonzero(w > 0)
            if len(lit):
                if finite:
                    o = s.position[lit]
                    d = lift[lit] - o
                    hi = 1.0
                else:
                    o = lift[lit]
                    d = s.direction[lit]
                    hi = np.inf
                blocked = backend.occluded(o, d, 0.0, hi, workers=workers, **hint)
                w = w.copy()
                w[lit[blocked]] = 0.0
        total += w
    return total / count


def ambient_occlusion(backend, settings, p, n, scale, keys, workers) -> np.ndarray:
    """(N,) fraction of cosine-weighted directions not blocked within settings.ao_distance."""
    count = settings.ao_samples
    base = stratified(count, settings.seed * 1000003 + 999)
    shift = hash_uniform(keys, stream=settings.seed * 7 + 999)
    e1, e2 = lt.orthonormal_basis(n)
    lift = p + n * shadow_offset(scale, None, epsilon_of(backend))[:, None]
    free = np.zeros(len(p))
    for k in range(count):
        u = rotated(base[k : k + 1], shift)[:, 0]  # (N, 2): one stratum per point
        r = np.sqrt(u[:, 0])
        phi = 2 * np.pi * u[:, 1]
        d = (
            e1 * (r * np.cos(phi))[:, None]
            + e2 * (r * np.sin(phi))[:, None]
            + n * np.sqrt(np.maximum(0.0, 1 - u[:, 0]))[:, None]
        )
        blocked = backend.occluded(
            lift, d, np.zeros(len(p)), np.full(len(p), settings.ao_distance), workers=workers
        )
        free += ~blocked
    return free / count


def false_color(mode: str, normals, depth, object_id, depth_range) -> np.ndarray:
    """(N, 3) colours of the non-physical shading modes: NORMAL (n/2 + 1/2), DEPTH (1 at the
    nearest scene depth, 0 at the farthest), INDEX (a stable colour per object id)."""
    if mode == "NORMAL":
        return np.asarray(normals) * 0.5 + 0.5
    if mode == "DEPTH":
        near, far = depth_range
        g = 1.0 - (np.asarray(depth) - near) / max(far - near, 1e-300)
        return np.repeat(np.clip(g, 0, 1)[:, None], 3, axis=1)
    if mode == "INDEX":
        h = splitmix64(np.asarray(object_id).astype(np.uint64))
        rgb = [(h >> np.uint64(8 * i)) & np.uint64(255) for i in range(3)]
        return 0.15 + 0.85 * np.stack(rgb, axis=1).astype(np.float64) / 255.0
    raise ValueError(f"shading must be NORMAL, DEPTH or INDEX here; got {mode!r}")
