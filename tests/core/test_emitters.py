"""core.emitters: emissive spheres light other surfaces as Cycles' sphere lights, in exact energy,
without shadowing their own light."""

import warnings

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.emitters import emitter_lights, scene_with_emitters
from core.materials import DIFFUSE, EMISSION, Materials
from core.render.shading import direct_lighting
from core.scene import Camera, Ellipsoids, PointLight, RenderSettings, Scene, Spheres, World

RADIANCE = np.array([5.0, 2.5, 1.0])  # W/(m²·sr)
MATERIALS = Materials(kind=[DIFFUSE, EMISSION], emission=[[0, 0, 0], RADIANCE])


def emitter_scene(centers, radii, material, ellipsoids=None):
    spheres = Spheres(centers, radii, material=material)
    return Scene(
        Camera(),
        spheres,
        ellipsoids if ellipsoids is not None else Ellipsoids.empty(),
        world=World((0, 0, 0)),
        materials=MATERIALS,
    )


def shade(scene, points, normals, samples=64, shadows=True):
    """Radiance (N, 3) leaving Lambert points of albedo 1 under the scene's emitters."""
    lit = scene_with_emitters(scene)
    backend = AnalyticBackend.from_scene(lit)
    settings = RenderSettings(light_samples=samples, shadows=shadows)
    scale = np.full(len(points), float(np.abs(points).max()) + 1.0)
    albedo = np.ones((len(points), 3))
    keys = np.arange(len(points))
    return direct_lighting(backend, lit, settings, points, normals, albedo, scale, keys)


def test_one_sphere_light_per_emissive_sphere_of_its_power():
    scene = emitter_scene([[0, 0, 0], [3, 0, 0], [0, 4, 1]], [1.0, 0.5, 0.25], [0, 1, 1])
    lights = emitter_lights(scene)
    assert len(lights) == 2 and all(isinstance(light, PointLight) for light in lights)
    for light, center, r in zip(lights, ([3, 0, 0], [0, 4, 1]), (0.5, 0.25), strict=True):
        assert np.array_equal(light.position, center) and light.radius == r
        assert not light.soft_falloff and light.normalize and light.cast_shadow
        # Cycles' sphere light: radiance = power / (4π · π r²)
        radiance = light.color * light.power / (4 * np.pi * np.pi * r * r)
        assert np.allclose(radiance, RADIANCE, rtol=1e-14)
    assert len(scene_with_emitters(scene).lights) == 2
    plain = emitter_scene([[0, 0, 0]], [1.0], [0])
    assert scene_with_emitters(plain) is plain


def test_emissive_ellipsoids_are_left_out_with_a_warning():
    ellipsoids = Ellipsoids(np.diag([1.0, 2.0, 0.5, 1.0])[None], material=[1])
    scene = emitter_scene(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), ellipsoids)
    with pytest.warns(UserWarning, match="1 emissive ellipsoids"):
        assert emitter_lights(scene) == ()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert emitter_lights(emitter_scene([[0, 0, 0]], [1.0], [1])) != ()


@pytest.mark.parametrize(
    ("center", "radius"),
    [((0.0, 0.0, 0.0), 1.0), ((1e6, -3e5, 2e5), 0.1), ((0.0, 0.0, -1e3), 1e3), ((50, 1, 0), 1e-4)],
)
def test_irradiance_of_a_fully_visible_cap(center, radius):
    """E = π L sin²α cos θ (sin α = r/d) wherever the whole cap is above the horizon, so a Lambert
    point of albedo 1 returns L sin²α cos θ; the emitter never shadows its own light."""
    rng = np.random.default_rng(3)
    c = np.asarray(center)
    k = 300
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    d = radius * rng.uniform(1.2, 8.0, k)
    p = c + u * d[:, None]
    sin_a = radius / d
    alpha = np.arcsin(sin_a)
    # normals tilted from the direction to the centre by θ <= π/2 - α (the cap stays above)
    theta = rng.uniform(0, 1, k) * (np.pi / 2 - alpha)
    side = rng.normal(size=(k, 3))
    side -= np.einsum("ij,ij->i", side, -u)[:, None] * -u
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    n = -u * np.cos(theta)[:, None] + side * np.sin(theta)[:, None]
    scene = emitter_scene([c], [radius], [1])
    got = shade(scene, p, n, samples=256)
    want = RADIANCE * (sin_a**2 * np.cos(theta))[:, None]
    ratio = got / want - 1  # stratified samples: noise of a few 1e-3, no bias
    assert np.abs(ratio).max() < 1e-2 and abs(ratio.mean()) < 1e-3
    # the same samples without shadow rays: nothing of the light was blocked by its own sphere
    assert np.array_equal(got, shade(scene, p, n, samples=256, shadows=False))


def test_a_sphere_between_emitter_and_receiver_blocks_it():
    """A blocker of radius 1 halfway: points right behind it are dark, points beside it lit."""
    scene = emitter_scene([[0, 0, 4], [0, 0, 2]], [0.5, 1.0], [1, 0])
    points = np.array([[0.0, 0, 0], [0.1, -0.1, 0], [6.0, 0, 0]])
    normals = np.array([[0.0, 0, 1], [0, 0, 1], [0, 0, 1]])
    got = shade(scene, points, normals)
    assert np.all(got[:2] == 0)
    d2 = 36 + 16
    want = RADIANCE * 0.25 / d2 * (4 / np.sqrt(d2))
    assert np.allclose(got[2], want, rtol=5e-3)


def test_an_emissive_sphere_does_not_light_itself_but_lights_another():
    rng = np.random.default_rng(5)
    u = rng.normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    scene = emitter_scene([[0, 0, 0], [10, 0, 0]], [1.0, 1.0], [1, 1])
    own = shade(emitter_scene([[0, 0, 0]], [1.0], [1]), u, u)  # points on its surface
    assert np.all(own == 0)
    both = shade(scene, u, u)  # the far emitter lights the side facing it
    facing = u[:, 0] > 0.2
    assert np.all(both[facing] > 0) and np.all(both[u[:, 0] < -0.2] == 0)
