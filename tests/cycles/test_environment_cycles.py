"""An environment-textured world against real Cycles (PyPI bpy) at Max Bounces 0.

A small float image (a sky gradient, a dark ground and a bright patch), packed into the .blend
world's Environment Texture through a Mapping node (POINT, XYZ Euler rotation), lights diffuse
spheres that occlude each other and shows behind them. Cycles converges at 256 spp; ours at 32
spp × 16 world samples (each one map sample and one BSDF sample, MIS). Compared on sphere
interiors and on background pixels away from the spheres.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

bpy = pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import blender_scene, interior, rendered_rgba  # noqa: E402
from mathutils import Euler  # noqa: E402

from core.render import render  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, Spheres, World  # noqa: E402

SPHERES = Spheres(
    [[0.0, 0, -50.0], [0.0, 0, 1.0], [1.5, -0.6, 0.5], [-1.4, 0.8, 0.45]],
    [50.0, 1.0, 0.5, 0.45],
    [[0.8, 0.8, 0.8], [0.8, 0.6, 0.4], [0.3, 0.7, 0.9], [0.9, 0.9, 0.9]],
)
CAMERA = Camera(look_at((0.5, -7, 2.5), (0, 0, 0.9)), resolution_x=64, resolution_y=48)
ROTATION = (0.25, -0.15, 0.9)  # the Mapping node's XYZ Euler, radians
STRENGTH = 1.5


def environment_texture(h=32, w=64) -> np.ndarray:
    """(H, W, 3) float32 linear RGB, rows from the top: a blue sky brightening towards the
    horizon, a brown ground and a bright warm patch above the horizon."""
    theta = (np.arange(h) + 0.5) / h * np.pi  # from the zenith
    sky = np.clip(np.cos(theta), 0, 1)[:, None] * np.array([-0.3, -0.2, 0.2]) + [0.5, 0.6, 0.9]
    image = np.where((theta < np.pi / 2)[:, None], sky, [0.15, 0.1, 0.05])
    image = np.repeat(image[:, None, :], w, axis=1)
    image[h // 4 : h // 4 + 3, w // 3 : w // 3 + 4] = (40.0, 30.0, 18.0)
    return image.astype(np.float32)


def add_environment(bs, texture: np.ndarray, rotation, strength):
    """The world of Blender scene ``bs`` as Texture Coordinate → Mapping → Environment Texture of
    a packed float image of ``texture`` → Background."""
    h, w = texture.shape[:2]
    image = bpy.data.images.new("environment", w, h, float_buffer=True)
    rgba = np.concatenate([texture[::-1], np.ones((h, w, 1), np.float32)], axis=2)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    nodes, links = bs.world.node_tree.nodes, bs.world.node_tree.links
    coords, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
    env = nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    mapping.vector_type = "POINT"
    mapping.inputs["Rotation"].default_value = rotation
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    background = nodes["Background"]
    links.new(env.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = strength


@pytest.fixture(scope="module")
def renders():
    """(ours, Cycles' Combined) of the spheres under the environment texture."""
    texture = environment_texture()
    matrix = np.array(Euler(ROTATION, "XYZ").to_matrix())
    world = World((0, 0, 0), strength=STRENGTH, texture=texture, texture_matrix=matrix)
    scene = Scene(CAMERA, SPHERES, world=world)
    bs = blender_scene(scene, samples=256)
    add_environment(bs, texture, ROTATION, STRENGTH)
    cycles = rendered_rgba(bs)
    ours = render(scene, RenderSettings(samples=32, world_samples=16), workers=2)
    return ours, cycles


def test_environment_light_matches_cycles_on_sphere_interiors(renders):
    ours, cycles = renders
    inner = interior(ours.sphere_id)
    errors = []
    for sphere in range(len(SPHERES)):
        region = inner & (ours.sphere_id == sphere)
        assert region.sum() > 20
        a = ours.combined[..., :3][region].mean(axis=0)
        b = cycles[..., :3][region].mean(axis=0)
        errors.append(np.abs(a / b - 1))
        assert np.all(np.abs(a / b - 1) < 0.02), (sphere, a, b)
    a = ours.combined[..., :3][inner].mean(axis=1)
    b = cycles[..., :3][inner].mean(axis=1)
    assert abs(a.mean() / b.mean() - 1) < 0.02 and abs(np.median(a / b - 1)) < 0.02
    print("per-sphere relative errors", np.round(errors, 4).tolist())


def test_background_matches_cycles(renders):
    ours, cycles = renders
    miss = ours.sphere_id < 0
    for axis in (0, 1, 0, 1):  # two pixels away from any sphere: the filter sees sky only
        miss &= np.roll(miss, 1, axis) & np.roll(miss, -1, axis)
    assert miss.sum() > 200
    a, b = ours.combined[..., :3][miss], cycles[..., :3][miss]
    relative = np.abs(a / b - 1)
    assert np.median(relative) < 0.01 and relative.mean() < 0.02
    assert abs(a.mean() / b.mean() - 1) < 0.01
    assert np.all(cycles[..., 3][miss] == 1) and np.all(ours.combined[..., 3][miss] == 1)
    print("background relative error: median", np.median(relative), "mean", relative.mean())
