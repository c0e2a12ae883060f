"""The Lambert tiles' kernel (core.kernels.lambert_shading) against the numpy shading path.

Frames whose tiles the kernel shades (a pinhole camera, Lambert spheres, point lights with or
without a radius, suns of angle 0, a uniform world, any number of samples) must equal, pass for
pass, the frames of the same compiled camera kernel followed by the numpy shading (the kernel's
tiles switched off: core.render.tile's own path), and the all-numpy frames (kernels off) within
rounding; frames it must not shade are left to numpy, and the tests check that the kernel
really ran where it should.
"""

from __future__ import annotations

import dataclasses
import gc
import importlib
import weakref

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.kernels import lambert_shading as fused  # noqa: E402
from core.kernels import loader  # noqa: E402
from core.materials import EMISSION, PRINCIPLED, Materials  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import (  # noqa: E402
    DEFAULT_PASSES,
    Camera,
    Ellipsoids,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SpotLight,
    SunLight,
    World,
)

tile_module = importlib.import_module("core.render.tile")
ALL_PASSES = DEFAULT_PASSES
SKY = (0.3, 0.35, 0.4)  # a uniform world bright enough to light the spheres visibly


def at(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def cluster(m=300, seed=0):
    """m spheres (radius 0.1-0.5) in a 6-unit box, with colours, pass indices and ids."""
    rng = np.random.default_rng(seed)
    return Spheres(
        rng.uniform(-3, 3, (m, 3)),
        rng.uniform(0.1, 0.5, m),
        rng.uniform(0.1, 0.9, (m, 3)),
        pass_index=rng.integers(0, 5, m),
        object_id=np.arange(m) * 3 + 1,
    )


def scene_of(spheres, lights, eye=(0.0, -1.0, 11.0), world=(0.02, 0.03, 0.04), **world_kw):
    """The spheres seen from ``eye`` under ``lights``; the world's colour is the background
    (settings with world_samples 0: it lights nothing, or a black world)."""
    camera = Camera(at(*eye), lens=30, resolution_x=96, resolution_y=64)
    return Scene(camera, spheres, lights=lights, world=World(world, **world_kw))


def two_lights():
    return [
        PointLight(at(4.0, 5.0, 6.0), energy=900.0, color=(1.0, 0.8, 0.6)),
        PointLight(at(-5.0, 1.0, 3.0), energy=400.0, cast_shadow=False, normalize=False),
    ]


def sun(energy=2.5):
    """A sun of angle 0 shining down and sideways (its shadows fall across the cluster)."""
    m = np.eye(4)
    m[:3, :3] = [[0.8, 0.0, 0.6], [0.36, 0.8, -0.48], [-0.48, 0.6, 0.64]]
    return SunLight(m, energy=energy, color=(1.0, 0.95, 0.9))


def soft(radius=0.6, where=None):
    """A point light with a radius (Cycles' disk facing each point: soft shadows)."""
    return PointLight(at(4.0, 5.0, 6.0) if where is None else where, energy=900.0, radius=radius)


def three_lights():
    return [
        PointLight(at(4.0, 5.0, 6.0), energy=500.0),
        PointLight(at(-5.0, 1.0, 3.0), energy=400.0),
        PointLight(at(0.0, -6.0, -2.0), energy=300.0),
    ]


class Spy:
    """Counts the tiles the kernel shaded (LambertShading.shade returning True)."""

    def __init__(self, monkeypatch):
        self.shaded = 0
        original = fused.LambertShading.shade

        def shade(plan, *args, **kwargs):
            done = original(plan, *args, **kwargs)
            self.shaded += bool(done)
            return done

        monkeypatch.setattr(fused.LambertShading, "shade", shade)


def unfused(monkeypatch, scene, settings):
    """The frame with the kernel's tiles switched off: the compiled camera, numpy shading."""
    with monkeypatch.context() as m:
        m.setattr(tile_module, "lambert_shading", lambda *args: None)
        return render(scene, settings, workers=2)


def numpy_only(scene, settings):
    loader.switch_off(True)
    try:
        return render(scene, settings, workers=2)
    finally:
        loader.switch_off(False)


def assert_same_frames(ours, reference, colour_tol=0.0):
    assert set(ours.passes) == set(reference.passes)
    for key, image in ours.passes.items():
        expected = reference.passes[key]
        assert image.dtype == expected.dtype, key
        if key in ("combined", "normal") and colour_tol:
            np.testing.assert_allclose(image, expected, rtol=0, atol=colour_tol, err_msg=key)
        else:
            np.testing.assert_array_equal(image, expected, err_msg=key)


CASES = {
    "two lights, all passes": dict(),
    "Combined alone": dict(passes=("combined",)),
    "small tiles": dict(tile_size=24),
    "shadows off": dict(shadows=False),
    "three shadowed lights": dict(lights=three_lights),
    "a sun": dict(lights=lambda: [sun()]),
    "a sun and point lights": dict(lights=lambda: [sun(), *two_lights()]),
    "anti-aliased": dict(samples=5),
    "world light": dict(world_samples=1, world=SKY),
    "world light, 3 samples a point, anti-aliased": dict(
        world_samples=3, samples=4, seed=5, world=SKY
    ),
    "world light and a sun": dict(world_samples=2, lights=lambda: [sun()], world=SKY),
    "a light with a radius": dict(lights=lambda: [soft()], light_samples=6),
    "lights with a radius, world light, anti-aliased": dict(
        lights=lambda: [soft(), sun(), soft(0.2, at(-4.0, 2.0, 1.0))],
        light_samples=2,
        samples=3,
        world_samples=1,
        world=SKY,
        seed=3,
    ),
    "anti-aliased sun, Combined alone": dict(
        samples=3, lights=lambda: [sun()], passes=("combined",)
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_frames_equal_the_numpy_shading(monkeypatch, case):
    options = dict(CASES[case])
    world = options.pop("world", (0.02, 0.03, 0.04))
    scene = scene_of(cluster(), options.pop("lights", two_lights)(), world=world)
    settings = RenderSettings(**{"passes": ALL_PASSES, "world_samples": 0, **options})
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0  # the kernel shaded the tiles
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    assert_same_frames(ours, numpy_only(scene, settings), colour_tol=1e-6)
    if ours.sphere_id is not None:
        lit = ours.combined[..., :3][ours.sphere_id >= 0]
        assert lit.max() > 0.05
        if not settings.world_samples:  # lit and shadowed pixels both (the world lights all)
            assert (lit.sum(axis=1) == 0).mean() > 0.01


@pytest.mark.parametrize("samples", [1, 4])
def test_back_faces_transparent_film_and_the_light_inside_the_cluster(monkeypatch, samples):
    """The eye inside a sphere (its inside seen: normals turned to the eye), a transparent film
    (alpha 1 on hits, 0 elsewhere), a light among the spheres (shadows all round its map)."""
    s = cluster(m=200, seed=3)
    centers = np.vstack([s.centers, [[0.0, -1.0, 11.0]]])
    radii = np.append(s.radii, 30.0)  # holds the eye and every other sphere
    colors = np.vstack([s.colors, [[0.5, 0.5, 0.5]]])
    big = Spheres(centers, radii, colors)
    lights = [PointLight(at(0.2, 0.1, 0.3), energy=300.0), *two_lights()]
    scene = scene_of(big, lights, film_transparent=True)
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=samples)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    assert_same_frames(ours, numpy_only(scene, settings), colour_tol=1e-6)
    assert (ours.sphere_id == len(radii) - 1).any()  # the big sphere's inside is seen


@pytest.mark.parametrize(
    "change",
    [
        "sphere spot",
        "sphere light",
        "principled under an environment texture",
        "emission BSDF",
        "environment texture",
        "ao",
        "ellipsoid",
        "few spheres",
    ],
)
def test_other_frames_are_left_to_numpy(monkeypatch, change):
    """What the kernel does not shade takes the numpy path: no tile through the kernel, and the
    frame is core.render.tile's own."""
    spheres, lights = cluster(), two_lights()
    settings = RenderSettings(passes=ALL_PASSES, samples=1)
    kw = {}
    ellipsoids = Ellipsoids(np.zeros((0, 4, 4)))
    camera_type = "PERSP"
    if change == "sphere spot":  # a spot with a radius that emits as a sphere
        lights = [SpotLight(at(4.0, 5.0, 6.0), energy=900.0, radius=0.3, soft_falloff=False)]
    elif change == "sphere light":  # a point light with a radius that emits as a sphere
        lights = [PointLight(at(4.0, 5.0, 6.0), energy=900.0, radius=0.3, soft_falloff=False)]
    elif change == "principled under an environment texture":  # sampled with the BSDF and map
        kw["materials"] = Materials(kind=[PRINCIPLED], roughness=0.3)
        sky = np.linspace(0.1, 1.0, 8 * 16 * 3).reshape(8, 16, 3)
        kw["world"] = World(texture=sky, film_transparent=True)
    elif change == "emission BSDF":  # an Emission shader of strength 0: no reflection
        kw["materials"] = Materials(kind=[EMISSION])
    elif change == "environment texture":  # its light is sampled with the BSDF
        sky = np.linspace(0.1, 1.0, 8 * 16 * 3).reshape(8, 16, 3)
        kw["world"] = World(texture=sky, film_transparent=True)
    elif change == "ao":
        settings = dataclasses.replace(settings, passes=(*ALL_PASSES, "ao"))
    elif change == "ellipsoid":
        ellipsoids = Ellipsoids(at(0.0, 0.0, -2.0)[None] * np.array([1.5, 1.0, 0.5, 1.0]))
    elif change == "few spheres":  # too few for the kept cube maps that shadows need
        spheres = cluster(m=20)
    camera = Camera(at(0.0, -1.0, 11.0), type=camera_type, ortho_scale=9.0, lens=30,
                    resolution_x=64, resolution_y=48)  # fmt: skip
    world = kw.pop("world", World((0.0, 0.0, 0.0)))
    scene = Scene(camera, spheres, lights=lights, world=world, ellipsoids=ellipsoids, **kw)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded == 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))


