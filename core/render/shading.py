"""Lights × BSDF: direct lighting of surfaces, with shadows, and the false-colour modes.

Radiance towards the camera of a hit with BSDF f (core.render.bsdf.SurfaceBsdf):
    L = Σ_lights color·power · mean_s(f(ω_s) · w_s · V_s)  + world light
with the light sample directions ω and weights w of core.lights (w holds cos θ), V the
visibility of the sample (shadow ray), and the world's light from core.render.world_light. For
Lambert surfaces of albedo ρ, f = ρ/π factors out of the sum (the fast path). This is what
Cycles computes with max bounces 0 (direct light only) and converges to.

Shadows, without acne or leaks (DESIGN.md): spheres and ellipsoids are convex, so a point whose
normal faces the light cannot be shadowed by its own primitive. Shadow rays therefore start (or
end) at the hit point moved along its normal by a tiny bound on the rounding error,
    offset = ε · (scale + |light position|),  scale = |centre| + radius of the hit primitive,
ε = the backend's declared ``Capabilities.shadow_epsilon`` (2⁻⁴⁰ for the float64 analytic
backend), beyond which the own surface is never re-hit, at any angle and any scale; only
occluders closer than ``offset`` (≈1e-12 relative) to the surface are missed.
Shadow rays towards a point or spot light of radius 0 are traced FROM the light (one shared
origin, t in (0, 1)); towards a sun of angle 0 along one shared direction. Rays towards a light
with extent are traced from its sample to the lifted point, like a point light's. What can block
them is the backend's business (core.backends.protocol.occluders: culling, cube maps, points that
nothing can shade). Lights with extent use ``settings.light_samples`` stratified samples per shading
point, Cranley-Patterson rotated per point by a hash of its key (deterministic, and independent
of tiling and threads).
"""

from __future__ import annotations

import numpy as np

from .. import lights as lt
from ..backends.protocol import occluders
from ..materials import Materials
from ..scene import RenderSettings, Scene
from .bsdf import SurfaceBsdf
from .sampling import hash_uniform, rotated, splitmix64, stratified
from .world_light import lights_surfaces, world_lighting


def shadow_offset(scale, light_position, epsilon) -> np.ndarray:
    """(N,) distance to move shadow-ray ends off the surface along the normal: epsilon × (scale +
    |light_position|) (light_position None: a light at infinity). Backends computing in lower
    precision declare a larger ``shadow_epsilon``."""
    extra = 0.0 if light_position is None else float(np.linalg.norm(light_position))
    return epsilon * (np.asarray(scale, dtype=np.float64) + extra) + 1e-300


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
    bsdf: SurfaceBsdf | None = None,
) -> np.ndarray:
    """Outgoing radiance (N, 3) of points (N, 3) with unit normals (N, 3) facing the viewer and
    BSDF ``bsdf`` (a core.render.bsdf.SurfaceBsdf of these points; None: Lambert of albedo
    (N, 3)), error scale (N,) (see module docstring) and integer keys (N,) seeding their samples
    (None will do when no light has extent and the world lights nothing: nothing is sampled),
    traced against ``backend`` (a core.backends.protocol.Backend). receivers: the backend's
    primitive (N,) under each point (camera hits), if known: shadow rays to points that nothing
    can shade are then skipped. Emission is not included (``bsdf.emission``)."""
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    radiance = np.zeros((len(p), 3))
    if len(p) == 0:
        return radiance
    if bsdf is None:
        bsdf = SurfaceBsdf(Materials.default(), np.zeros(len(p), np.int64), albedo, n, None)
    shade = None if bsdf.lambert else bsdf  # Lambert: f = albedo/π factors out of the sums
    epsilon = backend.capabilities.shadow_epsilon
    for index, light in enumerate(scene.lights):
        blockers = None  # no shadow rays
        if settings.shadows and light.cast_shadow:
            blockers = occluders(backend, p, light)
        if lt.is_delta(light):
            s = lt.sample(light, p, n)
            irr = s.weight * visible_delta(
                blockers, light, s, p, n, scale, epsilon, workers, receivers
            )
            if shade is not None:
                irr = shade.reflectance(s.direction) * irr[:, None]
        else:
            irr = soft_irradiance(
                blockers, light, index, settings, p, n, scale, epsilon, keys, workers, shade
            )
        for k, power in enumerate(lt.radiant_scale(light)):  # columns: no (K, 1) broadcasts
            radiance[:, k] += (irr if shade is None else irr[:, k]) * power
    if shade is None:
        radiance *= bsdf.albedo / np.pi
    if lights_surfaces(scene.world, settings):
        lift = shadow_offset(scale, None, epsilon)
        radiance += world_lighting(backend, scene.world, settings, p, bsdf, lift, keys, workers)
    return radiance


