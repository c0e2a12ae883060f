"""Blender's lights in Cycles' units: where a shading point sees each light, and how strongly.

For a shading point p with unit normal n, a light sample gives the unit direction ω towards the
light, the sample's position on the light (or none, for the sun) and a weight w such that the
sample's estimate of the irradiance at p is  E = color · power · w  (W/m²), cos θ = n·ω included;
averaging the weights of the samples estimates the light's full irradiance. A Lambert surface of
albedo ρ then returns radiance ρ/π · E. Conventions, from Cycles' ``scene/light.cpp`` and
``kernel/light/{point,spot,distant,area}.h`` (Blender 4.x / 5.0):

* point / spot, radius 0: intensity power/(4π) W/sr (``eval_fac = invarea/π`` with
  invarea = 1/4; 1 without Normalize), irradiance power·cos θ/(4π d²);
* point / spot with radius r: radiance power/(4π² r²) (invarea = 1/(4π r²)), emitted by a disk of
  radius r facing p (use_soft_falloff, Blender's default) or by the sphere of radius r (sampled
  over the cap p sees; the samples lie ``sample_lift`` off the sphere on p's side, so a sphere
  of the scene emitting as this light never shadows its own samples, core.emitters; points on
  the sphere, within rounding, are outside it and receive nothing from it);
* spot cone: smoothstep((cos φ - cos(spot_size/2)) / ((1 - cos(spot_size/2))·spot_blend)), φ the
  angle between the spot axis (local -Z) and the direction from the light to p (in the light's
  local frame, so a non-uniformly scaled spot has an elliptic cone);
* sun, strength S, angle α: radiance S/(π sin²(α/2)) over a cone of half-angle α/2 around the
  sun's local +Z (the light travels along -Z); α = 0: irradiance S·cos θ;
* a SphereLights (core.emitters' many emissive spheres as one light): each sample picks one
  sphere in proportion to its power and samples it as a sphere light of its own;
* area, power P, area A: one-sided Lambertian emitter of radiance P/(πA) from the local XY
  rectangle / ellipse (size × size_y, scaled by matrix_world) towards local -Z, times the spread
  (soft-box) attenuation. (The kernel source reads ``eval_fac = 0.25·invarea``; the Cycles of
  Blender 4.2 and 5.0 renders 4/π times that — measured in tests/cycles — and we follow it.)
  A = 0 (size 0, or size_y 0 for a rectangle / ellipse) lights nothing: Cycles leaves such a
  light out (``Light::has_contribution``), though one of size 1e-4 lights in full.
Not modelled: custom cutoff distance, light textures / node trees, temperature (fold it into
color), IES profiles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .kernels.light_samples import disk_samples_compiled
from .scene import AreaLight, PointLight, SphereLights, SpotLight, SunLight
from .trace.products import cross

SHELL = 2.0**-20  # points within this relative depth of a sphere light's surface are outside it
SAMPLE_LIFT = 2.0**-36  # a sphere light's samples off its surface, relative to its scale


@dataclass
class LightSample:
    """One sample of a light at N shading points.

    direction (N, 3): unit vector from the point towards the light sample; position (N, 3): the
    sample's point on the light, None for the sun (infinitely far); weight (N,) >= 0 (see the
    module docstring), 0 where the light does not reach the point.
    """

    direction: np.ndarray
    position: np.ndarray | None
    weight: np.ndarray


@dataclass(frozen=True)
class LightKind:
    """How one light type is sampled.

    sample(light, points (N, 3), normals (N, 3), u (N, 2) or None) -> LightSample;
    is_delta(light): True without extent (one exact sample, hard shadows);
    extent(light): how far its samples lie from its position at most (units), None for a light
    at infinity (the sun: no position, its samples are directions).
    """

    sample: Callable
    is_delta: Callable
    extent: Callable | None


def kind(light) -> LightKind:
    """The LightKind of a core.scene light; ValueError for anything else."""
    try:
        return LIGHT_KINDS[type(light)]
    except KeyError:
        raise ValueError(f"not a light: {type(light).__name__}") from None


def is_delta(light) -> bool:
    """True for lights without extent (one exact sample, hard shadows)."""
    return kind(light).is_delta(light)


def is_distant(light) -> bool:
    """True for a light at infinity (the sun): its samples have directions, no positions."""
    return kind(light).extent is None


def extent(light) -> float:
    """How far the samples of a point, spot or area light lie from its position at most: its
    radius, or half its rectangle's diagonal."""
    return kind(light).extent(light)