@pytest.mark.parametrize("shadows", [False, True])
def test_few_spheres_take_the_kernel_without_point_lights_shadows(monkeypatch, shadows):
    """Below the kept cube maps' sphere count, frames without point lights' shadow rays: no
    shadows at all, or a sun's (through the grid)."""
    lights = two_lights() if not shadows else [sun(), two_lights()[1]]
    scene = scene_of(cluster(m=20), lights, world=(0.0, 0.0, 0.0))
    settings = RenderSettings(passes=ALL_PASSES, shadows=shadows)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))


def test_not_applicable_without_kernels_or_lights_of_another_kind():
    scene = scene_of(cluster(), two_lights())
    backend = AnalyticBackend.from_scene(scene)
    settings = RenderSettings(world_samples=0)
    assert fused.lambert_shading(scene, settings, backend) is not None
    loader.switch_off(True)
    try:
        assert fused.lambert_shading(scene, settings, backend) is None
    finally:
        loader.switch_off(False)
    spot = scene_of(cluster(), [SpotLight(at(0.0, 0.0, 5.0), radius=0.3, soft_falloff=False)])
    assert fused.lambert_shading(spot, settings, AnalyticBackend.from_scene(spot)) is None


def test_stacked_maps_of_several_shadowed_lights():
    """Three shadowed lights: their cube maps stacked into one set of tables, each light's
    cells and rows found from its bases."""
    lights = three_lights()
    scene = scene_of(cluster(), lights)
    backend = AnalyticBackend.from_scene(scene)
    tables = fused.light_tables(backend, lights, [True, True, True], RenderSettings())
    sizes = [len(backend.point_map(li.position).kernel_tables().items) for li in lights]
    assert len(tables.items) == sum(sizes)
    assert list(tables.row_base) == [0, backend.m, 2 * backend.m]
    assert tables.free.shape == (3, backend.m)
    for i, li in enumerate(lights):
        np.testing.assert_array_equal(tables.free[i], backend.point_map(li.position).unshadowed())


