"""The compiled lens rays (core.kernels.lens_rays) against core.render.lens, bit for bit.

Every pixel's lens sample, aperture point, origin, direction and clip range must be numpy's
exactly, for disk and polygon apertures, anamorphic ratios, perspective and orthographic
cameras, and the aperture maps' edge cases (the disk's centre, its diagonals).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from core.kernels import loader  # noqa: E402
from core.render import lens as numpy_lens  # noqa: E402
from core.render.camera import view  # noqa: E402
from core.scene import Camera  # noqa: E402


def camera(ortho, blades, ratio):
    m = np.eye(4)
    m[:3, :3] = [[0.8, 0.0, 0.6], [0.36, 0.8, -0.48], [-0.48, 0.6, 0.64]]
    m[:3, 3] = (1.0, -2.0, 9.0)
    return Camera(m, lens=30, type="ORTHO" if ortho else "PERSP", ortho_scale=9.0,
                  resolution_x=64, resolution_y=40, clip_start=0.2, clip_end=80.0, use_dof=True,
                  focus_distance=7.0, aperture_fstop=0.5, aperture_blades=blades,
                  aperture_rotation=0.4, aperture_ratio=ratio)  # fmt: skip


@pytest.mark.parametrize("ortho", [False, True])
@pytest.mark.parametrize(("blades", "ratio"), [(0, 1.0), (6, 1.5), (3, 0.7)])
def test_the_rays_are_numpys(ortho, blades, ratio):
    cam = camera(ortho, blades, ratio)
    v, lens = view(cam), numpy_lens.camera_lens(cam)
    sample_set = numpy_lens.lens_sample_set(9, seed=3)
    rng = np.random.default_rng(blades)
    for s in range(9):
        offset = rng.uniform(0, 1, 2)
        ours = numpy_lens.sample_rays(v, lens, 5, 7, 30, 20, offset, sample_set, s, 3)
        loader.switch_off(True)
        try:
            reference = numpy_lens.sample_rays(v, lens, 5, 7, 30, 20, offset, sample_set, s, 3)
        finally:
            loader.switch_off(False)
        for a, b in zip(ours, reference, strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_aperture_maps_at_their_edges():
    kern = loader.kernels().lens
    u = np.array([[0.5, 0.5], [0.5, 0.9], [0.1, 0.5], [0.75, 0.75], [0.0, 0.0], [0.999, 0.2]])
    disk = numpy_lens.concentric_disk(u)
    polygon = numpy_lens.regular_polygon(u, 5, 0.3)
    for k, (u0, u1) in enumerate(u):
        assert kern.concentric_disk(u0, u1) == tuple(disk[k])
        assert kern.regular_polygon(u0, u1, 5, 0.3) == tuple(polygon[k])
