"""The Lambert tiles' kernel (core.kernels.lambert_shading) on Principled and Glossy spheres:
frames with those BSDFs (one material, or a mix with Diffuse spheres, a row per sphere) under
hard point lights, a point light with a radius, a sun and a uniform world's light, with one
sample per pixel or several, must equal the numpy shading's frames (the kernel's tiles switched
off) within 1e-6 in colour and exactly in every other pass, the kernel having shaded the tiles;
an environment texture lighting the surfaces leaves such frames to numpy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from test_lambert_shading import (  # noqa: E402
    ALL_PASSES,
    SKY,
    Spy,
    at,
    cluster,
    numpy_only,
    scene_of,
    soft,
    sun,
    two_lights,
    unfused,
)

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.kernels import lambert_shading as fused  # noqa: E402
from core.materials import DIFFUSE, GLOSSY, PRINCIPLED, Materials  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import RenderSettings, Scene, Spheres, World  # noqa: E402

MATERIALS = {
    "default Principled": (Materials(kind=[PRINCIPLED]), None),
    "Principled, varied": (
        Materials(
            kind=[PRINCIPLED] * 5,
            metallic=[0.0, 0.5, 1.0, 0.0, 0.2],
            roughness=[0.3, 0.6, 0.2, 0.0, 1.0],
            ior=[1.5, 2.2, 1.5, 0.8, 1.33],
            specular_ior_level=[0.5, 0.8, 0.5, 0.3, 0.5],
            specular_tint=[(1, 1, 1), (1, 0.6, 0.3), (0.9, 0.9, 1.0), (1, 1, 1), (1, 1, 1)],
            distribution=[1, 1, 1, 0, 0],
        ),
        5,
    ),
    "Glossy": (Materials(kind=[GLOSSY, GLOSSY], roughness=[0.25, 0.7], distribution=[1, 0]), 2),
    "Diffuse, Principled and Glossy": (
        Materials(
            kind=[DIFFUSE, PRINCIPLED, GLOSSY, PRINCIPLED], roughness=0.4, metallic=[0, 0, 0, 1]
        ),
        4,
    ),
}
LIGHTS = {"hard point lights": two_lights, "disk light": lambda: [soft()], "sun": lambda: [sun()]}


def spheres_with(materials, rows):
    """The cluster, each sphere given one of ``rows`` material rows (None: all row 0)."""
    s = cluster()
    material = None if rows is None else np.random.default_rng(7).integers(0, rows, len(s))
    return Spheres(s.centers, s.radii, s.colors, s.pass_index, s.object_id, material)


def frame(materials, rows, lights, world=(0.02, 0.03, 0.04)):
    base = scene_of(cluster(), lights, world=world)
    spheres = spheres_with(materials, rows)
    return Scene(base.camera, spheres, lights=lights, world=base.world, materials=materials)


def assert_close_frames(ours, reference, tol=1e-6):
    assert set(ours.passes) == set(reference.passes)
    for key, image in ours.passes.items():
        expected = reference.passes[key]
        assert image.dtype == expected.dtype, key
        if key in ("combined", "normal"):
            np.testing.assert_allclose(image, expected, rtol=tol, atol=tol, err_msg=key)
        else:
            np.testing.assert_array_equal(image, expected, err_msg=key)


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("light", list(LIGHTS))
@pytest.mark.parametrize("material", list(MATERIALS))
def test_frames_equal_the_numpy_shading(monkeypatch, material, light, samples):
    materials, rows = MATERIALS[material]
    scene = frame(materials, rows, LIGHTS[light]())
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=samples, light_samples=3)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0  # the kernel shaded the tiles
    assert_close_frames(ours, unfused(monkeypatch, scene, settings))
    lit = ours.combined[..., :3][ours.sphere_id >= 0]
    assert lit.max() > 0.05 and (lit.sum(axis=1) == 0).mean() > 0.01  # lit and shadowed


def test_all_numpy_frame():
    """Against the frame without any compiled kernel (numpy camera too)."""
    materials, rows = MATERIALS["Diffuse, Principled and Glossy"]
    scene = frame(materials, rows, [soft(), sun(), *two_lights()])
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=2, light_samples=2)
    assert_close_frames(render(scene, settings, workers=2), numpy_only(scene, settings))


@pytest.mark.parametrize("material", ["default Principled", "Glossy"])
def test_an_environment_texture_leaves_them_to_numpy(monkeypatch, material):
    """A world lighting the surfaces through a texture: sampled with the BSDF and the map, with
    the power heuristic (numpy's); the same frame under a uniform world: the kernel's."""
    materials, rows = MATERIALS[material]
    scene = frame(materials, rows, two_lights())
    sky = np.linspace(0.1, 1.0, 8 * 16 * 3).reshape(8, 16, 3)
    textured = Scene(
        scene.camera, scene.spheres, lights=scene.lights, materials=materials,
        world=World(texture=sky, film_transparent=True),
    )  # fmt: skip
    settings = RenderSettings(passes=ALL_PASSES, world_samples=1)
    spy = Spy(monkeypatch)
    ours = render(textured, settings, workers=2)
    assert spy.shaded == 0
    assert_close_frames(ours, unfused(monkeypatch, textured, settings), tol=0)
    uniform = Scene(
        scene.camera, scene.spheres, lights=scene.lights, materials=materials, world=World(SKY)
    )
    render(uniform, settings, workers=2)
    assert spy.shaded > 0


def test_a_black_world_still_takes_the_kernel(monkeypatch):
    """World samples asked for but a black world: it lights nothing, the kernel shades."""
    materials, rows = MATERIALS["default Principled"]
    scene = frame(materials, rows, two_lights(), world=(0.0, 0.0, 0.0))
    settings = RenderSettings(passes=ALL_PASSES, world_samples=1)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_close_frames(ours, unfused(monkeypatch, scene, settings))


@pytest.mark.parametrize("samples", [1, 4])
def test_back_faces_and_a_transparent_film(monkeypatch, samples):
    """The eye inside a metallic sphere (its inside seen: normals and view directions on the
    eye's side), a transparent film, a light among the spheres."""
    s = cluster(m=200, seed=3)
    centers = np.vstack([s.centers, [[0.0, -1.0, 11.0]]])
    radii = np.append(s.radii, 30.0)  # holds the eye and every other sphere
    colors = np.vstack([s.colors, [[0.9, 0.6, 0.3]]])
    material = np.append(np.random.default_rng(2).integers(0, 3, 200), 3)
    materials = Materials(
        kind=[DIFFUSE, PRINCIPLED, GLOSSY, PRINCIPLED], roughness=[0.5, 0.3, 0.2, 0.4],
        metallic=[0.0, 0.0, 0.0, 1.0],
    )  # fmt: skip
    lights = [soft(0.3, at(0.2, 0.1, 0.3)), *two_lights()]
    base = scene_of(cluster(), lights, film_transparent=True)
    scene = Scene(
        base.camera, Spheres(centers, radii, colors, material=material), lights=lights,
        world=base.world, materials=materials,
    )  # fmt: skip
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=samples, light_samples=2)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_close_frames(ours, unfused(monkeypatch, scene, settings))
    inside = ours.sphere_id == len(radii) - 1
    assert inside.any() and ours.combined[..., :3][inside].max() > 0


def test_plans_are_kept_per_material_table():
    """Every tile asks for the frame's plan: the same table gives the kept plan, a table with
    other parameters its own (the BSDF constants are the plan's)."""
    materials, rows = MATERIALS["Principled, varied"]
    scene = frame(materials, rows, two_lights())
    backend = AnalyticBackend.from_scene(scene)
    settings = RenderSettings(world_samples=0)
    plan = fused.lambert_shading(scene, settings, backend)
    assert plan is not None and plan is fused.lambert_shading(scene, settings, backend)
    rougher = dataclasses.replace(materials, roughness=materials.roughness * 0.5)
    other = Scene(scene.camera, scene.spheres, lights=scene.lights, materials=rougher)
    again = fused.lambert_shading(other, settings, backend)
    assert again is not None and again is not plan
    assert not np.array_equal(again.surfaces[1], plan.surfaces[1])
    lambert = Scene(scene.camera, cluster(), lights=scene.lights)
    plain = fused.lambert_shading(lambert, settings, AnalyticBackend.from_scene(lambert))
    assert plain.surfaces[1].shape == (0, 0)  # Lambert spheres alone: no BSDF rows


WORLD_CASES = {
    "world light alone": dict(lights=list),
    "world light and hard point lights": dict(lights=two_lights, world_samples=2),
    "world light, disk and sun, anti-aliased": dict(
        lights=lambda: [soft(), sun()], world_samples=2, samples=3, light_samples=2, seed=4
    ),
    "world light, small tiles (some of Diffuse spheres alone)": dict(
        lights=two_lights, tile_size=8
    ),
}


@pytest.mark.parametrize("case", list(WORLD_CASES))
@pytest.mark.parametrize("material", list(MATERIALS))
def test_world_lit_frames_equal_the_numpy_shading(monkeypatch, material, case):
    """A uniform world that lights the surfaces: BSDF samples at every hit of a tile that has
    any BSDF hit, cosine-weighted rays in the others, as core.render.world_light."""
    options = dict(WORLD_CASES[case])
    materials, rows = MATERIALS[material]
    scene = frame(materials, rows, options.pop("lights")(), world=SKY)
    settings = RenderSettings(**{"passes": ALL_PASSES, "world_samples": 1, **options})
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_close_frames(ours, unfused(monkeypatch, scene, settings))
