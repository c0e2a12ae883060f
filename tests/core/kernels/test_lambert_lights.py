"""The Lambert kernel's spot lights, area lights and suns with an angle against the numpy path.

Spots (radius 0 or a disk, any blend, a scaled cone), area lights (every shape, spread,
normalize, size 0) and suns with an angle (Blender's default, wide, not normalized) must give
frames equal, pass for pass, to the compiled camera followed by
the numpy shading, and to the all-numpy frames within rounding, as the kernel's other lights
(test_lambert_shading); the tests check that the kernel really shaded the tiles, and that the
lights both lit and shadowed pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from test_lambert_shading import (  # noqa: E402
    ALL_PASSES,
    SKY,
    Spy,
    assert_same_frames,
    at,
    cluster,
    numpy_only,
    scene_of,
    sun,
    two_lights,
    unfused,
)

from core import lights as lt  # noqa: E402
from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.kernels import lambert_shading as fused  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import AreaLight, PointLight, RenderSettings, SpotLight, SunLight  # noqa: E402


def aimed(position, target, scale=(1.0, 1.0, 1.0)):
    """A light's matrix at ``position`` whose local -Z points at ``target`` (local axes scaled)."""
    position, target = np.asarray(position, float), np.asarray(target, float)
    back = position - target
    back /= np.linalg.norm(back)
    side = np.cross([0.0, 0.0, 1.0], back)
    side /= np.linalg.norm(side)
    up = np.cross(back, side)
    m = np.eye(4)
    m[:3, :3] = np.stack([side, up, back], axis=1) * np.asarray(scale)
    m[:3, 3] = position
    return m


def spot(**kw):
    where = kw.pop("where", (4.0, 5.0, 6.0))
    scale = kw.pop("scale", (1.0, 1.0, 1.0))
    options = {"energy": 2500.0, "spot_size": 0.7, "spot_blend": 0.3, **kw}
    return SpotLight(aimed(where, (0.5, 0.0, 0.0), scale), **options)


def area(**kw):
    where = kw.pop("where", (3.0, 4.0, 7.0))
    scale = kw.pop("scale", (1.0, 1.0, 1.0))
    return AreaLight(aimed(where, (0.0, 0.0, 0.0), scale), **{"energy": 1500.0, **kw})


BLENDER_SUN_ANGLE = np.radians(0.526)  # a new sun's angle in Blender


def wide_sun(angle=BLENDER_SUN_ANGLE, **kw):
    """A sun with an angle shining down and sideways (soft shadow edges across the cluster)."""
    return SunLight(sun().matrix_world, **{"energy": 2.5, "angle": angle, **kw})


