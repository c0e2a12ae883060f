"""The renderer through the mesh backend: same passes, same lighting, no acne (real embreex)."""

import numpy as np
import pytest

pytest.importorskip("embreex")

from core.backends.mesh import MeshBackend  # noqa: E402
from core.compare.report import compare_frames  # noqa: E402
from core.compare.uvsphere import uv_spheres  # noqa: E402
from core.render import render  # noqa: E402
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres  # noqa: E402

pytestmark = pytest.mark.embreex

CENTERS = np.array([[0.0, 0, 0], [1.1, 0.6, -1.0], [-1.2, -0.4, 0.3], [0, -101.2, 0]])
RADII = np.array([1.0, 0.45, 0.3, 100.0])  # the last one is the ground
COLORS = np.array([[0.8, 0.2, 0.2], [0.2, 0.8, 0.2], [0.2, 0.2, 0.8], [0.8, 0.8, 0.8]])


def scene_at(scale, shift):
    cam = np.eye(4)
    cam[:3, :3] = np.array([[1, 0, 0], [0, 0.96, 0.28], [0, -0.28, 0.96]])
    cam[:3, 3] = np.array([0.1, 1.7, 5.8]) * scale + shift
    light = np.eye(4)
    light[:3, 3] = np.array([2.0, 4.0, 3.0]) * scale + shift
    return Scene(
        camera=Camera(
            matrix_world=cam, resolution_x=96, resolution_y=72, lens=35,
            clip_start=0.1 * scale, clip_end=1000 * scale,
        ),
        spheres=Spheres(CENTERS * scale + shift, RADII * scale, colors=COLORS),
        lights=[PointLight(matrix_world=light, energy=500 * scale**2)],
    )  # fmt: skip


@pytest.mark.parametrize(("scale", "shift"), [(1.0, 0.0), (1e-3, 5.0), (1e3, 2e4)])
def test_mesh_render_matches_the_analytic_render(scale, shift):
    scene = scene_at(scale, shift)
    settings = RenderSettings(samples=1)
    exact = render(scene, settings, workers=1)
    v, t, sphere = uv_spheres(scene.spheres.centers, scene.spheres.radii, 64, 32)
    backend = MeshBackend(v, t, objects=sphere, colors=COLORS[sphere])
    meshed = render(scene, settings, workers=2, backend=backend)

    report = compare_frames(exact, meshed, scene.camera, scene.spheres.centers,
                            scene.spheres.radii, 64, 32)  # fmt: skip
    assert report["silhouette"]["iou"] > 0.99 and report["silhouette"]["mesh_only"] == 0
    assert report["radial"]["violations"] == 0
    assert report["depth_error"]["bound_violations"] == 0

    a = exact.combined[..., :3].sum(axis=-1)
    m = meshed.combined[..., :3].sum(axis=-1)
    same = (exact.sphere_id == meshed.sphere_id) & (exact.sphere_id >= 0)
    lit = same & (a > 0.05 * a.max())
    # No shadow acne on the facets and no light leaking: a pixel lit in one image and dark in the
    # other is a shadow-boundary pixel, a handful at most.
    assert ((m < 0.2 * a) & lit).sum() <= 0.01 * lit.sum()
    assert ((a < 0.2 * m) & same & (m > 0.05 * a.max())).sum() <= 0.01 * lit.sum()
    # Lambert shading of 64x32 facets (normals within ~3 degrees): close on average. (Not on the
    # ground: its facets sit up to 0.24 units below the sphere, which changes 1/d^2 visibly.)
    balls = same & (exact.sphere_id < 3)
    assert abs(m[balls].mean() / a[balls].mean() - 1) < 0.03
    assert np.median(np.abs(m - a)[balls & lit] / a[balls & lit]) < 0.05
