"""Render a core.scene.Scene with the real Cycles (PyPI bpy): the independent reference.

Spheres become exact Cycles spheres (a mesh of centre vertices with a ``radius`` attribute through
a geometry-nodes Mesh to Points node, DESIGN.md), coloured by a point attribute read by an
Attribute node into a Diffuse BSDF (pure Lambert) or another shader the caller builds. Camera,
lights and world are set from the same parameters our renderer reads. Direct light only (max
bounces 0), no denoising, no adaptive sampling, CPU. ``render_cycles_passes`` also returns
Cycles' AO pass (the World's AO distance set), read back from a multilayer EXR under Blender's
pass name ("AO" in 4.x, "Ambient Occlusion" in 5.0).
"""

from __future__ import annotations

import os
import tempfile
import warnings

import bpy
import numpy as np
from mathutils import Matrix

from core.frame import from_blender
from core.scene import AreaLight, PointLight, Scene, SpotLight, SunLight


def diffuse_shader(nt, color):
    """The default sphere shader: a Diffuse BSDF of the point colour ``color`` (a socket)."""
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(color, bsdf.inputs["Color"])
    return bsdf.outputs[0]


def surface_material(name, surface):
    """A node material ``name`` whose output's Surface is the socket ``surface(node_tree)``
    returns (its other nodes removed)."""
    mat = bpy.data.materials.new(name)
    with warnings.catch_warnings():  # use_nodes is deprecated in 5.0, needed in 4.2
        warnings.simplefilter("ignore", DeprecationWarning)
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(surface(nt), out.inputs["Surface"])
    return mat


