"""The world's Environment Texture read from Blender: pixels in bulk (rows from the top, linear),
the Mapping node as a world → texture matrix, and a note for what is not rendered."""

import bpy
import numpy as np
import pytest
from helpers import add_camera, add_uv_sphere, render_channels
from mathutils import Color, Euler

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]


def extract(addon):
    return addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())


def textured_world(image=None, strength=1.0):
    """A world whose Background Color comes from an Environment Texture of ``image``."""
    world = bpy.data.worlds.new("World")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    background.inputs["Strength"].default_value = strength
    background.inputs["Color"].default_value = (0.1, 0.2, 0.3, 1)
    texture = nodes.new("ShaderNodeTexEnvironment")
    texture.image = image
    links.new(texture.outputs["Color"], background.inputs["Color"])
    bpy.context.scene.world = world
    return world, texture


def float_image(h=4, w=8):
    image = bpy.data.images.new("env", w, h, float_buffer=True)
    rgba = np.random.default_rng(0).uniform(0, 3, (h, w, 4)).astype(np.float32)
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    return image, rgba  # rows from the bottom, as Blender stores them


def scene_with(addon):
    add_camera()
    add_uv_sphere()
    return extract(addon)


def test_a_float_environment_texture_is_read_rows_from_the_top(addon, fresh_scene):
    image, rgba = float_image()
    textured_world(image, strength=2.5)
    found = scene_with(addon)
    world = found.scene.world
    np.testing.assert_array_equal(world.texture, rgba[::-1, :, :3])
    np.testing.assert_array_equal(world.texture_matrix, np.eye(3))
    assert world.strength == 2.5
    assert not [n for n in found.notes if n.startswith("World")]
    assert scene_with(addon).scene.world.texture is world.texture  # unchanged: the same array
    rgba[0, 0, 0] = 7.0
    image.pixels.foreach_set(rgba.ravel())
    changed = extract(addon).scene.world.texture
    assert changed is not world.texture and changed[-1, 0, 0] == 7.0


@pytest.mark.parametrize("kind", ["POINT", "VECTOR", "TEXTURE", "NORMAL"])
def test_a_mapping_node_becomes_the_world_to_texture_matrix(addon, fresh_scene, kind):
    image, _ = float_image()
    world, texture = textured_world(image)
    nodes, links = world.node_tree.nodes, world.node_tree.links
    coords, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
    mapping.vector_type = kind
    mapping.inputs["Rotation"].default_value = (0.3, -0.2, 1.1)
    mapping.inputs["Scale"].default_value = (1.0, 2.0, 0.5)
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    found = scene_with(addon)
    r = np.array(Euler((0.3, -0.2, 1.1), "XYZ").to_matrix())
    s = np.diag([1.0, 2.0, 0.5])
    expected = {"POINT": r @ s, "VECTOR": r @ s, "TEXTURE": np.linalg.inv(s) @ r.T}
    expected["NORMAL"] = r @ np.linalg.inv(s)
    np.testing.assert_allclose(found.scene.world.texture_matrix, expected[kind], atol=1e-6)
    assert not [n for n in found.notes if n.startswith("World")]


def test_an_8_bit_srgb_image_is_made_linear_by_blender(addon, fresh_scene):
    image = bpy.data.images.new("env8", 4, 2)
    image.pixels.foreach_set(np.full(4 * 2 * 4, 0.5, np.float32))
    textured_world(image)
    texture = scene_with(addon).scene.world.texture
    byte = np.empty(32, np.float32)
    image.pixels.foreach_get(byte)
    linear = Color((byte[0],) * 3).from_srgb_to_scene_linear()[0]
    np.testing.assert_allclose(texture, linear, rtol=1e-5)
    assert 0.2 < linear < 0.23


def test_other_colour_sources_and_missing_images_render_the_default_with_a_note(addon, fresh_scene):
    world, texture = textured_world(None)
    found = scene_with(addon)
    assert found.scene.world.texture is None
    np.testing.assert_allclose(found.scene.world.color, (0.1, 0.2, 0.3), atol=1e-6)
    assert any(texture.name in n and "image" in n for n in found.notes), found.notes
    nodes, links = world.node_tree.nodes, world.node_tree.links
    noise = nodes.new("ShaderNodeTexNoise")
    links.new(noise.outputs["Color"], nodes["Background"].inputs["Color"])
    found = extract(addon)
    assert found.scene.world.texture is None
    assert any(noise.name in n for n in found.notes), found.notes
    value = nodes.new("ShaderNodeValue")
    links.new(value.outputs[0], nodes["Background"].inputs["Strength"])
    nodes["Background"].inputs["Strength"].default_value = 0.7
    found = extract(addon)
    assert found.scene.world.strength == pytest.approx(0.7)
    assert any("Strength" in n for n in found.notes), found.notes


def _render_combined(scene, engine, tmp_path, name):
    channels = render_channels(tmp_path, scene, engine, name)
    return np.stack([channels[f"Combined.{c}"] for c in "RGB"], axis=-1)


@pytest.mark.cycles
def test_the_background_matches_cycles_through_the_installed_engine(addon, fresh_scene, tmp_path):
    """The whole path: Blender's image and Mapping node → extraction → our engine's background,
    against Cycles rendering the same world (pixel centres: 1 sample, a tiny box filter)."""
    scene = fresh_scene
    add_camera(location=(0.0, -6.0, 1.0), rotation=(1.3, 0.0, 0.4), lens=20.0)
    h, w = 16, 32
    image = bpy.data.images.new("sky", w, h, float_buffer=True)
    y, x = np.mgrid[0:h, 0:w]
    rgba = np.stack(
        [1 + np.sin(2 * np.pi * x / w), 1 + np.cos(np.pi * y / h), 0.5 + y / h, np.ones((h, w))],
        axis=-1,
    ).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    world, texture = textured_world(image, strength=1.7)
    nodes, links = world.node_tree.nodes, world.node_tree.links
    coords, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.2, 0.3, -0.8)
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    scene.render.resolution_x, scene.render.resolution_y = 48, 32
    scene.view_settings.view_transform = "Standard"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
    scene.cycles.device = "CPU"
    cycles = _render_combined(scene, "CYCLES", tmp_path, "cycles")
    scene.analytic_spheres.samples = 1
    ours = _render_combined(scene, "ANALYTIC_SPHERES", tmp_path, "ours")
    relative = np.abs(ours / cycles - 1)
    assert np.median(relative) < 2e-4 and relative.max() < 2e-3, (
        np.median(relative),
        relative.max(),
    )
    assert np.ptp(ours[..., 0]) > 0.5  # the texture, not one colour
    print("engine background vs Cycles: median", np.median(relative), "max", relative.max())
