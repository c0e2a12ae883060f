"""Principled and Glossy spheres in the Lambert kernel under spot and area lights and suns with
an angle, and through orthographic and depth-of-field cameras, against the numpy shading.

The BSDF is evaluated at each light sample's own direction (an area light's, a cone's, a spot's
disk) and its view direction follows the camera (towards the eye of a pinhole, against the ray
of an orthographic or lens camera): frames must equal the numpy shading's within 1e-6 in colour
and exactly in every other pass, the kernel having shaded the tiles.
"""

from __future__ import annotations

import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from test_bsdf_shading import MATERIALS, assert_close_frames, spheres_with  # noqa: E402
from test_lambert_lens import HitSpy  # noqa: E402
from test_lambert_lights import area, spot, wide_sun  # noqa: E402
from test_lambert_shading import (  # noqa: E402
    ALL_PASSES,
    SKY,
    Spy,
    at,
    numpy_only,
    two_lights,
    unfused,
)

from core.render import render  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, World  # noqa: E402

LIGHTS = {
    "a spot with a radius": lambda: [spot(radius=0.3)],
    "an area light": lambda: [area(size=1.5)],
    "a sun with an angle": lambda: [wide_sun(0.2)],
}
CAMERAS = {
    "pinhole": dict(),
    "orthographic": dict(type="ORTHO", ortho_scale=9.0),
    "depth of field": dict(use_dof=True, focus_distance=10.0, aperture_fstop=0.4),
}


def scene(material, lights, camera="pinhole", world=(0.02, 0.03, 0.04)):
    materials, rows = MATERIALS[material]
    cam = Camera(at(0.0, -1.0, 11.0), lens=30, resolution_x=72, resolution_y=48, **CAMERAS[camera])
    return Scene(cam, spheres_with(materials, rows), lights=lights, world=World(world),
                 materials=materials)  # fmt: skip


@pytest.mark.parametrize("light", list(LIGHTS))
@pytest.mark.parametrize("material", ["Principled, varied", "Diffuse, Principled and Glossy"])
def test_lights_with_a_size_on_bsdfs(monkeypatch, material, light):
    sc = scene(material, LIGHTS[light]())
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=2, light_samples=3)
    spy = Spy(monkeypatch)
    ours = render(sc, settings, workers=2)
    assert spy.shaded > 0
    assert_close_frames(ours, unfused(monkeypatch, sc, settings))
    lit = ours.combined[..., :3][ours.sphere_id >= 0]
    assert lit.max() > 0.02


@pytest.mark.parametrize("camera", ["orthographic", "depth of field"])
@pytest.mark.parametrize("world", [False, True])
def test_cameras_on_bsdfs(monkeypatch, camera, world):
    sc = scene("Diffuse, Principled and Glossy", two_lights(), camera, SKY if world else (0, 0, 0))
    settings = RenderSettings(passes=ALL_PASSES, world_samples=int(world), samples=2)
    spy = HitSpy(monkeypatch) if camera == "depth of field" else Spy(monkeypatch)
    ours = render(sc, settings, workers=2)
    assert spy.shaded > 0
    assert_close_frames(ours, unfused(monkeypatch, sc, settings))
    assert_close_frames(ours, numpy_only(sc, settings))
