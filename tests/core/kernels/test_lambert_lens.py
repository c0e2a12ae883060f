"""The Lambert kernel shading a lens's camera rays (depth of field) against the numpy path.

With depth of field each sample's camera rays start on the lens (core.render.lens) and their
nearest hits come from the backend's query; the kernel then shades those hits as it shades a
pixel grid's. The frames must equal the numpy shading of the same hits, pass for pass, and
the all-numpy frames within rounding, for disk and polygon apertures, perspective and
orthographic cameras, one sample or many.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from test_lambert_shading import (  # noqa: E402
    ALL_PASSES,
    SKY,
    assert_same_frames,
    at,
    cluster,
    numpy_only,
    soft,
    sun,
    two_lights,
    unfused,
)

from core.kernels import lambert_shading as fused  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, World  # noqa: E402


class HitSpy:
    """Counts the tiles' samples whose lens hits the kernel shaded."""

    def __init__(self, monkeypatch):
        self.shaded = 0
        original = fused.LambertShading.shade_hits

        def shade_hits(plan, *args, **kwargs):
            done = original(plan, *args, **kwargs)
            self.shaded += bool(done)
            return done

        monkeypatch.setattr(fused.LambertShading, "shade_hits", shade_hits)


def lens_scene(lights, world=(0.02, 0.03, 0.04), ortho=False, **lens):
    options = {"use_dof": True, "focus_distance": 10.0, "aperture_fstop": 0.4, **lens}
    camera = Camera(at(0.0, -1.0, 11.0), lens=30, type="ORTHO" if ortho else "PERSP",
                    ortho_scale=9.0, resolution_x=72, resolution_y=48, **options)  # fmt: skip
    return Scene(camera, cluster(), lights=lights, world=World(world))


CASES = {
    "a disk aperture": dict(),
    "six blades, turned, anamorphic": dict(
        lens=dict(aperture_blades=6, aperture_rotation=0.3, aperture_ratio=1.5)
    ),
    "anti-aliased, a soft light and a sun": dict(
        lights=lambda: [soft(), sun()], samples=4, light_samples=2
    ),
    "world light, Combined alone": dict(world_samples=1, world=SKY, passes=("combined",)),
    "orthographic": dict(lens=dict(ortho=True, aperture_fstop=4.0), samples=2),
}


@pytest.mark.parametrize("case", list(CASES))
def test_lens_frames_equal_the_numpy_shading(monkeypatch, case):
    options = dict(CASES[case])
    world = options.pop("world", (0.02, 0.03, 0.04))
    lights = options.pop("lights", two_lights)()
    scene = lens_scene(lights, world=world, **options.pop("lens", {}))
    settings = RenderSettings(**{"passes": ALL_PASSES, "world_samples": 0, **options})
    spy = HitSpy(monkeypatch)
    ours = render(scene, settings, workers=2)
    assert spy.shaded > 0  # the kernel shaded the lens's hits
    assert_same_frames(ours, unfused(monkeypatch, scene, settings))
    assert_same_frames(ours, numpy_only(scene, settings), colour_tol=1e-6)
    lit = ours.combined[..., :3][ours.combined[..., 3] > 0]
    assert lit.max() > 0.02


def test_the_lens_blurs():
    """The same frame through a wide aperture and a pinhole differ (the lens is really used)."""
    settings = RenderSettings(passes=ALL_PASSES, world_samples=0, samples=4)
    blurred = render(lens_scene(two_lights(), focus_distance=4.0), settings, workers=2)
    sharp = render(lens_scene(two_lights(), use_dof=False), settings, workers=2)
    assert np.abs(blurred.combined - sharp.combined).max() > 0.05