def sample_ball(light):
    """(position (3,), reach) of the ball that holds every sample of a point, spot or area light
    (reach 0 for a point or spot light without size), widened past the samples' rounding; None
    for a light at infinity and for a SphereLights (spheres spread over the scene: no kept cube
    map around them pays; their shadow rays take the general path)."""
    if is_distant(light) or isinstance(light, SphereLights):
        return None
    size = extent(light)
    if size == 0:
        return light.position, 0.0
    position = np.asarray(light.position, np.float64)
    # widened past the samples' rounding and lift (they lie on, inside or just off the light)
    return position, size * (1 + 1e-6) + (1e-12 + 2 * SAMPLE_LIFT) * (
        float(np.abs(position).max()) + size
    )


def sample_cone(light):
    """(axis (3,), half_angle (rad)) of a cone holding every sample direction of a light at
    infinity (axis: towards the light), widened past their rounding; None for other lights."""
    if not is_distant(light):
        return None
    return -light.direction, 0.5 * light.angle * (1 + 1e-6) + 1e-12


def sample(light, points, normals, u=None) -> LightSample:
    """A sample of ``light`` at points (N, 3) with unit normals (N, 3); u (N, 2) in [0, 1) picks
    the point on a light with extent (ignored, may be None, for delta lights)."""
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    how = kind(light)
    if u is None and not how.is_delta(light):  # delta lights ignore u
        u = np.full((len(p), 2), 0.5)
    return how.sample(light, p, n, u)


def radiant_scale(light) -> np.ndarray:
    """(3,) color · power."""
    return light.color * light.power


def orthonormal_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (N, 3) completing unit ``axis`` (N, 3) to an orthonormal basis."""
    a = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = cross(axis, a)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, cross(axis, e1)


def cone_directions(axis: np.ndarray, cos_max, u: np.ndarray) -> np.ndarray:
    """Directions (N, 3) uniform in solid angle within the cone of unit ``axis`` ((N, 3), or
    one (3,) for all) and half-angle arccos(cos_max), from u (N, 2) in [0, 1)."""
    axis = np.asarray(axis, dtype=np.float64)
    cos_t = 1.0 - u[:, 0] * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    phi = 2.0 * np.pi * u[:, 1]
    a, b = sin_t * np.cos(phi), sin_t * np.sin(phi)
    if axis.ndim == 1:  # one basis for all (a sun): not one per direction
        e1, e2 = (e[0] for e in orthonormal_basis(axis[None]))
    else:
        e1, e2 = orthonormal_basis(axis)
    out = np.empty((len(u), 3))
    for k in range(3):  # column by column: numpy broadcasts rows of 3 slowly
        out[:, k] = (e1[..., k] * a + e2[..., k] * b) + axis[..., k] * cos_t
    return out


def cosine_hemisphere(normals: np.ndarray, u: np.ndarray, basis=None) -> np.ndarray:
    """Unit directions (N, 3) cosine-weighted over the hemispheres around unit ``normals``
    (N, 3), from u (N, 2) in [0, 1); basis: ``orthonormal_basis(normals)`` if the caller keeps
    it."""
    e1, e2 = orthonormal_basis(normals) if basis is None else basis
    r = np.sqrt(u[:, 0])
    phi = 2 * np.pi * u[:, 1]
    return (
        e1 * (r * np.cos(phi))[:, None]
        + e2 * (r * np.sin(phi))[:, None]
        + normals * np.sqrt(np.maximum(0.0, 1 - u[:, 0]))[:, None]
    )


def one_minus_cos(sin_sq):
    """1 - sqrt(1 - sin²) without cancellation for small angles."""
    sin_sq = np.minimum(sin_sq, 1.0)
    return sin_sq / (1.0 + np.sqrt(1.0 - sin_sq))


def _rows_dot(a, b):
    """(N,) a·b of rows (N, 3) (or a row (1, 3) for all), summed (x + y) + z: the order the
    compiled light samples use (einsum's order depends on the machine's vector width)."""
    return (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]) + a[:, 2] * b[:, 2]


def _cos(n, direction):
    """(N,) max(n·ω, 0) of rows (N, 3), summed in ``_rows_dot``'s order (the compiled
    shading's)."""
    return np.maximum(_rows_dot(n, direction), 0.0)


