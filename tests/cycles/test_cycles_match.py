"""Our renders against real Cycles (PyPI bpy): silhouettes to the pixel, brightness per light.

Cycles renders exact spheres (point clouds) with direct light only; see cycles_harness.py.
"""

import numpy as np
import pytest

pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import at, interior, render_cycles  # noqa: E402

from core.render import render  # noqa: E402
from core.render.camera import ray_grid  # noqa: E402
from core.scene import (  # noqa: E402
    AreaLight,
    Camera,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SpotLight,
    SunLight,
    World,
)

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]


SPHERES = Spheres(
    [[0.0, 0, 0], [1.3, -0.8, 0.6], [-1.6, 0.5, -0.4]],
    [1.0, 0.35, 0.5],
    [[0.8, 0.6, 0.4], [0.3, 0.7, 0.9], [0.9, 0.9, 0.9]],
)
CAMERA = Camera(look_at((0.5, -7, 1.5), (0, 0, 0)), resolution_x=64, resolution_y=48)

SILHOUETTE_CAMERAS = {
    "persp_shift_vertical_aspect": Camera(
        look_at((1.0, -6, 2.0), (0, 0, 0)),
        lens=35,
        sensor_fit="VERTICAL",
        shift_x=0.12,
        shift_y=-0.08,
        resolution_x=60,
        resolution_y=44,
        pixel_aspect_x=1.0,
        pixel_aspect_y=1.3,
    ),
    "ortho": Camera(
        look_at((-3, -6, 1.0), (0, 0, 0)),
        type="ORTHO",
        ortho_scale=5.0,
        resolution_x=50,
        resolution_y=40,
        resolution_percentage=120,
    ),
}


def edge_pixels(camera, spheres, tolerance=2e-3):
    """Pixels whose centre ray passes within ``tolerance``·r of some sphere's silhouette."""
    o, d = ray_grid(camera).rays()
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    near = np.zeros(len(o), dtype=bool)
    for c, r in zip(spheres.centers, spheres.radii, strict=True):
        f = c - o
        perp = np.linalg.norm(f - np.einsum("ij,ij->i", f, d)[:, None] * d, axis=1)
        near |= np.abs(perp - r) < tolerance * r
    return near.reshape(camera.height, camera.width)


@pytest.mark.parametrize("name", sorted(SILHOUETTE_CAMERAS))
def test_silhouette_matches_cycles_to_the_pixel(name):
    camera = SILHOUETTE_CAMERAS[name]
    scene = Scene(camera, SPHERES, world=World(film_transparent=True))
    cycles = render_cycles(scene, samples=1, filter_width=0.01)[..., 3] > 0.5
    ours = render(scene, RenderSettings(samples=1), workers=1).combined[..., 3] > 0.5
    assert cycles.shape == ours.shape == (camera.height, camera.width)
    assert 0.1 < ours.mean() < 0.7  # the spheres fill part of the frame
    wrong = cycles != ours
    assert wrong.sum() <= 2 and np.all(edge_pixels(camera, SPHERES)[wrong])


LIGHTS = {
    "point": PointLight(at((2, -3, 3)), energy=400),
    "point_disk_r0.5": PointLight(at((2, -3, 3)), energy=400, radius=0.5),
    "point_sphere_r0.5": PointLight(at((2, -3, 3)), energy=400, radius=0.5, soft_falloff=False),
    "sun": SunLight(look_at((0, 0, 0), (-1, 1.5, -2)), energy=3.0),
    "sun_angle": SunLight(look_at((0, 0, 0), (-1, 1.5, -2)), energy=3.0, angle=0.3),
    "spot": SpotLight(look_at((1, -4, 2.5), (0, 0, 0)), energy=800, spot_size=0.5, spot_blend=0.3),
    "spot_r0.4": SpotLight(
        look_at((1, -4, 2.5), (0, 0, 0)), energy=800, spot_size=0.5, spot_blend=0.3, radius=0.4
    ),
    "area_square": AreaLight(look_at((-1, -3, 3), (0, 0, 0)), energy=200, size=1.0),
    "area_ellipse": AreaLight(
        look_at((1, -3, 3), (0, 0, 0)), energy=200, shape="ELLIPSE", size=1.5, size_y=0.5
    ),
}
SOFT = {
    "point_disk_r0.5",
    "point_sphere_r0.5",
    "sun_angle",
    "spot_r0.4",
    "area_square",
    "area_ellipse",
}


def background(ours, color):
    """Pixels whose 3×3 neighbourhood is pure background in our render (every sample missed)."""
    pure = np.all(np.abs(ours.combined[..., :3] - color) < 1e-7, axis=2)
    inner = pure.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(pure, dy, 0), dx, 1)
    return inner


def interior_ratio(ours, cycles):
    """Ours and Cycles' brightness on sphere interiors (3×3 blocks of one sphere) that Cycles
    shows brighter than 20 % of its maximum."""
    inner = interior(ours.sphere_id)
    a = ours.combined[..., :3][inner].mean(axis=1)
    b = cycles[..., :3][inner].mean(axis=1)
    keep = b > 0.2 * b.max()
    return a[keep], b[keep]


@pytest.mark.parametrize("name", sorted(LIGHTS))
def test_direct_light_matches_cycles_within_two_percent(name):
    scene = Scene(CAMERA, SPHERES, lights=[LIGHTS[name]], world=World((0, 0, 0), 0.0))
    cycles = render_cycles(scene, samples=64 if name in SOFT else 16)
    ours = render(scene, RenderSettings(samples=16, light_samples=64), workers=1)
    a, b = interior_ratio(ours, cycles)
    assert len(a) > 150
    rel = a / b - 1
    assert abs(a.mean() / b.mean() - 1) < 0.02
    assert abs(np.median(rel)) < 0.01
    assert np.percentile(np.abs(rel), 90) < 0.03
    # the background (black world) stays black in both
    dark = background(ours, 0.0)
    assert dark.sum() > 500 and np.all(cycles[dark][:, :3] < 1e-6)


def test_world_light_matches_cycles():
    world = World((0.3, 0.4, 0.5), strength=1.5)
    scene = Scene(CAMERA, SPHERES, world=world)
    cycles = render_cycles(scene, samples=64)
    settings = RenderSettings(samples=16, world_samples=64)
    ours = render(scene, settings, workers=1)
    sky = background(ours, world.color * world.strength)
    assert sky.sum() > 500
    assert np.allclose(cycles[sky][:, :3], [0.45, 0.6, 0.75], rtol=1e-5)
    a, b = interior_ratio(ours, cycles)
    assert abs(a.mean() / b.mean() - 1) < 0.02 and abs(np.median(a / b - 1)) < 0.02
