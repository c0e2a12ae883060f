"""core.emitters: emissive spheres light other surfaces as Cycles' sphere lights, in exact energy,
without shadowing their own light."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from camera_matrices import look_at

from core import emitters
from core import lights as lt
from core.backends.analytic import AnalyticBackend
from core.emitters import SEPARATE_EMITTERS, emitter_lights, scene_with_emitters
from core.materials import DIFFUSE, EMISSION, Materials
from core.render import render
from core.render.shading import direct_lighting
from core.scene import (
    Camera,
    Ellipsoids,
    PointLight,
    RenderSettings,
    Scene,
    SphereLights,
    Spheres,
    World,
)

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
    lit = scene_with_emitters(scene)
    assert len(lit.lights) == 2 and scene_with_emitters(lit) is lit  # appended once
    plain = emitter_scene([[0, 0, 0]], [1.0], [0])
    assert scene_with_emitters(plain) is plain


def test_emissive_ellipsoids_are_left_out_with_a_warning():
    ellipsoids = Ellipsoids(np.diag([1.0, 2.0, 0.5, 1.0])[None], material=[1])
    scene = emitter_scene(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), ellipsoids)
    with pytest.warns(UserWarning, match="1 emissive ellipsoids"):
        assert emitter_lights(scene) == ()
    assert emitters.left_out_note(scene).startswith("1 emissive ellipsoids light nothing")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert emitter_lights(emitter_scene([[0, 0, 0]], [1.0], [1])) != ()
    assert emitters.left_out_note(emitter_scene([[0, 0, 0]], [1.0], [1])) == ""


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


def ring_of_emitters(k, radius=0.1, height=5.0):
    """k emissive spheres on a circle of radius 3 at z = height, alternating two materials."""
    phi = np.linspace(0, 2 * np.pi, k, endpoint=False)
    centers = np.c_[3 * np.cos(phi), 3 * np.sin(phi), np.full(k, height)]
    emission = [[0.0] * 3, RADIANCE, [1.0] * 3]
    materials = Materials(kind=[DIFFUSE, EMISSION, EMISSION], emission=emission)
    spheres = Spheres(centers, radius * (1 + 0.5 * np.sin(phi)), material=1 + np.arange(k) % 2)
    return Scene(Camera(), spheres, world=World((0, 0, 0)), materials=materials)


def ring_over_ground(k, width, height):
    """ring_of_emitters(k) at z = 1.5 over a diffuse ground sphere (sphere 0, radius 100, top at
    z = 0), seen from above by a width × height camera."""
    ring = ring_of_emitters(k, height=1.5)
    ground = Spheres(
        np.r_[[[0.0, 0, -100]], ring.spheres.centers],
        np.r_[100.0, ring.spheres.radii],
        material=np.r_[0, ring.spheres.material],
    )
    camera = Camera(look_at((0, -9, 6), (0, 0, 0)), resolution_x=width, resolution_y=height)
    return replace(ring, spheres=ground, camera=camera)


def test_many_emitters_become_one_sphere_set_per_material_of_their_power():
    few, many = ring_of_emitters(SEPARATE_EMITTERS), ring_of_emitters(SEPARATE_EMITTERS + 1)
    assert all(isinstance(light, PointLight) for light in emitter_lights(few))
    sets = emitter_lights(many)
    assert [type(light) for light in sets] == [SphereLights, SphereLights]
    lit = scene_with_emitters(many)
    assert len(lit.lights) == 2
    assert scene_with_emitters(lit) is lit
    for light, material in zip(sets, (1, 2), strict=True):
        mine = many.spheres.material == material
        assert np.array_equal(light.centers, many.spheres.centers[mine])
        r = many.spheres.radii[mine]
        radiance = many.materials.emission[material]
        assert np.allclose(light.color * light.power, 4 * np.pi**2 * (r @ r) * radiance)
        assert lt.sample_ball(light) is None  # no kept cube map around spheres all over
        reach = np.linalg.norm(light.centers - light.position, axis=1) + r
        assert lt.extent(light) >= reach.max()


def test_a_sphere_set_sums_its_spheres_light_without_shadowing_it():
    """Points on the ground under a ring of emitters: each emitter's full cap is above their
    horizon, none is in front of another, so E = Σ π L sin²α_i cos θ_i, unshadowed."""
    scene = ring_of_emitters(40)
    rng = np.random.default_rng(9)
    p = np.c_[rng.uniform(-4, 4, (100, 2)), np.zeros(100)]
    n = np.tile([0.0, 0, 1], (100, 1))
    want = np.zeros((100, 3))
    s = scene.spheres
    for c, r, m in zip(s.centers, s.radii, s.material, strict=True):
        v = c - p
        d2 = np.einsum("ij,ij->i", v, v)
        want += np.outer(r * r / d2 * v[:, 2] / np.sqrt(d2), scene.materials.emission[m])
    got = shade(scene, p, n, samples=256)
    ratio = got / want - 1  # one sphere per sample: the pick adds noise, no bias
    assert np.abs(ratio).max() < 0.03 and abs(ratio.mean()) < 3e-3
    assert np.array_equal(got, shade(scene, p, n, samples=256, shadows=False))


def test_a_frame_lit_by_a_sphere_set_matches_one_lit_by_separate_lights(monkeypatch):
    """The same ring over a ground sphere, rendered through core.render: its sphere sets and
    its separate sphere lights agree on the lit ground (the sets only add the pick's noise)."""
    scene = ring_over_ground(12, 32, 24)
    settings = RenderSettings(samples=2, light_samples=32)
    sets = render(scene_with_emitters(scene), settings, workers=1)
    monkeypatch.setattr(emitters, "SEPARATE_EMITTERS", 100)
    separate = render(scene_with_emitters(scene), settings, workers=1)
    assert len(scene_with_emitters(scene).lights) == 12
    floor = (sets.sphere_id == 0) & (separate.sphere_id == 0)
    a, b = sets.combined[..., :3][floor], separate.combined[..., :3][floor]
    assert floor.sum() > 300 and np.all(np.isfinite(a)) and b.mean() > 0
    assert abs(a.mean() / b.mean() - 1) < 0.01


def test_points_inside_an_emissive_sphere_see_its_inner_side():
    """Cycles' emission is two-sided: a point inside receives π L from all around, and the
    sphere it is in does not shadow that light (samples lifted inwards)."""
    rng = np.random.default_rng(2)
    p = rng.uniform(-0.5, 0.5, (50, 3))
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    got = shade(emitter_scene([[0, 0, 0]], [1.0], [1]), p, n, samples=16)
    assert np.allclose(got, RADIANCE, rtol=1e-12)


def test_core_render_lights_the_scene_with_its_emissive_spheres():
    """core.render itself turns emissive spheres into lights: a frame of the raw scene equals the
    frame of the scene lit beforehand, and the ground it lights is not black."""
    scene = ring_over_ground(3, 24, 16)
    settings = RenderSettings(light_samples=4)
    raw = render(scene, settings, workers=1)
    lit = render(scene_with_emitters(scene), settings, workers=1)
    floor = raw.sphere_id == 0
    assert floor.sum() > 50 and raw.combined[..., :3][floor].mean() > 0
    np.testing.assert_array_equal(raw.combined, lit.combined)