def _sun(light: SunLight, p, n, u) -> LightSample:
    to_sun = -light.direction
    half = light.angle / 2
    if half == 0:
        d = np.broadcast_to(to_sun, p.shape).copy()
        return LightSample(d, None, _cos(n, d))  # normalize: area 1
    area = np.pi * np.sin(half) ** 2
    radiance = 1.0 / area if light.normalize else 1.0
    omc = one_minus_cos(np.sin(half) ** 2)
    d = cone_directions(to_sun, 1.0 - omc, u)
    return LightSample(d, None, radiance * 2 * np.pi * omc * _cos(n, d))


def _sphere_or_disk(light, p, n, u) -> LightSample:
    """Point and spot lights (Cycles' point.h): a point, a disk facing p, or a sphere."""
    c = light.position
    r = light.radius
    if r == 0:  # column by column: (K, 3) x (3,) broadcasts are numpy's slow case
        v = np.empty_like(p)
        for k in range(3):
            v[:, k] = c[k] - p[:, k]
        d2 = v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2]
        with np.errstate(divide="ignore"):
            inv_d = np.where(d2 > 0, 1.0 / np.sqrt(d2), 0.0)
        cos = np.zeros(len(p))
        for k in range(3):
            v[:, k] *= inv_d  # now the unit direction
            cos += n[:, k] * v[:, k]
        np.maximum(cos, 0.0, out=cos)
        inv_area = 0.25 if light.normalize else 1.0
        w = (inv_area / np.pi) * cos * inv_d * inv_d
        return LightSample(v, np.broadcast_to(c, p.shape), w)
    inv_area = 1.0 / (4 * np.pi * r * r) if light.normalize else 1.0
    radiance = inv_area / np.pi
    if light.soft_falloff:  # disk of radius r facing p
        compiled = disk_samples_compiled(c, r, radiance, p, n, u)
        if compiled is not None:  # the same samples, by the compiled kernel
            return LightSample(*compiled)
        v = c - p
        dist = np.sqrt(_rows_dot(v, v))
        axis = -v / np.where(dist > 0, dist, 1.0)[:, None]  # from the light towards p
        e1, e2 = orthonormal_basis(axis)
        rho = r * np.sqrt(u[:, 0])
        phi = 2 * np.pi * u[:, 1]
        q = c + e1 * (rho * np.cos(phi))[:, None] + e2 * (rho * np.sin(phi))[:, None]
        w_vec = q - p
        t = np.linalg.norm(w_vec, axis=1)
        t = np.where(t > 0, t, np.inf)
        direction = w_vec / t[:, None]
        cos_l = np.abs(_rows_dot(axis, direction))
        cos_p = np.maximum(_rows_dot(n, direction), 0.0)
        w = radiance * cos_p * cos_l * (np.pi * r * r) / (t * t)
        return LightSample(direction, q, w)
    return sphere_cap(c, r, sample_lift(light), radiance, p, n, u)


