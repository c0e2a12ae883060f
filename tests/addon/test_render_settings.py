"""The add-on's one settings function (render_settings.settings_from_scene) reads Cycles'
anti-aliasing: pixel filter type and width, seed and animated seed, so a scene set up for Cycles
renders with the same filter here; the operator and the F12 engine render with it."""

from types import SimpleNamespace

import bpy
import numpy as np
import pytest
from exr import read_exr
from helpers import add_camera, add_light, add_uv_sphere, render_engine_exr

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

#: (seed, frame, subframe) -> the seed Cycles 5.0.1 renders with under use_animated_seed: a render
#: with the animated seed equals, bit for bit, one with this seed and the animation off.
ANIMATED_SEEDS = {
    (0, 1, 0.0): 1267069554,
    (5, 9, 0.0): 175799541,
    (11, 100, 0.0): 1731879600,
    (7, 5, 0.5): 1258179191,
    (3, 2, 0.25): 1572973886,
}


def test_defaults_are_cycles_defaults(addon, fresh_scene):
    settings = addon.module("render_settings").settings_from_scene(fresh_scene)
    assert (settings.filter_type, settings.filter_width, settings.seed) == (
        "BLACKMAN_HARRIS",
        1.5,
        0,
    )
    assert settings.samples == fresh_scene.analytic_spheres.samples


def test_f12_and_the_panel_anti_alias_by_default(addon, fresh_scene):
    """A new scene renders 16 anti-aliasing samples, 4 light samples each; the light samples
    are the scene's setting."""
    render_settings = addon.module("render_settings")
    settings = render_settings.settings_from_scene(fresh_scene)
    assert (settings.samples, settings.light_samples) == (16, 4)
    fresh_scene.analytic_spheres.light_samples = 9
    assert render_settings.settings_from_scene(fresh_scene).light_samples == 9


class LayoutRecorder:
    """A stand-in for a panel's UILayout: records which properties of which data it drew."""

    def __init__(self):
        self.drawn = []

    def prop(self, data, name, **_):
        self.drawn.append((data, name))

    def column(self, **_):
        return self

    row = column

    def label(self, **_):
        pass

    def operator(self, *_, **__):
        pass

    def box(self):
        return self


def drawn_by(panel, scene, engine="ANALYTIC_SPHERES"):
    """What ``panel`` draws for ``scene``: [(data, property name)]."""
    layout = LayoutRecorder()
    context = SimpleNamespace(scene=scene, engine=engine, object=None, view_layer=None)
    panel.draw(SimpleNamespace(layout=layout), context)
    return layout.drawn


def test_render_properties_panel_shows_the_sidebars_settings_and_cycles_filter(addon, fresh_scene):
    panel = bpy.types.RENDER_PT_analytic_spheres
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_context) == (
        "PROPERTIES",
        "WINDOW",
        "render",
    )
    assert panel.poll(SimpleNamespace(engine="ANALYTIC_SPHERES"))
    assert not panel.poll(SimpleNamespace(engine="CYCLES"))
    props = fresh_scene.analytic_spheres
    drawn = drawn_by(panel, fresh_scene)
    names = ("samples", "light_samples", "world_samples", "shading", "shadows")
    assert all((props, name) in drawn for name in names)
    cycles = fresh_scene.cycles
    assert (cycles, "pixel_filter_type") in drawn and (cycles, "filter_width") in drawn
    sidebar = drawn_by(bpy.types.VIEW3D_PT_analytic_spheres, fresh_scene)
    assert all((props, name) in sidebar for name in names)  # one set of settings


@pytest.mark.parametrize("filter_type", ["BOX", "GAUSSIAN", "BLACKMAN_HARRIS"])
def test_cycles_filter_and_seed_are_read(addon, fresh_scene, filter_type):
    render_settings = addon.module("render_settings")
    cycles = fresh_scene.cycles
    cycles.pixel_filter_type = filter_type
    cycles.filter_width = 2.5
    cycles.seed = 7
    props = fresh_scene.analytic_spheres
    props.samples, props.shading, props.shadows = 9, "NORMAL", False
    for settings in (
        render_settings.settings_from_scene(fresh_scene, passes=("combined", "depth")),
        render_settings.settings_from_props(props, passes=("combined", "depth")),  # older callers
    ):
        assert settings.filter_type == filter_type
        assert settings.filter_width == pytest.approx(2.5)
        assert settings.seed == 7
        assert (settings.samples, settings.shading, settings.shadows) == (9, "NORMAL", False)
        assert settings.passes == ("combined", "depth")


