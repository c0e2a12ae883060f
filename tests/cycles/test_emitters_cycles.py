"""Emissive spheres lighting their neighbours, against real Cycles (PyPI bpy) at Max Bounces 0.

Cycles' emitter is a fine UV-sphere mesh with an Emission shader (a mesh light: next-event
estimation plus BSDF rays, MIS); ours is the same sphere, exact, in a core Scene built from the
same numbers, its light from core.emitters.scene_with_emitters. A diffuse sphere and a large
ground sphere receive its light, the sphere shadowing the ground. The emitter's own pixels are
left out, with the pixels next to them (what the camera sees of an emitter is not this test's
business). Both renders
converge (Cycles 256 spp; ours 16 spp × 32 light samples), compared on receiver interiors. A
ring of twelve small emitters of two colours checks the sphere sets core.emitters makes of
many emitters the same way.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

bpy = pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import (  # noqa: E402
    blender_scene,
    interior,
    rendered_rgba,
    surface_material,
)

from core.emitters import scene_with_emitters  # noqa: E402
from core.materials import DIFFUSE, EMISSION, Materials  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, Spheres, World  # noqa: E402

EMITTER_CENTER, EMITTER_RADIUS = (-0.7, -0.4, 0.9), 0.45
EMISSION_COLOR, STRENGTH = np.array([1.0, 0.85, 0.6]), 5.0
RECEIVERS = Spheres(
    [[0.0, 0, -50.0], [0.9, 0.3, 0.8]], [50.0, 0.8], [[0.8, 0.8, 0.8], [0.8, 0.6, 0.4]]
)
CAMERA = Camera(look_at((0.4, -6, 3.2), (0, 0, 0.5)), resolution_x=64, resolution_y=48)
DARK = World((0.0, 0.0, 0.0), 0.0)


def emitter_object(center, radius, color, strength):
    """A UV sphere of 128 × 64 segments with an Emission shader: a Cycles mesh light."""
    bpy.ops.mesh.primitive_uv_sphere_add(
        segments=128, ring_count=64, radius=radius, location=tuple(center)
    )
    obj = bpy.context.view_layer.objects.active
    assert np.allclose(obj.matrix_world.translation, center)

    def surface(nt):
        emission = nt.nodes.new("ShaderNodeEmission")
        emission.inputs["Color"].default_value = (*color, 1.0)
        emission.inputs["Strength"].default_value = strength
        return emission.outputs[0]

    obj.data.materials.append(surface_material("emission", surface))
    return obj


def receiver_pixels(ids):
    """Receiver interiors (``interior``) at least 3 px from any emitter pixel: Cycles' pixel
    filter spreads the bright emitters' own light over a pixel or two around them."""
    near = ids >= len(RECEIVERS)
    grown = near.copy()
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            grown |= np.roll(np.roll(near, dy, 0), dx, 1)
    return interior(ids) & ~grown


@pytest.fixture(scope="module")
def renders():
    """(ours, Cycles' combined (H, W, 4)) of the emitter lighting its receivers."""
    bs = blender_scene(Scene(CAMERA, RECEIVERS, world=DARK), samples=256)
    emitter_object(EMITTER_CENTER, EMITTER_RADIUS, EMISSION_COLOR, STRENGTH)
    cycles = rendered_rgba(bs)
    spheres = Spheres(
        [*RECEIVERS.centers, EMITTER_CENTER],
        [*RECEIVERS.radii, EMITTER_RADIUS],
        [*RECEIVERS.colors, [1.0, 1.0, 1.0]],
        material=[0, 0, 1],
    )
    materials = Materials(kind=[DIFFUSE, EMISSION], emission=[[0, 0, 0], EMISSION_COLOR * STRENGTH])
    scene = Scene(CAMERA, spheres, world=DARK, materials=materials)
    settings = RenderSettings(samples=16, light_samples=32)
    return render(scene_with_emitters(scene), settings, workers=1), cycles