def sphere_cap(c, r, lift, radiance, p, n, u) -> LightSample:
    """Samples of uniformly emitting spheres (centres c (3,) or (N, 3), radii r, lifts and
    radiance per unit power: scalars or (N,)) over the caps that points p (N, 3) with normals
    n (N, 3) see, uniform in solid angle, from u (N, 2); inside a sphere, cosine-weighted over
    the hemisphere (as Cycles). Points on a sphere's own surface (within rounding) count as
    outside it: their cap lies below their horizon, so an emitting sphere never lights itself.
    The samples lie ``lift`` off the sphere on p's side, so that a shadow ray from a sample to p
    never meets the sphere it lies on."""
    v = c - p
    d2 = np.einsum("ij,ij->i", v, v)
    dist = np.sqrt(d2)
    axis = v / np.where(dist > 0, dist, 1.0)[:, None]  # towards the centre
    outside = d2 > r * r * (1.0 - SHELL)
    omc = one_minus_cos(np.where(outside, r * r / np.where(outside, d2, 1.0), 1.0))
    cone = cone_directions(axis, 1.0 - omc, u)
    hemi = cosine_hemisphere(n, u)  # inside the sphere (Cycles does the same)
    direction = np.where(outside[:, None], cone, hemi)
    w = np.where(outside, radiance * 2 * np.pi * omc * _cos(n, direction), radiance * np.pi)
    # the sample's point on the sphere (law of cosines): the near root seen from outside
    cos_t = np.einsum("ij,ij->i", direction, v) / np.where(dist > 0, dist, 1.0)
    root = np.sqrt(np.maximum(0.0, r * r - d2 + d2 * cos_t * cos_t))
    t = dist * cos_t + np.where(outside, -root, root)
    g = p + direction * t[:, None] - c
    lifted_r = r + np.where(outside, 1.0, -1.0) * lift
    q = c + lifted_r[:, None] * g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)
    return LightSample(direction, q, w)


def sample_lift(light) -> float:
    """How far a sphere light's samples lie off its sphere, outwards for points outside it,
    inwards for points inside (units): SAMPLE_LIFT × (|position|_max + radius), far beyond the
    rounding of a float64 ray-sphere root at the sample, far below any scene detail."""
    return SAMPLE_LIFT * (float(np.abs(light.position).max()) + float(light.radius))


def _spot(light: SpotLight, p, n, u) -> LightSample:
    """A point light's sample, times the spot cone."""
    s = _sphere_or_disk(light, p, n, u)
    s.weight *= spot_attenuation(light, s.position, p)
    return s


def spot_attenuation(light: SpotLight, sources, points) -> np.ndarray:
    """(N,) Cycles' spot cone factor for light leaving ``sources`` (N, 3) towards points (N, 3)."""
    frame = spot_frame(light)
    ray = np.asarray(points) - sources
    local = np.stack([_rows_dot(ray, frame[None, :, j]) for j in range(3)], axis=1)
    local[:, 2] *= -1  # the spot points along local -Z
    z = local[:, 2] / np.maximum(np.sqrt(_rows_dot(local, local)), 1e-300)
    cos_half = np.cos(light.spot_size / 2)
    x = z - cos_half
    if light.spot_blend == 0:
        return (x > 0).astype(np.float64)
    x = np.clip(x / ((1.0 - cos_half) * light.spot_blend), 0.0, 1.0)
    return x * x * (3 - 2 * x)


def spot_frame(light: SpotLight) -> np.ndarray:
    """(3, 3) the matrix whose columns j turn a world vector into its component along the
    light's local axis j (the axes' lengths divided out twice: a scaled spot's cone is
    elliptic), as Cycles."""
    m = np.asarray(light.matrix_world[:3, :3], np.float64)
    return m / (((m[0] * m[0]) + m[1] * m[1]) + m[2] * m[2])


def area_extent(light: AreaLight):
    """(axis_u (3,), len_u, axis_v (3,), len_v, area): the light's world extent (an axis of
    length 0, from a size or a scale of 0, is the zero vector)."""
    m = light.matrix_world[:3, :3]
    size_v = light.size_y if light.shape in ("RECTANGLE", "ELLIPSE") else light.size
    norm_u, norm_v = float(np.linalg.norm(m[:, 0])), float(np.linalg.norm(m[:, 1]))
    len_u, len_v = norm_u * light.size, norm_v * size_v
    area = len_u * len_v * (np.pi / 4 if light.shape in ("DISK", "ELLIPSE") else 1.0)
    axis_u = m[:, 0] / norm_u if norm_u > 0 else np.zeros(3)
    axis_v = m[:, 1] / norm_v if norm_v > 0 else np.zeros(3)
    return axis_u, len_u, axis_v, len_v, area