def visible_delta(blockers, light, s, p, n, scale, epsilon, workers, receivers=None):
    """(N,) visibility 0/1 of a delta light's single sample ``s`` at points p (N, 3) with
    normals n (N, 3). blockers: the light's core.backends.protocol.Occluders, None without shadows;
    epsilon: the backend's shadow_epsilon; receivers (N,): the primitive under each point, or
    None (see direct_lighting)."""
    vis = (s.weight > 0).astype(np.float64)
    if blockers is None:
        return vis
    free = blockers.unshadowed(receivers)
    lit = np.flatnonzero(s.weight > 0 if free is None else (s.weight > 0) & ~free)
    if len(lit) == 0:
        return vis
    if s.position is not None:  # point / spot: trace from the light to the lifted point
        pos = light.position
        off = shadow_offset(scale, pos, epsilon)
        directions = lifted(p, n, off, lit, pos)  # light -> p + off·n
        origins = np.broadcast_to(np.asarray(pos, np.float64), directions.shape)  # no copies
        t_min, t_max = 0.0, 1.0
    else:  # sun: one shared direction
        origins = lifted(p, n, shadow_offset(scale, None, epsilon), lit)
        directions = np.broadcast_to(s.direction[0], origins.shape)
        t_min, t_max = np.zeros(len(lit)), np.full(len(lit), np.inf)
    blocked = blockers.occluded(origins, directions, t_min, t_max, workers=workers)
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


def soft_irradiance(
    blockers, light, index, settings, p, n, scale, epsilon, keys, workers, bsdf=None
):
    """The mean over settings.light_samples samples of w·V for a light with extent: (N,), or,
    with a ``bsdf`` (core.render.bsdf.SurfaceBsdf), of f(ω)·w·V (N, 3). blockers: its
    core.backends.protocol.Occluders, None without shadows; epsilon: the backend's
    shadow_epsilon."""
    count = settings.light_samples
    base = stratified(count, settings.seed * 1000003 + index)
    shift = hash_uniform(keys, stream=settings.seed * 7 + 1 + index)
    total = np.zeros(len(p)) if bsdf is None else np.zeros((len(p), 3))
    distant = lt.is_distant(light)
    extra = None if distant else light.position
    lift = p + n * shadow_offset(scale, extra, epsilon)[:, None]
    for k in range(count):
        s = lt.sample(light, p, n, rotated(base[k : k + 1], shift)[:, 0])
        w = s.weight
        if blockers is not None:
            lit = np.flatnonzero(w > 0)
            if len(lit):
                if distant:  # from the lifted point along the sample's direction
                    o = lift[lit]
                    d = s.direction[lit]
                    hi = np.inf
                else:  # from the light's sample to the lifted point
                    o = s.position[lit]
                    d = lift[lit] - o
                    hi = 1.0
                blocked = blockers.occluded(o, d, 0.0, hi, workers=workers)
                w = w.copy()
                w[lit[blocked]] = 0.0
        total += w if bsdf is None else bsdf.reflectance(s.direction) * w[:, None]
    return total / count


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
