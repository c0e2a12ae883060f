"""Per-element materials against real Cycles at Max Bounces 0: a Molecular-Nodes-like molecule
(atoms instanced from UV spheres, one material per element set by Set Material, one element's
Base Color from an Instancer attribute) and a point cloud whose colour is a point attribute.
Cycles renders the scene itself; ours renders the add-on's extraction of the same depsgraph.
Materials are Lambert-like (Principled with Specular IOR Level 0 and Roughness 1, Diffuse BSDF),
lit by a sun, so each atom's mean colour on its interior pixels must agree to 2 %."""

import dataclasses

import bpy
import numpy as np
import pytest
from exr import read_exr
from helpers import add_camera, add_light, use_float_exr
from material_scenes import (
    INSTANCE_ATTRIBUTES,
    diffuse_principled,
    link_attribute,
    molecule,
    molecule_atoms,
    node_material,
    point_cloud,
)

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

SIZE = (128, 96)
TOLERANCE = 0.02  # mean relative error of the per-sphere mean colours


def _cycles(scene, tmp_path) -> np.ndarray:
    """(H, W, 3) Cycles' Combined, rows top-first, at Max Bounces 0."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = "CPU", 16, False, False
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0
    scene.view_settings.view_transform = "Standard"
    use_float_exr(scene)
    scene.render.filepath = str(tmp_path / "cycles")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    (path,) = tmp_path.glob("cycles*.exr")
    channels = read_exr(path)
    layer = scene.view_layers[0].name
    return np.stack([channels[f"{layer}.Combined.{c}"] for c in "RGB"], axis=-1)


def _ours(addon):
    """(our Frame, the extraction) of the current depsgraph; the Frame's sphere_id numbers the
    spheres (a point cloud's spheres share their instance's id in the extraction)."""
    found = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    core_scene = addon.module("core.scene")
    s = found.scene.spheres
    numbered = core_scene.Spheres(s.centers, s.radii, s.colors, s.pass_index, None, s.material)
    scene = dataclasses.replace(found.scene, spheres=numbered)
    settings = core_scene.RenderSettings(samples=4)
    return addon.module("core.render").render(scene, settings, workers=1), found


def _interior(ids, margin=2):
    """Pixels whose (2 margin + 1)² neighbourhood shows one and the same sphere (a margin of
    2 px keeps the pixel filter's footprint on the sphere)."""
    inner = ids >= 0
    steps = range(-margin, margin + 1)
    for dy in steps:
        for dx in steps:
            inner &= np.roll(np.roll(ids, dy, 0), dx, 1) == ids
    return inner


def per_sphere_error(frame, cycles, min_pixels=4):
    """(mean relative error over spheres and channels of the per-sphere mean colours, spheres
    compared): each sphere's interior pixels (``_interior`` of our ids)."""
    ids = frame.sphere_id
    inner = _interior(ids)
    errors = []
    for sphere in np.unique(ids[inner]).tolist():
        region = inner & (ids == sphere)
        if region.sum() < min_pixels:
            continue
        ours = frame.combined[..., :3][region].mean(axis=0)
        theirs = cycles[region].mean(axis=0)
        lit = theirs > 0.02
        errors.append(np.abs(ours[lit] / theirs[lit] - 1).mean() if lit.any() else 0.0)
    return float(np.mean(errors)), len(errors)


def _setup(scene):
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.world = None  # black: the sun alone
    sun = add_light("SUN", energy=3.0)
    sun.rotation_euler = (np.pi / 2 - 0.15, 0.0, -0.1)  # near the view axis: little terminator
    sun.data.use_shadow = False  # shadow edges on few-pixel atoms test geometry, not materials


def test_molecule_materials_match_cycles(addon, fresh_scene, tmp_path):
    _setup(fresh_scene)
    add_camera(location=(3.0, -14.0, 6.0), rotation=(1.15, 0.0, 0.2), lens=40.0)
    positions, elements, colors = molecule_atoms(240)
    carbon, shader = diffuse_principled("Carbon", (0.3, 0.3, 0.3))
    if INSTANCE_ATTRIBUTES:  # Blender 4.2 gives Python no access to instance attributes
        link_attribute(carbon, shader, "Base Color", "atom_col", kind="INSTANCER")
    oxygen, _ = diffuse_principled("Oxygen", (0.9, 0.15, 0.1))
    nitrogen, _ = node_material("Nitrogen", "ShaderNodeBsdfDiffuse", Color=(0.15, 0.3, 0.9, 1))
    molecule(positions, elements, colors, [carbon, oxygen, nitrogen])
    frame, found = _ours(addon)
    assert found.material_warnings == []
    cycles = _cycles(fresh_scene, tmp_path)
    error, compared = per_sphere_error(frame, cycles)
    assert compared >= 12, compared
    print(f"per-sphere mean relative error {error:.4f} over {compared} spheres")
    assert error <= TOLERANCE, error


def test_point_cloud_attribute_colours_match_cycles(addon, fresh_scene, tmp_path):
    _setup(fresh_scene)
    add_camera(location=(0.0, -9.0, 0.0), rotation=(np.pi / 2, 0.0, 0.0), lens=35.0)
    rng = np.random.default_rng(5)
    n = 40
    positions = np.stack(
        [rng.uniform(-3, 3, n), rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)], axis=1
    )
    colors = rng.uniform(0.1, 0.9, (n, 3))
    material, shader = node_material("Points", "ShaderNodeBsdfDiffuse")
    link_attribute(material, shader, "Color", "point_col")
    point_cloud(positions, rng.uniform(0.2, 0.4, n), colors, material)
    frame, found = _ours(addon)
    assert len(found.scene.spheres) == n
    cycles = _cycles(fresh_scene, tmp_path)
    error, compared = per_sphere_error(frame, cycles)
    assert compared >= 15, compared
    print(f"per-sphere mean relative error {error:.4f} over {compared} spheres")
    assert error <= TOLERANCE, error