def spread_attenuation(light: AreaLight, cos_a: np.ndarray) -> np.ndarray:
    """Cycles' soft-box attenuation of an area light at emission angle arccos(cos_a)."""
    if light.spread >= np.pi:
        return np.ones_like(cos_a)
    half = 0.5 * light.spread
    if half == 0:
        return np.where(cos_a > 0.9999997, np.pi, 0.0)
    tan_half = np.tan(half)
    norm = 1.0 / (tan_half - half) if half > 0.05 else 3.0 / half**3
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_a = np.sqrt(np.maximum(0, 1 - cos_a * cos_a)) / cos_a
    return np.maximum((tan_half - tan_a) * norm, 0.0)


def half_diagonal(light: AreaLight) -> float:
    """Half the diagonal of an area light's world rectangle (its samples' farthest distance from
    its position)."""
    _, len_u, _, len_v, _ = area_extent(light)
    return 0.5 * float(np.hypot(len_u, len_v))


def _area(light: AreaLight, p, n, u) -> LightSample:
    axis_u, len_u, axis_v, len_v, area = area_extent(light)
    if area == 0:  # Cycles leaves an area light of size (or scale) 0 out: it lights nothing
        v = light.position - p
        direction = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
        return LightSample(direction, np.broadcast_to(light.position, p.shape), np.zeros(len(p)))
    ng = light.direction  # emission side: local -Z
    if light.shape in ("DISK", "ELLIPSE"):
        rho = np.sqrt(u[:, 0]) * 0.5
        phi = 2 * np.pi * u[:, 1]
        su, sv = rho * np.cos(phi), rho * np.sin(phi)
    else:
        su, sv = u[:, 0] - 0.5, u[:, 1] - 0.5
    q = light.position + np.outer(su * len_u, axis_u) + np.outer(sv * len_v, axis_v)
    v = q - p
    t = np.linalg.norm(v, axis=1)
    t = np.where(t > 0, t, np.inf)
    direction = v / t[:, None]
    cos_l = -_rows_dot(direction, ng[None])  # > 0 where p is on the emitting side
    front = _rows_dot(light.position - p, ng[None]) <= 0
    inv_area = 1.0 / area if light.normalize else 1.0
    w = inv_area / np.pi * spread_attenuation(light, cos_l)
    w = w * _cos(n, direction) * np.maximum(cos_l, 0) * area / (t * t)
    return LightSample(direction, q, np.where(front, w, 0.0))


def _radius(light) -> float:
    return float(light.radius)


def _sphere_set(light: SphereLights, p, n, u) -> LightSample:
    """One sphere of the set per point, picked with u[:, 0] in proportion to r² (its share of
    the power), then sampled over its cap with u[:, 0] rescaled within the pick's interval."""
    share = np.cumsum(light.radii * light.radii)
    cdf = share / share[-1]
    i = np.minimum(np.searchsorted(cdf, u[:, 0], side="right"), len(cdf) - 1)
    lo = np.where(i > 0, cdf[np.maximum(i - 1, 0)], 0.0)
    u0 = np.clip((u[:, 0] - lo) / (cdf[i] - lo), 0.0, np.nextafter(1.0, 0.0))
    c, r = light.centers[i], light.radii[i]
    lift = SAMPLE_LIFT * (np.abs(c).max(axis=1) + r)
    # per unit of the set's power: sphere i's radiance per unit of its own power, since it is
    # picked with the probability of its share of the power
    radiance = 1.0 / (4 * np.pi**2 * r * r)
    return sphere_cap(c, r, lift, radiance, p, n, np.column_stack([u0, u[:, 1]]))


def sphere_set_extent(light: SphereLights) -> float:
    """How far the samples of a SphereLights lie from its position at most (its lift and
    rounding included)."""
    reach = np.linalg.norm(light.centers - light.position, axis=1) + light.radii
    scale = float(np.abs(light.centers).max() + light.radii.max())
    return float(reach.max()) * (1 + 1e-9) + (1e-12 + 2 * SAMPLE_LIFT) * scale


LIGHT_KINDS = {
    PointLight: LightKind(_sphere_or_disk, lambda light: light.radius == 0, _radius),
    SpotLight: LightKind(_spot, lambda light: light.radius == 0, _radius),
    SunLight: LightKind(_sun, lambda light: light.angle == 0, None),
    AreaLight: LightKind(_area, lambda light: False, half_diagonal),
    SphereLights: LightKind(_sphere_set, lambda light: False, sphere_set_extent),
}
