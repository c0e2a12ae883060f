"""An area light of size 0 against real Cycles (PyPI bpy) at Max Bounces 0.

Cycles leaves an area light of area 0 out of the scene (``Light::has_contribution``): a size of
0, or a size_y of 0 for a rectangle or ellipse, lights nothing, while one of size 1e-4 lights
the scene as a small Lambertian emitter. Ours does the same: black where Cycles is black, and
within 2 % of Cycles for the tiny one.
"""

import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import interior, render_cycles  # noqa: E402

from core.render import render  # noqa: E402
from core.scene import AreaLight, Camera, RenderSettings, Scene, Spheres, World  # noqa: E402

SPHERES = Spheres([[0.0, 0, -50.0], [0.0, 0, 1.0]], [50.0, 1.0], [[0.8, 0.8, 0.8], [0.8, 0.6, 0.4]])
CAMERA = Camera(look_at((0, -6, 2), (0, 0, 0.5)), resolution_x=48, resolution_y=36)
DARK = World((0.0, 0.0, 0.0), 0.0)
SOURCE = look_at((1, -3, 3), (0, 0, 0))
ZERO = {
    "square_size_0": dict(shape="SQUARE", size=0.0),
    "disk_size_0": dict(shape="DISK", size=0.0),
    "rectangle_size_y_0": dict(shape="RECTANGLE", size=1.0, size_y=0.0),
    "ellipse_size_0": dict(shape="ELLIPSE", size=0.0, size_y=0.5),
}


def renders(shape):
    scene = Scene(CAMERA, SPHERES, lights=[AreaLight(SOURCE, energy=500, **shape)], world=DARK)
    ours = render(scene, RenderSettings(samples=4, light_samples=4), workers=1)
    return ours, render_cycles(scene, samples=4)


@pytest.mark.parametrize("name", sorted(ZERO))
def test_area_light_of_size_zero_lights_nothing_in_both(name):
    ours, cycles = renders(ZERO[name])
    assert (cycles[..., :3] == 0).all()
    assert (ours.combined[..., :3] == 0).all()


def test_a_tiny_area_light_lights_as_in_cycles():
    ours, cycles = renders(dict(shape="SQUARE", size=1e-4))
    inner = interior(ours.sphere_id)
    a = ours.combined[..., :3][inner].mean(axis=1)
    b = cycles[..., :3][inner].mean(axis=1)
    lit = b > 0.2 * b.max()
    assert lit.sum() > 100
    assert abs(a[lit].mean() / b[lit].mean() - 1) < 0.02