def test_emitter_lights_its_receivers_as_in_cycles(renders):
    ours, cycles = renders
    inner = receiver_pixels(ours.sphere_id)
    for sphere in range(len(RECEIVERS)):
        region = inner & (ours.sphere_id == sphere)
        a = ours.combined[..., :3][region].mean(axis=1)
        b = cycles[..., :3][region].mean(axis=1)
        lit = b > 0.05 * b.max()  # the lit part (Cycles' noise swamps the far, dark ground)
        assert lit.sum() > 50, sphere
        assert abs(a[lit].mean() / b[lit].mean() - 1) < 0.02, sphere
        assert abs(np.median(a[lit] / b[lit] - 1)) < 0.02, sphere


RING = 12  # more than core.emitters.SEPARATE_EMITTERS: ours samples them as sphere sets
RING_COLORS = np.array([[1.0, 0.5, 0.2], [0.3, 0.6, 1.0]])


@pytest.fixture(scope="module")
def ring_renders():
    """(ours, Cycles' combined) of a ring of small emitters of two colours around the diffuse
    sphere, over the ground."""
    phi = np.linspace(0, 2 * np.pi, RING, endpoint=False)
    centers = np.c_[0.9 + 1.7 * np.cos(phi), 0.3 + 1.7 * np.sin(phi), 1.0 + 0.4 * np.sin(3 * phi)]
    radii = 0.1 + 0.05 * np.cos(phi)
    which = np.arange(RING) % 2
    bs = blender_scene(Scene(CAMERA, RECEIVERS, world=DARK), samples=256)
    for c, r, m in zip(centers, radii, which, strict=True):
        emitter_object(tuple(c), r, RING_COLORS[m], STRENGTH)
    cycles = rendered_rgba(bs)
    spheres = Spheres(
        [*RECEIVERS.centers, *centers],
        [*RECEIVERS.radii, *radii],
        [*RECEIVERS.colors, *np.ones((RING, 3))],
        material=[0, 0, *(1 + which)],
    )
    emission = [[0, 0, 0], *(RING_COLORS * STRENGTH)]
    materials = Materials(kind=[DIFFUSE, EMISSION, EMISSION], emission=emission)
    scene = scene_with_emitters(Scene(CAMERA, spheres, world=DARK, materials=materials))
    assert len(scene.lights) == 2  # one sphere set per emissive material
    return render(scene, RenderSettings(samples=16, light_samples=32), workers=1), cycles


def test_a_ring_of_emitters_lights_its_receivers_as_in_cycles(ring_renders):
    """Per receiver in all (Cycles' noise on the small sphere is about 1 % a channel), and per
    colour channel over both receivers (the two colours mix differently over them)."""
    ours, cycles = ring_renders
    inner = receiver_pixels(ours.sphere_id)
    lit = np.zeros_like(inner)
    for sphere in range(len(RECEIVERS)):
        region = inner & (ours.sphere_id == sphere)
        b = cycles[..., :3].sum(axis=2)
        mine = region & (b > 0.05 * b[region].max())
        assert mine.sum() > 50, sphere
        a = ours.combined[..., :3].sum(axis=2)
        assert abs(a[mine].mean() / b[mine].mean() - 1) < 0.02, sphere
        lit |= mine
    for channel in range(3):
        ratio = ours.combined[..., channel][lit].mean() / cycles[..., channel][lit].mean()
        assert abs(ratio - 1) < 0.02, channel


def test_the_sphere_shadows_the_ground_in_both(renders):
    """Ground points behind the diffuse sphere (seen from the emitter) are darker than open
    ground at the same distance from the emitter, in both renders."""
    ours, cycles = renders
    ground = interior(ours.sphere_id) & (ours.sphere_id == 0)
    for image in (ours.combined, cycles):
        values = image[..., :3].mean(axis=2)
        assert values[ground].min() < 0.2 * values[ground].max()