@pytest.mark.parametrize("key", sorted(ANIMATED_SEEDS))
def test_animated_seed_is_cycles_per_frame_seed(addon, fresh_scene, key):
    seed, frame, subframe = key
    cycles = fresh_scene.cycles
    cycles.seed = seed
    cycles.use_animated_seed = True
    fresh_scene.frame_set(frame, subframe=subframe)
    settings = addon.module("render_settings").settings_from_scene(fresh_scene)
    assert settings.seed == ANIMATED_SEEDS[key]
    cycles.use_animated_seed = False
    assert addon.module("render_settings").settings_from_scene(fresh_scene).seed == seed


def cycles_pixels(scene, seed, animated, tmp_path):
    scene.cycles.seed = seed
    scene.cycles.use_animated_seed = animated
    scene.render.filepath = str(tmp_path / "seed.exr")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath)
    pixels = np.empty(16 * 16 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels


@pytest.mark.parametrize("key", [(5, 9, 0.0), (7, 5, 0.5)])
def test_animated_seed_matches_what_cycles_renders(addon, fresh_scene, tmp_path, key):
    """Cycles with use_animated_seed renders, bit for bit, what it renders with our seed and the
    animation off (a noisy soft-shadow render; one seed more changes it)."""
    seed, frame, subframe = key
    scene = fresh_scene
    add_camera(location=(0.0, -6.0, 2.0), rotation=(1.3, 0.0, 0.0))
    add_uv_sphere(radius=1.0)
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1))
    add_light("AREA", location=(2.0, -2.0, 4.0), energy=500.0).data.size = 3.0
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device, cycles.samples = "CPU", 2
    cycles.use_denoising = cycles.use_adaptive_sampling = False
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.frame_set(frame, subframe=subframe)
    cycles.seed, cycles.use_animated_seed = seed, True
    ours = addon.module("render_settings").settings_from_scene(scene).seed
    assert ours == ANIMATED_SEEDS[key]
    animated = cycles_pixels(scene, seed, True, tmp_path)
    np.testing.assert_array_equal(cycles_pixels(scene, ours, False, tmp_path), animated)
    assert not np.array_equal(cycles_pixels(scene, ours + 1, False, tmp_path), animated)


def test_scene_without_cycles_gets_the_defaults(addon):
    class NoCycles:  # a scene of a build without Cycles: no ``cycles`` attribute
        frame_current = 1

    settings = addon.module("render_settings").settings_from_scene(NoCycles())
    assert (settings.filter_type, settings.filter_width, settings.seed) == (
        "BLACKMAN_HARRIS",
        1.5,
        0,
    )


def edge_scene():
    add_camera(location=(0.0, -8.0, 0.3), rotation=(np.pi / 2, 0.0, 0.0), lens=40.0)
    add_uv_sphere(name="Ball", radius=1.2)
    add_light("POINT", location=(2.0, -4.0, 4.0), energy=800.0)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.analytic_spheres.samples = 16
    scene.cycles.pixel_filter_type = "GAUSSIAN"
    scene.cycles.filter_width = 3.0
    scene.cycles.seed = 5
    return scene


def core_render(addon, settings):
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    return addon.module("core.render").render(extracted.scene, settings, workers=1)


def test_engine_and_operator_render_with_cycles_filter(addon, fresh_scene, tmp_path):
    """F12 and the panel's Render use Cycles' Gaussian 3 px and seed 5: their pixels are those of
    core.render with exactly these settings, and differ from the Blackman-Harris default's."""
    scene = edge_scene()
    RenderSettings = addon.module("core.scene").RenderSettings
    gaussian = RenderSettings(samples=16, filter_type="GAUSSIAN", filter_width=3.0, seed=5)
    expected = core_render(addon, gaussian).combined
    default = core_render(addon, RenderSettings(samples=16)).combined
    assert np.abs(expected - default).max() > 0.05  # the filter shows on the silhouette
    channels = read_exr(render_engine_exr(tmp_path, scene))
    prefix = scene.view_layers[0].name + "."
    f12 = np.stack([channels[prefix + "Combined." + c] for c in "RGBA"], axis=-1)
    np.testing.assert_allclose(f12, expected, atol=1e-6)
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    pixels = np.empty(32 * 24 * 4, np.float32)
    bpy.data.images["Analytic Spheres"].pixels.foreach_get(pixels)
    panel = addon.module("core.frame").from_blender(pixels, 32, 24, 4)
    np.testing.assert_allclose(panel, expected, atol=1e-6)
