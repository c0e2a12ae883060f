"""Principled, Glossy and Emission shading against real Cycles (PyPI bpy) at Max Bounces 0.

One sphere per case, the same numbers given to Cycles' shader nodes and to our material table
(built by hand: the comparison checks the shading, not the reading of Blender's materials), lit
by a point light or a sun of radius 0, black world. Compared on the sphere's interior (3×3
blocks of it) by the relative L1 error Σ|ours - Cycles| / Σ Cycles over its pixels and channels.
Point and sun lights are delta lights, so both renderers' noise is only the pixel filter's.
"""

import warnings

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

pytest.importorskip("bpy")

import bpy  # noqa: E402
from camera_matrices import look_at  # noqa: E402
from cycles_harness import at, interior, render_cycles  # noqa: E402

from core.materials import (  # noqa: E402
    DIFFUSE,
    DISTRIBUTIONS,
    EMISSION,
    GLOSSY,
    PRINCIPLED,
    Materials,
)
from core.render import render  # noqa: E402
from core.scene import (  # noqa: E402
    AreaLight,
    Camera,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SunLight,
    World,
)

GOLD = (1.0, 0.766, 0.336)
RED = (0.8, 0.2, 0.15)
TEAL = (0.2, 0.7, 0.6)
GLOW = (1.0, 0.5, 0.25)

#: name → (base colour, our material row, the Blender node to build: kind and its inputs)
CASES = {
    "gold_metal_r0.3": (GOLD, dict(kind=PRINCIPLED, metallic=1.0, roughness=0.3)),
    "gold_metal_r0.3_ggx": (GOLD, dict(kind=PRINCIPLED, metallic=1.0, roughness=0.3, dist=0)),
    "dielectric_r0.2": (RED, dict(kind=PRINCIPLED, roughness=0.2)),
    "dielectric_r0.5": (RED, dict(kind=PRINCIPLED, roughness=0.5)),
    "dielectric_r0.5_ggx": (RED, dict(kind=PRINCIPLED, roughness=0.5, dist=0)),
    "glossy_node_r0.4": (TEAL, dict(kind=GLOSSY, roughness=0.4)),
    "tinted_metal_r0.4": (
        GOLD,
        dict(kind=PRINCIPLED, metallic=1.0, roughness=0.4, tint=(0.9, 0.5, 0.3)),
    ),
    "half_metal_ior_level": (
        TEAL,
        dict(
            kind=PRINCIPLED, metallic=0.5, roughness=0.35, ior=1.45, level=0.8, tint=(0.8, 0.9, 1)
        ),
    ),
    "principled_emission": (RED, dict(kind=PRINCIPLED, roughness=0.5, emission=GLOW, strength=2)),
    "emission_node": (RED, dict(kind=EMISSION, emission=GLOW, strength=3)),
}
LIGHTS = {
    "point": PointLight(at((3, -4, 3)), energy=600),
    "sun": SunLight(look_at((0, 0, 0), (-1.5, 2.0, -1.5)), energy=3.0),
}
#: A light with extent: our light samples and Cycles' light and BSDF samples (MIS) converge too.
AREA = AreaLight(look_at((2.5, -3, 2.5), (0, 0, 0)), energy=300, size=1.0)
CAMERA = Camera(look_at((0, -5, 0.8), (0, 0, 0)), resolution_x=64, resolution_y=48)
SAMPLES = {"cycles": 512, "ours": 128}  # highlights converge by the pixel filter alone


def material_table(row) -> Materials:
    """Our two-row table: row 0 the default diffuse, row 1 the case's material."""
    emission = np.asarray(row.get("emission", (0, 0, 0))) * row.get("strength", 0.0)
    return Materials(
        kind=[DIFFUSE, row["kind"]],
        metallic=[0.0, row.get("metallic", 0.0)],
        roughness=[0.5, row.get("roughness", 0.5)],
        ior=[1.5, row.get("ior", 1.5)],
        specular_ior_level=[0.5, row.get("level", 0.5)],
        specular_tint=[(1, 1, 1), row.get("tint", (1, 1, 1))],
        emission=[(0, 0, 0), emission],
        distribution=[1, row.get("dist", 1)],
    )


