"""The world as a light (core.render.world_light): exact on an unoccluded sphere, darker at
contacts, independent of tiling and threads; the AO pass."""

import dataclasses

import numpy as np

from core.render import render
from core.scene import DEFAULT_PASSES, Camera, RenderSettings, Scene, Spheres, World

WORLD = World((0.3, 0.4, 0.5), strength=1.5)
ALBEDO = np.array([0.8, 0.6, 0.4])


def camera(width=40, height=30):
    m = np.eye(4)
    m[:3, 3] = (0.0, 0.0, 6.0)  # looking down -Z at the origin
    return Camera(m, resolution_x=width, resolution_y=height)


def test_a_lone_sphere_returns_albedo_times_world_exactly():
    scene = Scene(camera(), Spheres([[0.0, 0, 0]], [1.0], [ALBEDO]), world=WORLD)
    frame = render(scene, RenderSettings(samples=1, world_samples=3), workers=1)
    hit = frame.sphere_id >= 0
    assert hit.sum() > 100
    expected = ALBEDO * WORLD.color * WORLD.strength  # nothing occludes a convex sphere
    assert np.allclose(frame.combined[..., :3][hit], expected, rtol=1e-6)
    assert np.allclose(frame.combined[..., :3][~hit], WORLD.color * WORLD.strength)


def test_a_sphere_on_a_large_sphere_darkens_near_the_contact():
    spheres = Spheres([[0.0, 0, -20.0], [0.0, 0, 1.0]], [20.0, 1.0], [ALBEDO, ALBEDO])
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # looking along +Y, level with the contact
    m[:3, 3] = (0.0, -8.0, 1.0)
    scene = Scene(Camera(m, resolution_x=60, resolution_y=60), spheres, world=WORLD)
    frame = render(scene, RenderSettings(samples=1, world_samples=256), workers=1)
    g = frame.combined[..., 1]
    column = frame.sphere_id[:, 30]
    ball = np.flatnonzero(column == 1)
    top, bottom = ball.min(), ball.max()
    open_sky = ALBEDO[1] * WORLD.color[1] * WORLD.strength
    assert np.isclose(g[top + 1, 30], open_sky, rtol=0.05)  # its top sees nearly all the sky
    assert g[bottom - 1, 30] < 0.35 * open_sky  # its underside sees mostly the ground
    # along the ground towards the contact, the ground gets darker and darker
    ground = np.flatnonzero(column == 0)
    near, far = g[ground.min() + 1, 30], g[ground.max(), 30]
    assert near < 0.7 * far


def test_world_light_and_ao_do_not_depend_on_tiles_or_workers():
    rng = np.random.default_rng(3)
    centers = np.column_stack([rng.uniform(-2, 2, (30, 2)), rng.uniform(-1, 1, 30)])
    spheres = Spheres(centers, rng.uniform(0.2, 0.6, 30), rng.random((30, 3)))
    scene = Scene(camera(33, 21), spheres, world=WORLD)
    base = RenderSettings(
        samples=2, world_samples=3, ao_samples=2, ao_distance=0.5, passes=(*DEFAULT_PASSES, "ao")
    )
    one = render(scene, dataclasses.replace(base, tile_size=64), workers=1)
    tiled = render(scene, dataclasses.replace(base, tile_size=8), workers=2)
    for key in ("combined", "ao"):
        assert np.array_equal(getattr(one, key), getattr(tiled, key)), key
    ao = one.ao[..., 0][one.sphere_id >= 0]
    assert ao.min() < 1.0 and ao.max() == 1.0  # some points occluded within the distance


def test_black_world_or_no_world_samples_light_nothing():
    scene = Scene(camera(), Spheres([[0.0, 0, 0]], [1.0], [ALBEDO]), world=WORLD)
    frame = render(scene, RenderSettings(world_samples=0), workers=1)
    assert np.all(frame.combined[..., :3][frame.sphere_id >= 0] == 0)
    black = dataclasses.replace(scene, world=World((0, 0, 0)))
    frame = render(black, RenderSettings(world_samples=16), workers=1)
    assert np.all(frame.combined[..., :3] == 0)


def test_ao_pass_is_coverage_weighted_and_only_computed_when_asked():
    scene = Scene(camera(), Spheres([[0.0, 0, 0]], [1.0], [ALBEDO]), world=WORLD)
    plain = render(scene, RenderSettings(samples=4), workers=1)
    assert plain.ao is None
    frame = render(scene, RenderSettings(samples=4, passes=("combined", "ao")), workers=1)
    assert np.array_equal(frame.combined, plain.combined)
    ao = frame.ao[..., 0]
    assert np.all(ao[frame.combined[..., 3] == 1] >= 0)
    coverage = render(
        dataclasses.replace(scene, world=World(film_transparent=True)),
        RenderSettings(samples=4),
        workers=1,
    ).combined[..., 3]
    assert np.allclose(ao, coverage)  # a lone sphere: AO 1 wherever its samples hit
