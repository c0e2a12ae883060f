"""Our pixel filters against what Cycles renders (PyPI bpy): the coverage of the pixels along a
straight edge is the filter's CDF there, so the sample offsets of core.render.sampling must spread
as Cycles' do for each pixel_filter_type and filter_width."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from cycles_harness import cycles_scene, rendered_rgba  # noqa: E402

from core.render.sampling import filter_inverse_cdf  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

WIDTH_PX, HEIGHT_PX, SAMPLES = 40, 4, 2048


def cycles_edge_alpha(filter_type, filter_width):
    """Alpha per pixel column (mean over the rows) of Cycles' render of a half-plane x < 0 seen
    from above by an orthographic camera 1 px per unit: pixel i's centre is at x = i - 19.5."""
    scene = cycles_scene(SAMPLES, filter_type, filter_width)
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = WIDTH_PX, HEIGHT_PX, 100
    r.film_transparent = True
    mesh = bpy.data.meshes.new("half")
    mesh.from_pydata(
        [(-100, -100, 0), (0, -100, 0), (0, 100, 0), (-100, 100, 0)], [], [(0, 1, 2, 3)]
    )
    scene.collection.objects.link(bpy.data.objects.new("half", mesh))
    camera = bpy.data.cameras.new("camera")
    camera.type, camera.ortho_scale = "ORTHO", float(WIDTH_PX)
    camera_object = bpy.data.objects.new("camera", camera)
    camera_object.location = (0.0, 0.0, 5.0)
    scene.collection.objects.link(camera_object)
    scene.camera = camera_object
    return rendered_rgba(scene)[..., 3].mean(axis=0)


@pytest.mark.parametrize(
    "filter_type, filter_width",
    [
        ("BOX", 1.0),
        ("BLACKMAN_HARRIS", 1.5),
        ("BLACKMAN_HARRIS", 3.0),
        ("GAUSSIAN", 1.5),
        ("GAUSSIAN", 2.5),
    ],  # fmt: skip
)
def test_edge_coverage_matches_cycles(filter_type, filter_width):
    cycles = cycles_edge_alpha(filter_type, filter_width)
    centres = np.arange(WIDTH_PX) - WIDTH_PX / 2 + 0.5
    u = (np.arange(200_000) + 0.5) / 200_000
    offsets = filter_inverse_cdf(u, filter_type, filter_width)
    ours = np.array([np.mean(c + offsets < 0.0) for c in centres])
    # 8192 samples per column: binomial noise <= 0.0055 (1 sigma)
    np.testing.assert_allclose(ours, cycles, atol=0.02)