CASES = {
    "Blender's default sun": dict(lights=lambda: [wide_sun()], light_samples=2),
    "a wide sun": dict(lights=lambda: [wide_sun(0.3)], light_samples=4),
    "a wide sun, not normalized, and a point light": dict(
        lights=lambda: [wide_sun(0.2, normalize=False, energy=0.05), two_lights()[0]],
        light_samples=3,
    ),
    "a spot": dict(lights=lambda: [spot()]),
    "a hard-edged spot": dict(lights=lambda: [spot(spot_blend=0.0)]),
    "a scaled spot (an elliptic cone)": dict(lights=lambda: [spot(scale=(1.0, 2.5, 1.0))]),
    "a spot with a radius": dict(lights=lambda: [spot(radius=0.4)], light_samples=4),
    "a spot without shadows, a point light": dict(
        lights=lambda: [spot(cast_shadow=False), PointLight(at(-5.0, 1.0, 3.0), energy=400.0)]
    ),
    "a square area light": dict(lights=lambda: [area(size=1.5)], light_samples=4),
    "a rectangle, scaled": dict(
        lights=lambda: [area(shape="RECTANGLE", size=2.0, size_y=0.5, scale=(1.0, 1.5, 1.0))],
        light_samples=3,
    ),
    "a disk area light": dict(lights=lambda: [area(shape="DISK", size=1.2)], light_samples=4),
    "an ellipse, not normalized": dict(
        lights=lambda: [area(shape="ELLIPSE", size=1.5, size_y=0.7, normalize=False, energy=40.0)],
        light_samples=3,
    ),
    "a narrow spread": dict(lights=lambda: [area(size=2.0, spread=0.6)], light_samples=4),
    "a tiny spread": dict(lights=lambda: [area(size=2.0, spread=0.05)], light_samples=4),
    "an area light of size 0 and a spot": dict(lights=lambda: [area(size=0.0), spot()]),
    "area, spot and suns, world light, anti-aliased": dict(
        lights=lambda: [area(size=1.0), spot(radius=0.2), sun(), wide_sun(0.1)],
        light_samples=2,
        samples=3,
        world_samples=1,
        world=SKY,
        seed=4,
    ),
    "area light, anti-aliased, Combined alone": dict(
        lights=lambda: [area(size=1.0)], samples=4, passes=("combined",), light_samples=1
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_frames_equal_the_numpy_shading(monkeypatch, case):
    options = dict(CASES[case])
    world = options.pop("world", (0.02, 0.03, 0.04))
    scene = scene_of(cluster(), options.pop("lights")(), world=world)
    settings = RenderSettings(**{"passes": ALL_PASSES, "world_samples": 0, **options})
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0  # the kernel shaded the tiles
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    assert_same_frames(ours, numpy_only(scene, settings), colour_tol=1e-6)
    if ours.sphere_id is not None:
        lit = ours.combined[..., :3][ours.sphere_id >= 0]
        assert lit.max() > 0.02
        if not settings.world_samples:  # lit and unlit pixels both (cone, shadows, back side)
            assert (lit.sum(axis=1) == 0).mean() > 0.01


def test_lights_still_left_to_numpy():
    """A sphere-emitting spot (soft falloff off, with a radius) is not the kernel's."""
    settings = RenderSettings(world_samples=0)
    sphere_spot = scene_of(cluster(), [spot(radius=0.3, soft_falloff=False)])
    assert (
        fused.lambert_shading(sphere_spot, settings, AnalyticBackend.from_scene(sphere_spot))
        is None
    )


def test_the_light_rows_are_the_numpy_lights_numbers():
    """area_row and spot_row hold what core.lights computes (extent, normal, cone frame)."""
    light = area(shape="RECTANGLE", size=2.0, size_y=0.5, scale=(1.0, 1.5, 1.0), spread=1.0)
    row = fused.area_row(light)
    axis_u, len_u, axis_v, len_v, size = lt.area_extent(light)
    np.testing.assert_array_equal(row[:8], [len_u, *axis_u, len_v, *axis_v])
    np.testing.assert_array_equal(row[8:11], light.direction)
    assert row[11] == 0.0 and row[13] == size and row[14] == 2.0  # a rectangle, a soft box
    assert fused.area_row(area(size=0.0)) is None
    cone = spot(scale=(1.0, 2.0, 1.0))
    np.testing.assert_array_equal(fused.spot_row(cone)[1:10], lt.spot_frame(cone).ravel())


def test_a_lights_shape_makes_a_plan_of_its_own():
    """Plans are kept per backend and lights: lights that differ only in their shape (a sun's
    angle, a spot's cone, an area light's size) get plans of their own."""
    base = scene_of(cluster(), [wide_sun(0.0)])
    backend = AnalyticBackend.from_scene(base)
    settings = RenderSettings(world_samples=0)
    seen = set()
    for lights in ([wide_sun(0.0)], [wide_sun(0.2)], [spot()], [spot(spot_size=1.0)]):
        plan = fused.lambert_shading(scene_of(cluster(), lights), settings, backend)
        seen.add(tuple(plan.tables.lights[0]))
    for size in (1.0, 2.0):
        plan = fused.lambert_shading(scene_of(cluster(), [area(size=size)]), settings, backend)
        seen.add(tuple(plan.tables.lights[0]))
    assert len(seen) == 6
