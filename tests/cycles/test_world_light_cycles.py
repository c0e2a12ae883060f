"""World light and the AO pass against real Cycles (PyPI bpy) at Max Bounces 0.

A uniform world lights the spheres with occlusion (Cycles' BSDF rays stopped by the next
surface); spheres rest on a large ground sphere and near each other, so contacts darken. Both
renders converge (Cycles 256 spp; ours 32 spp × 16 world rays), compared on sphere interiors.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import at, interior, render_cycles_passes  # noqa: E402

from core.render import render  # noqa: E402
from core.scene import (  # noqa: E402
    DEFAULT_PASSES,
    Camera,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    World,
)

GROUND_AND_SPHERES = Spheres(
    [[0.0, 0, -50.0], [0.0, 0, 1.0], [1.5, -0.6, 0.5], [-1.4, 0.8, 0.45]],
    [50.0, 1.0, 0.5, 0.45],
    [[0.8, 0.8, 0.8], [0.8, 0.6, 0.4], [0.3, 0.7, 0.9], [0.9, 0.9, 0.9]],
)
CAMERA = Camera(look_at((0.5, -7, 2.5), (0, 0, 0.6)), resolution_x=64, resolution_y=48)
WORLD = World((0.3, 0.4, 0.5), strength=1.5)
AO_DISTANCE = 1.0
LAMPS = {"no_lamp": [], "point_lamp": [PointLight(at((2, -3, 4)), energy=300)]}


@pytest.fixture(scope="module", params=sorted(LAMPS))
def renders(request):
    """(ours, Cycles' passes) of the ground-and-spheres scene under the uniform world."""
    scene = Scene(CAMERA, GROUND_AND_SPHERES, lights=LAMPS[request.param], world=WORLD)
    cycles = render_cycles_passes(scene, samples=256, ao_distance=AO_DISTANCE)
    settings = RenderSettings(
        samples=32,
        world_samples=16,
        ao_samples=4,
        ao_distance=AO_DISTANCE,
        passes=(*DEFAULT_PASSES, "ao"),
    )
    return render(scene, settings, workers=1), cycles


def test_world_light_matches_cycles_on_sphere_interiors(renders):
    ours, cycles = renders
    inner = interior(ours.sphere_id)
    for sphere in range(len(GROUND_AND_SPHERES)):
        region = inner & (ours.sphere_id == sphere)
        assert region.sum() > 20
        a = ours.combined[..., :3][region].mean()
        b = cycles["combined"][..., :3][region].mean()
        assert abs(a / b - 1) < 0.02, sphere
    a = ours.combined[..., :3][inner].mean(axis=1)
    b = cycles["combined"][..., :3][inner].mean(axis=1)
    assert abs(a.mean() / b.mean() - 1) < 0.02 and abs(np.median(a / b - 1)) < 0.01


def test_contacts_are_darker_in_both(renders):
    """The ground near the big sphere's contact gets less world light than open ground."""
    ours, cycles = renders
    ground = interior(ours.sphere_id) & (ours.sphere_id == 0)
    rows, cols = np.nonzero(ground)
    contact = ground & (np.abs(np.arange(CAMERA.width) - CAMERA.width // 2) < 4)[None, :]
    for image in (ours.combined, cycles["combined"]):
        near = image[..., :3][contact].mean(axis=1).min()
        assert near < 0.8 * image[..., :3][ground].mean(axis=1).max()
    assert len(rows) > 100 and contact.any()


def test_ao_pass_matches_cycles(renders):
    """Cycles' AO pass: the unoccluded fraction within the World's AO distance, averaged over
    the pixel's samples (0 where they miss), grey."""
    ours, cycles = renders
    inner = interior(ours.sphere_id)
    a, b = ours.ao[..., 0], cycles["ao"][..., 0]
    assert np.array_equal(ours.ao[..., 1], a) and np.array_equal(cycles["ao"][..., 2], b)
    assert b[inner].min() < 0.5  # contacts occlude within the distance
    assert abs(a[inner].mean() / b[inner].mean() - 1) < 0.02
    assert abs(a.mean() / b.mean() - 1) < 0.02  # edges too: times the pixel's coverage