def _spheres_object(spheres, shader=diffuse_shader):
    mesh = bpy.data.meshes.new("spheres")
    mesh.from_pydata([tuple(c) for c in spheres.centers], [], [])
    mesh.attributes.new("radius", "FLOAT", "POINT").data.foreach_set(
        "value", spheres.radii.astype(np.float32)
    )
    rgba = np.concatenate([spheres.colors, np.ones((len(spheres), 1))], axis=1)
    mesh.attributes.new("col", "FLOAT_COLOR", "POINT").data.foreach_set(
        "color", rgba.astype(np.float32).ravel()
    )
    obj = bpy.data.objects.new("spheres", mesh)

    def surface(nt):
        attr = nt.nodes.new("ShaderNodeAttribute")
        attr.attribute_name, attr.attribute_type = "col", "GEOMETRY"
        return shader(nt, attr.outputs["Color"])

    mat = surface_material("lambert", surface)
    ng = bpy.data.node_groups.new("to_points", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    to_points = ng.nodes.new("GeometryNodeMeshToPoints")
    radius = ng.nodes.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = "radius"
    set_mat = ng.nodes.new("GeometryNodeSetMaterial")
    set_mat.inputs["Material"].default_value = mat
    ng.links.new(gin.outputs[0], to_points.inputs["Mesh"])
    ng.links.new(radius.outputs["Attribute"], to_points.inputs["Radius"])
    ng.links.new(to_points.outputs["Points"], set_mat.inputs["Geometry"])
    ng.links.new(set_mat.outputs["Geometry"], gout.inputs[0])
    obj.modifiers.new("to_points", "NODES").node_group = ng
    return obj


def _light_object(light, i):
    kind = {PointLight: "POINT", SunLight: "SUN", SpotLight: "SPOT", AreaLight: "AREA"}
    data = bpy.data.lights.new(f"light{i}", kind[type(light)])
    data.color = tuple(light.color)
    data.energy = light.energy
    data.use_shadow = light.cast_shadow
    for name in ("exposure", "normalize"):  # Blender 4.2 has neither (exposure 0, normalized)
        if hasattr(data, name):
            setattr(data, name, getattr(light, name))
        elif getattr(light, name) != {"exposure": 0.0, "normalize": True}[name]:
            raise ValueError(f"this Blender has no light.{name}")
    if isinstance(light, PointLight | SpotLight):
        data.shadow_soft_size = light.radius
        data.use_soft_falloff = light.soft_falloff
    if isinstance(light, SpotLight):
        data.spot_size, data.spot_blend = light.spot_size, light.spot_blend
    if isinstance(light, SunLight):
        data.angle = light.angle
    if isinstance(light, AreaLight):
        data.shape, data.size, data.size_y = light.shape, light.size, light.size_y
        data.spread = light.spread
    obj = bpy.data.objects.new(f"light{i}", data)
    obj.matrix_world = Matrix(light.matrix_world.tolist())
    return obj


def render_cycles(
    scene: Scene,
    samples=16,
    filter_type="BLACKMAN_HARRIS",
    filter_width=1.5,
    seed=0,
    shader=diffuse_shader,
) -> np.ndarray:
    """Cycles' Combined pass of ``scene`` as an (H, W, 4) float32 image, top row first.
    shader(node_tree, colour socket) -> the spheres' surface shader output (a Diffuse BSDF of
    the point colour by default)."""
    bs = blender_scene(scene, samples, filter_type, filter_width, seed, shader)
    return rendered_rgba(bs)


def render_cycles_passes(scene: Scene, samples=16, ao_distance=10.0, seed=0) -> dict:
    """Cycles' {"combined": (H, W, 4), "ao": (H, W, 3)} float32 images of ``scene``, top row
    first, with the World's AO distance ``ao_distance`` (``world.light_settings.distance``)."""
    bs = blender_scene(scene, samples, seed=seed)
    bs.world.light_settings.distance = ao_distance
    bs.view_layers[0].use_pass_ambient_occlusion = True
    return rendered_passes(bs)


def blender_scene(
    scene: Scene,
    samples,
    filter_type="BLACKMAN_HARRIS",
    filter_width=1.5,
    seed=0,
    shader=diffuse_shader,
):
    """A fresh Blender scene holding ``scene`` for Cycles (see cycles_scene), its spheres shaded
    by ``shader`` (see render_cycles)."""
    bs = cycles_scene(samples, filter_type, filter_width, seed)
    cam = scene.camera
    r = bs.render
    r.resolution_x, r.resolution_y = cam.resolution_x, cam.resolution_y
    r.resolution_percentage = cam.resolution_percentage
    r.pixel_aspect_x, r.pixel_aspect_y = cam.pixel_aspect_x, cam.pixel_aspect_y
    r.film_transparent = scene.world.film_transparent
    bs.view_settings.view_transform = "Standard"
    world = bpy.data.worlds.new("world")
    bs.world = world
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    background.inputs[0].default_value = (*scene.world.color, 1.0)
    background.inputs[1].default_value = scene.world.strength
    cd = bpy.data.cameras.new("camera")
    cd.type, cd.lens = cam.type, cam.lens
    cd.sensor_width, cd.sensor_height, cd.sensor_fit = (
        cam.sensor_width,
        cam.sensor_height,
        cam.sensor_fit,
    )
    cd.ortho_scale, cd.shift_x, cd.shift_y = cam.ortho_scale, cam.shift_x, cam.shift_y
    cd.clip_start, cd.clip_end = cam.clip_start, cam.clip_end
    dof = cd.dof
    dof.use_dof, dof.focus_distance = cam.use_dof, cam.focus_distance
    dof.aperture_fstop, dof.aperture_blades = cam.aperture_fstop, cam.aperture_blades
    dof.aperture_rotation, dof.aperture_ratio = cam.aperture_rotation, cam.aperture_ratio
    cam_obj = bpy.data.objects.new("camera", cd)
    cam_obj.matrix_world = Matrix(cam.matrix_world.tolist())
    bs.collection.objects.link(cam_obj)
    bs.camera = cam_obj
    if len(scene.spheres):
        bs.collection.objects.link(_spheres_object(scene.spheres, shader))
    for i, light in enumerate(scene.lights):
        bs.collection.objects.link(_light_object(light, i))
    return bs


def cycles_scene(samples, filter_type="BLACKMAN_HARRIS", filter_width=1.5, seed=0):
    """A fresh empty Blender scene rendering with Cycles on the CPU, direct light only (no
    bounces), no denoising or adaptive sampling, with this pixel filter and seed."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bs = bpy.context.scene
    bs.render.engine = "CYCLES"
    c = bs.cycles
    c.device = "CPU"
    c.samples = samples
    c.use_denoising = False
    c.use_adaptive_sampling = False
    c.seed = seed
    c.max_bounces = 0
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0
    c.volume_bounces = c.transparent_max_bounces = 0
    c.pixel_filter_type = filter_type
    c.filter_width = filter_width
    return bs


def rendered_rgba(bs) -> np.ndarray:
    """Render Blender scene ``bs`` (through a float EXR, so nothing is clamped) → its Combined
    pass as an (H, W, 4) float32 image, top row first."""
    r = bs.render
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "cycles.exr")
        r.filepath = path
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        bpy.data.images.remove(image)
    return from_blender(pixels, w, h, 4)


def rendered_passes(bs) -> dict:
    """Render Blender scene ``bs`` into a multilayer EXR → {"combined": (H, W, 4), "ao":
    (H, W, 3)} (the AO pass where the view layer enables it), top row first."""
    from exr import read_exr

    r = bs.render
    settings = r.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.0 picks multilayer by media type
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "cycles.exr")
        r.filepath = path
        bpy.ops.render.render(write_still=True)
        channels = read_exr(path)
    layer = bs.view_layers[0].name
    out = {"combined": np.stack([channels[f"{layer}.Combined.{c}"] for c in "RGBA"], axis=-1)}
    for name in ("AO", "Ambient Occlusion"):
        if f"{layer}.{name}.R" in channels:
            out["ao"] = np.stack([channels[f"{layer}.{name}.{c}"] for c in "RGB"], axis=-1)
    return out


def at(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def interior(ids):
    """Pixels whose 3×3 neighbourhood shows one and the same sphere (ids >= 0)."""
    inner = ids >= 0
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(ids, dy, 0), dx, 1) == ids
    return inner
