"""core.render.shading: Lambert direct light and shadows without acne or leaks, at any scale."""

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.render.shading import direct_lighting
from core.render.world_light import ambient_occlusion
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, SunLight, World


def at(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def sphere_points(center, radius, n, rng):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return np.asarray(center) + radius * u, u


def shade(spheres, lights, points, normals, scale, settings=None, albedo=1.0):
    scene = Scene(Camera(), spheres, lights=lights, world=World((0, 0, 0)))
    backend = AnalyticBackend.from_scene(scene)
    settings = settings or RenderSettings()
    colour = np.full((len(points), 3), albedo)
    keys = np.arange(len(points))
    return direct_lighting(backend, scene, settings, points, normals, colour, scale, keys)[:, 0]


SCALES = [
    ((0.0, 0.0, 0.0), 1.0),
    ((1e7, -3e6, 2e6), 0.1),  # a small sphere very far from the origin
    ((0.0, 0.0, -1e3), 1e3),  # a huge sphere
    ((5e2, 1.0, 0.0), 1e-4),  # a tiny one
]


@pytest.mark.parametrize(("center", "radius"), SCALES)
def test_no_shadow_acne_point_and_sun(center, radius):
    rng = np.random.default_rng(7)
    p, n = sphere_points(center, radius, 4000, rng)
    light_pos = np.asarray(center) + radius * np.array([0.3, -2.0, 2.5])
    # add grazing points: normals nearly perpendicular to the light direction
    to_light = light_pos - p
    cos = np.einsum("ij,ij->i", n, to_light) / np.linalg.norm(to_light, axis=1)
    spheres = Spheres([center], [radius])
    scale = np.full(len(p), np.linalg.norm(center) + radius)
    lit = shade(spheres, [PointLight(at(light_pos), energy=1.0)], p, n, scale)
    d2 = np.einsum("ij,ij->i", to_light, to_light)
    expected = np.maximum(cos, 0) / (4 * np.pi * d2) / np.pi
    front = cos > 0
    assert front.sum() > 500 and (cos[front] < 1e-2).sum() > 3
    # every point facing the light is lit: exactly the unshadowed value, also at grazing angles
    assert np.allclose(lit, expected, rtol=1e-9, atol=0)
    sun = SunLight(np.diag([1.0, 1, 1, 1]), energy=1.0)  # shines along -Z
    lit = shade(spheres, [sun], p, n, scale)
    assert np.allclose(lit, np.maximum(n[:, 2], 0) / np.pi, rtol=1e-9, atol=0)


def segment_blocked(p, light, center, radius):
    """Independent reference: the segment p → light passes within ``radius`` of ``center``."""
    d = light - p
    s = np.clip(np.einsum("ij,ij->i", center - p, d) / np.einsum("ij,ij->i", d, d), 0, 1)
    closest = p + s[:, None] * d
    return np.linalg.norm(closest - center, axis=1) - radius


@pytest.mark.parametrize("scale", [1.0, 1e-3, 1e5])
def test_shadows_do_not_leak(scale):
    rng = np.random.default_rng(11)
    big, small = np.array([0.0, 0, 0]), np.array([0.0, 0, 1.3]) * scale
    spheres = Spheres([big, small], [1.0 * scale, 0.3 * scale])  # the small one nearly touches
    light = np.array([0.2, 0.1, 4.0]) * scale
    p, n = sphere_points(big, scale, 6000, rng)
    lit = shade(spheres, [PointLight(at(light))], p, n, np.full(len(p), 2 * scale))
    gap = segment_blocked(p, light, small, 0.3 * scale)
    facing = np.einsum("ij,ij->i", n, light - p) > 0
    clear = np.abs(gap) > 1e-9 * scale
    shadowed = facing & (gap < 0) & clear
    assert shadowed.sum() > 100
    assert np.all(lit[shadowed] == 0)
    assert np.all(lit[facing & (gap > 0) & clear] > 0)


def test_soft_shadow_is_partial_and_deterministic():
    spheres = Spheres([[0.0, 0, 0], [0.0, 0, 2.0]], [1.0, 0.5])
    light = PointLight(at([0.0, 0, 5.0]), radius=1.0, soft_falloff=False)
    x = np.linspace(-0.9, 0.9, 200)
    p = np.stack([x, np.zeros_like(x), np.sqrt(1 - x * x)], axis=1)
    settings = RenderSettings(light_samples=64)
    a = shade(spheres, [light], p, p, np.full(200, 2.0), settings)
    b = shade(spheres, [light], p, p, np.full(200, 2.0), settings)
    unshadowed = shade(Spheres([[0.0, 0, 0]], [1.0]), [light], p, p, np.full(200, 2.0), settings)
    assert np.array_equal(a, b)
    frac = a / unshadowed
    assert frac[100] < 0.05  # under the blocker: umbra
    assert frac[0] > 0.75 and frac[-1] > 0.75  # far off to the side: mostly lit
    assert np.sum((frac > 0.1) & (frac < 0.9)) > 10  # a penumbra in between
    other = shade(
        spheres, [light], p, p, np.full(200, 2.0), RenderSettings(light_samples=64, seed=3)
    )
    assert not np.array_equal(a, other) and abs(other.sum() / a.sum() - 1) < 0.05


def test_ambient_occlusion_open_sky_and_contact():
    spheres = Spheres([[0.0, 0, 0], [0.0, 0, 2.0]], [1.0, 1.0])  # touching at (0, 0, 1)
    backend = AnalyticBackend(spheres)
    h = np.sqrt(0.5)
    p = np.array([[0.0, 0, -1.0], [0.0, 0.0, 1.0], [h, 0, h]])
    n = p.copy()
    settings = RenderSettings(ao_samples=256)
    ao = ambient_occlusion(backend, settings, p, n, np.full(3, 2e-12), np.arange(3), 1)
    assert ao[0] == 1.0  # nothing below
    assert ao[1] == 0.0  # the contact point sees only the other sphere
    # at 45° the other sphere covers part of the sky: 0 < AO < 1
    assert 0.3 < ao[2] < 0.95
