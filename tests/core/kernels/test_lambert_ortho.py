"""The Lambert kernel through an orthographic camera against the numpy shading path.

Orthographic pixel grids (one direction, an origin per pixel) take the kernel as pinhole ones
do: the frames must equal the compiled camera followed by the numpy shading, pass for pass,
and the all-numpy frames within rounding, with normals turned against the camera's direction
where a ray sees a sphere from inside.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from test_lambert_shading import (  # noqa: E402
    ALL_PASSES,
    SKY,
    Spy,
    assert_same_frames,
    at,
    cluster,
    numpy_only,
    soft,
    sun,
    two_lights,
    unfused,
)

from core.render import render  # noqa: E402
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, World  # noqa: E402


def ortho_scene(spheres, lights, world=(0.02, 0.03, 0.04), **world_kw):
    camera = Camera(at(0.5, -0.5, 11.0), type="ORTHO", ortho_scale=8.0, resolution_x=80,
                    resolution_y=60)  # fmt: skip
    return Scene(camera, spheres, lights=lights, world=World(world, **world_kw))


CASES = {
    "two lights": dict(),
    "a sun, anti-aliased": dict(lights=lambda: [sun()], samples=3),
    "a light with a radius": dict(lights=lambda: [soft()], light_samples=3),
    "world light": dict(world_samples=2, world=SKY),
}


@pytest.mark.parametrize("case", list(CASES))
def test_orthographic_frames_equal_the_numpy_shading(monkeypatch, case):
    options = dict(CASES[case])
    world = options.pop("world", (0.02, 0.03, 0.04))
    scene = ortho_scene(cluster(), options.pop("lights", two_lights)(), world=world)
    settings = RenderSettings(**{"passes": ALL_PASSES, "world_samples": 0, **options})
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    assert_same_frames(ours, numpy_only(scene, settings), colour_tol=1e-6)
    lit = ours.combined[..., :3][ours.sphere_id >= 0]
    assert lit.max() > 0.02


def test_a_sphere_around_the_orthographic_camera_is_seen_from_inside(monkeypatch):
    """A sphere holding the camera's plane: rays start inside it and see its far side, whose
    normals turn against the camera's direction; transparent film."""
    s = cluster(m=200, seed=3)
    big = Spheres(np.vstack([s.centers, [[0.5, -0.5, 11.0]]]), np.append(s.radii, 30.0),
                  np.vstack([s.colors, [[0.5, 0.5, 0.5]]]))  # fmt: skip
    lights = [PointLight(at(0.2, 0.1, 0.3), energy=300.0), *two_lights()]
    scene = ortho_scene(big, lights, film_transparent=True)
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0)
    spy = Spy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    forward = -scene.camera.matrix_world[:3, 2]
    hit = ours.sphere_id >= 0
    assert (np.einsum("ijk,k->ij", ours.normal, forward)[hit] <= 0).all()
