"""Shading with non-Lambert BSDFs: per-sample BSDF evaluation, its Lambert limit, emission."""

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.materials import DIFFUSE, EMISSION, GLOSSY, PRINCIPLED, Materials
from core.render import render
from core.render.bsdf import SurfaceBsdf
from core.render.shading import direct_lighting
from core.scene import (
    AreaLight,
    Camera,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SunLight,
    World,
)


def at(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


LIGHTS = [
    PointLight(at((2.0, -3, 3)), energy=300),
    SunLight(np.diag([1.0, 1, 1, 1]), energy=2.0),
    AreaLight(at((0.5, -1.0, 4.0)), energy=200, size=1.0),
]


def points_on_unit_sphere(count, seed=5):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    eye = np.array([0.3, -6.0, 1.0])
    wo = eye - n
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    seen = np.einsum("ij,ij->i", n, wo) > 0
    return n[seen], wo[seen]


def lit(materials, rows, n, wo, lights, base=(0.8, 0.5, 0.3)):
    scene = Scene(Camera(), Spheres([[0.0, 0, 0]], [1.0]), lights=lights, world=World((0, 0, 0)))
    backend = AnalyticBackend.from_scene(scene)
    colour = np.tile(base, (len(n), 1))
    bsdf = SurfaceBsdf(materials, np.full(len(n), rows), colour, n, wo)
    keys = np.arange(len(n), dtype=np.uint64)
    scale = np.ones(len(n))
    settings = RenderSettings(light_samples=8)
    return direct_lighting(backend, scene, settings, n, n, colour, scale, keys, bsdf=bsdf)


@pytest.mark.parametrize("light", range(len(LIGHTS)))
def test_a_lambert_principled_shades_as_the_lambert_fast_path(light):
    """Principled with Specular IOR Level 0 and metallic 0 is Lambert (DESIGN.md); through the
    general BSDF path it shades the Lambert points exactly as the fast path does."""
    n, wo = points_on_unit_sphere(2000)
    m = Materials(kind=[DIFFUSE, PRINCIPLED], specular_ior_level=[0.5, 0.0], roughness=1.0)
    general = lit(m, 1, n, wo, [LIGHTS[light]])
    fast = lit(m, 0, n, wo, [LIGHTS[light]])
    assert np.all(fast.max(axis=1) >= 0) and fast.max() > 0
    np.testing.assert_allclose(general, fast, rtol=1e-12, atol=1e-300)


def test_point_light_highlight_is_the_bsdf_times_the_irradiance():
    n, wo = points_on_unit_sphere(500)
    m = Materials(kind=[DIFFUSE, GLOSSY], roughness=[0.5, 0.3])
    light = LIGHTS[0]
    got = lit(m, 1, n, wo, [light])
    to_light = light.position - n
    d2 = np.einsum("ij,ij->i", to_light, to_light)
    wi = to_light / np.sqrt(d2)[:, None]
    f_cos, _ = SurfaceBsdf(
        m, np.ones(len(n), int), np.tile((0.8, 0.5, 0.3), (len(n), 1)), n, wo
    ).eval(wi)
    expected = f_cos * (light.energy / (4 * np.pi * d2))[:, None]  # intensity P/(4π) per d²
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-300)
    assert got.max() > 5 * np.median(got[got > 0])  # a highlight


def test_emission_is_added_to_combined_with_one_and_many_samples():
    m = Materials(  # black and without specular: the spheres' light on each other adds nothing
        kind=[DIFFUSE, EMISSION, PRINCIPLED],
        emission=[(0, 0, 0), (2, 1, 0.5), (0.5, 0.25, 1)],
        specular_ior_level=0.0,
    )
    camera = Camera(
        np.array([[1.0, 0, 0, 0], [0, 0, -1, -6], [0, 1, 0, 0], [0, 0, 0, 1]]),
        resolution_x=40,
        resolution_y=30,
    )
    spheres = Spheres([[-1.2, 0, 0], [1.2, 0, 0]], [1.0, 1.0], np.zeros((2, 3)), material=[1, 2])
    scene = Scene(camera, spheres, world=World((0, 0, 0), 0.0), materials=m)
    for samples in (1, 4):
        frame = render(scene, RenderSettings(samples=samples), workers=1)
        for sphere, emission in ((0, (2, 1, 0.5)), (1, (0.5, 0.25, 1))):
            inner = frame.sphere_id == sphere
            for _ in range(2):  # off the edges the pixel filter blends (1.5 px wide)
                inner = inner & np.roll(inner, 1, 0) & np.roll(inner, -1, 0)
                inner &= np.roll(inner, 1, 1) & np.roll(inner, -1, 1)
            assert inner.sum() > 20
            np.testing.assert_allclose(
                frame.combined[inner][:, :3], [emission] * inner.sum(), rtol=1e-6
            )