def node_shader(row):
    """The Blender shader builder (see cycles_harness.render_cycles) of the case's row."""
    distribution = DISTRIBUTIONS[row.get("dist", 1)]

    def build(nt, color):
        if row["kind"] == PRINCIPLED:
            node = nt.nodes.new("ShaderNodeBsdfPrincipled")
            node.distribution = distribution
            nt.links.new(color, node.inputs["Base Color"])
            node.inputs["Metallic"].default_value = row.get("metallic", 0.0)
            node.inputs["Roughness"].default_value = row["roughness"]
            node.inputs["IOR"].default_value = row.get("ior", 1.5)
            node.inputs["Specular IOR Level"].default_value = row.get("level", 0.5)
            node.inputs["Specular Tint"].default_value = (*row.get("tint", (1, 1, 1)), 1.0)
            if "emission" in row:
                node.inputs["Emission Color"].default_value = (*row["emission"], 1.0)
                node.inputs["Emission Strength"].default_value = row["strength"]
        elif row["kind"] == GLOSSY:
            idname = "ShaderNodeBsdfAnisotropic"
            if not hasattr(bpy.types, idname):  # the Glossy node's older name
                idname = "ShaderNodeBsdfGlossy"
            node = nt.nodes.new(idname)
            node.distribution = distribution
            nt.links.new(color, node.inputs["Color"])
            node.inputs["Roughness"].default_value = row["roughness"]
        else:
            node = nt.nodes.new("ShaderNodeEmission")
            node.inputs["Color"].default_value = (*row["emission"], 1.0)
            node.inputs["Strength"].default_value = row["strength"]
        return node.outputs[0]

    return build


def relative_l1(ours, cycles):
    """Σ|ours - Cycles| / Σ Cycles over the sphere's interior pixels and channels, and the
    pixel count."""
    inner = interior(ours.sphere_id) & (ours.sphere_id == 0)
    a = ours.combined[..., :3][inner]
    b = cycles[..., :3][inner]
    return float(np.abs(a - b).sum() / b.sum()), int(inner.sum())


@pytest.fixture(scope="module")
def renders():
    """Renders already made, by (case, light)."""
    return {}


def rendered(renders, case, light):
    if (case, light) not in renders:
        color, row = CASES[case]
        spheres = Spheres([[0.0, 0, 0]], [1.0], [color], material=[1])
        scene = Scene(
            CAMERA,
            spheres,
            lights=[AREA if light == "area" else LIGHTS[light]],
            world=World((0, 0, 0), 0.0),
            materials=material_table(row),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            cycles = render_cycles(scene, samples=SAMPLES["cycles"], shader=node_shader(row))
        ours = render(scene, RenderSettings(samples=SAMPLES["ours"]), workers=1)
        renders[case, light] = ours, cycles
    return renders[case, light]


@pytest.mark.parametrize("light", sorted(LIGHTS))
@pytest.mark.parametrize("case", sorted(CASES))
def test_shading_matches_cycles_within_two_percent(renders, case, light):
    ours, cycles = rendered(renders, case, light)
    error, pixels = relative_l1(ours, cycles)
    print(f"{case} {light}: relative L1 {error:.4f} over {pixels} px")
    assert pixels > 300
    assert error < 0.02


@pytest.mark.parametrize("light", sorted(LIGHTS))
@pytest.mark.parametrize("case", ["gold_metal_r0.3", "dielectric_r0.5"])
def test_multiscatter_gain_matches_cycles(renders, case, light):
    """MULTI_GGX over GGX: the energy compensation's gain, ours against Cycles'."""
    gains = []
    for ours, cycles in (rendered(renders, case, light), rendered(renders, f"{case}_ggx", light)):
        inner = interior(ours.sphere_id) & (ours.sphere_id == 0)
        gains.append((ours.combined[..., :3][inner].sum(), cycles[..., :3][inner].sum()))
    ours_gain, cycles_gain = gains[0][0] / gains[1][0], gains[0][1] / gains[1][1]
    assert abs(ours_gain / cycles_gain - 1) < 0.002


@pytest.mark.parametrize("case", ["dielectric_r0.2", "glossy_node_r0.4", "tinted_metal_r0.4"])
def test_area_light_shading_matches_cycles_within_two_percent(renders, case):
    ours, cycles = rendered(renders, case, "area")
    error, pixels = relative_l1(ours, cycles)
    print(f"{case} area: relative L1 {error:.4f} over {pixels} px")
    assert pixels > 300
    assert error < 0.02