def test_a_frame_without_lights(monkeypatch):
    """No light at all: the spheres black in front of the world, their data passes written."""
    scene = scene_of(cluster(), [])
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    hit = ours.sphere_id >= 0
    assert hit.any() and not ours.combined[..., :3][hit].any()


def test_disk_samples_outside_the_maps_reach_test_every_sphere():
    """A light's samples lie within its kept map's reach by construction; one that did not would
    be tested against every sphere: the same visibility as through the map."""
    scene = scene_of(cluster(), [soft()])
    backend = AnalyticBackend.from_scene(scene)
    settings = RenderSettings(light_samples=8)
    tab = fused.light_tables(backend, scene.lights, [True], settings)
    kernel = loader.kernels().lambert
    rng = np.random.default_rng(5)
    s = backend.spheres
    j = rng.integers(0, len(s.radii), 400)
    n = rng.normal(size=(400, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    p = s.centers[j] + n * s.radii[j, None]
    nowhere = tab.lights.copy()
    nowhere[:, 11] = -1.0  # no sample within reach: every one tested against all spheres
    means = {}
    cube = (tab.rotation, tab.turn, tab.faces, tab.cell_base, tab.row_base, tab.start, tab.items)
    cube += (tab.next_bound, tab.rows)
    for name, lights in (("map", tab.lights), ("all spheres", nowhere)):
        means[name] = [
            kernel.soft_light(
                0,
                *p[i],
                *n[i],
                backend.scale[j[i]],
                0.25,
                0.75,
                lights,
                True,
                2**-40,
                tab.base,
                cube,
                tab.grid,
                s.centers,
                s.radii,
            )  # fmt: skip
            for i in range(len(p))
        ]
    np.testing.assert_array_equal(means["map"], means["all spheres"])
    values = np.array(means["map"])
    assert (values == 0).mean() > 0.05 and (values > 0).mean() > 0.1  # shadowed and lit


def test_a_kept_plan_does_not_keep_its_backend_alive():
    """The plans are kept per backend (weakly): a frame's backend, with its cube maps and grid,
    is freed once the frame is done, plan or not (else every render would leak its maps)."""
    scene = scene_of(cluster(), [sun(), *two_lights(), soft()], world=SKY)
    backend = AnalyticBackend.from_scene(scene)
    plan = fused.lambert_shading(scene, RenderSettings(world_samples=1), backend)
    assert plan is not None
    gone = weakref.ref(backend)
    del backend
    gc.collect()
    assert gone() is None
