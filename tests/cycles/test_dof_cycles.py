"""Depth of field against real Cycles (PyPI bpy, max bounces 0): a sphere at the focus distance,
one before and one behind it; a disk, a rotated hexagon and an anamorphic pentagon aperture,
perspective and orthographic; the images (sharp and blurred regions) and blurred edge
profiles."""

from dataclasses import replace

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]

pytest.importorskip("bpy")

from camera_matrices import look_at  # noqa: E402
from cycles_harness import render_cycles  # noqa: E402

from core.render import render  # noqa: E402
from core.render.camera import project  # noqa: E402
from core.scene import Camera, RenderSettings, Scene, Spheres, SunLight, World  # noqa: E402

SAMPLES = 256  # both renderers: the per-pixel noise of either is about 2 % here
SPHERES = Spheres(
    [[0.0, 0, 0], [-1.1, -3, -0.2], [1.9, 4, 0.5]],  # at, before and behind the focus distance
    [1.0, 0.45, 1.2],
    [[0.8, 0.6, 0.4], [0.3, 0.7, 0.9], [0.9, 0.9, 0.9]],
)
LIGHTS = [
    SunLight(look_at((0, 0, 0), (-1, 1.5, -2)), energy=3.0),
    SunLight(look_at((0, 0, 0), (0.5, 1, 0.3)), energy=1.0),  # fill: no black shadow sides
]
CASES = {
    "persp_disk": dict(aperture_fstop=0.04, aperture_blades=0),
    "persp_hexagon": dict(aperture_fstop=0.04, aperture_blades=6, aperture_rotation=0.4),
    "persp_anamorphic": dict(aperture_fstop=0.04, aperture_blades=5, aperture_ratio=2.0),
    "ortho_hexagon": dict(
        type="ORTHO", ortho_scale=6.0, aperture_fstop=0.5, aperture_blades=6, aperture_rotation=0.4
    ),
}


def dof_scene(**dof):
    camera = Camera(
        look_at((0, -8, 0.5), (0, 0, 0)),
        resolution_x=96,
        resolution_y=64,
        use_dof=True,
        focus_distance=8.0,
        **dof,
    )
    return Scene(camera, SPHERES, lights=LIGHTS, world=World((0, 0, 0), 0.0))


def box3(image):
    """3 × 3 box average (edges repeated): what is left of the image once most noise is gone."""
    h, w = image.shape[:2]
    p = np.pad(image, ((1, 1), (1, 1)), mode="edge")
    return sum(p[i : i + h, j : j + w] for i in range(3) for j in range(3)) / 9


def relative_error(ours, cycles, region):
    return float((np.abs(ours[region] - cycles[region]) / cycles[region]).mean())


def edge_profiles(scene, image):
    """Two blurred edges against the background, each averaged over 5 lines (less noise): the
    front sphere's left edge along its centre row, the back sphere's bottom edge down its
    centre column."""
    (fx, fy, _), (bx, by, _) = project(scene.camera, SPHERES.centers[1:]).astype(int)
    front = image[fy - 2 : fy + 3, max(fx - 30, 0) : fx].mean(axis=0)
    back = image[by : by + 30, bx - 2 : bx + 3].mean(axis=1)
    return front, back


def rise(profile):
    """Pixels from 10 % to 90 % of the profile's range (an edge's blur width)."""
    lo, hi = profile.min(), profile.max()
    x = np.arange(len(profile))
    order = np.argsort(profile)  # a near-monotone edge, by value
    at = lambda level: np.interp(lo + level * (hi - lo), profile[order], x[order])  # noqa: E731
    return abs(at(0.9) - at(0.1))


def compare(name):
    scene = dof_scene(**CASES[name])
    cycles = render_cycles(scene, samples=SAMPLES)
    settings = RenderSettings(samples=SAMPLES, passes=("combined", "sphere_id"))
    ours = render(scene, settings, workers=1)
    pinhole = Scene(replace(scene.camera, use_dof=False), SPHERES, lights=LIGHTS)
    ids = RenderSettings(samples=1, passes=("combined", "sphere_id"))
    sharp_ids = render(pinhole, ids).sphere_id  # which sphere each pixel shows without blur
    return scene, ours, cycles, sharp_ids


@pytest.mark.parametrize("name", sorted(CASES))
def test_depth_of_field_matches_cycles(name):
    scene, ours, cycles, sharp_ids = compare(name)
    a, b = ours.combined[..., :3].mean(axis=2), cycles[..., :3].mean(axis=2)
    lit = b > 0.02
    in_focus = sharp_ids == 0
    for dy in (-2, -1, 0, 1, 2):  # the in-focus sphere's interior, 2 px from its edge
        for dx in (-2, -1, 0, 1, 2):
            in_focus &= np.roll(np.roll(sharp_ids, dy, 0), dx, 1) == 0
    blurred = lit & (sharp_ids != 0) & ~in_focus  # the defocused spheres and their halos
    raw = relative_error(a, b, lit)
    sharp = relative_error(box3(a), box3(b), in_focus & lit)
    soft = relative_error(box3(a), box3(b), blurred)
    ratio = a[lit].mean() / b[lit].mean()
    profiles = [
        (np.abs(p - q).max() / q.max(), rise(p), rise(q))
        for p, q in zip(edge_profiles(scene, a), edge_profiles(scene, b), strict=True)
    ]
    print(
        f"\n{name}: {SAMPLES} spp; mean relative error per pixel {raw:.4f}, 3x3: in focus "
        f"{sharp:.4f} ({(in_focus & lit).sum()} px), blurred {soft:.4f} ({blurred.sum()} px); "
        f"mean ratio {ratio:.4f}; front, back sphere edges (max diff / peak, 10-90 % rise "
        f"ours, Cycles px): " + ", ".join(f"({d:.3f}, {r:.2f}, {s:.2f})" for d, r, s in profiles)
    )
    assert (in_focus & lit).sum() > 300 and blurred.sum() > 800
    assert raw < 0.03  # at the two renderers' noise
    assert sharp < 0.02 and soft < 0.02
    assert abs(ratio - 1) < 0.01
    for diff, ours_rise, cycles_rise in profiles:
        assert diff < 0.05 and abs(ours_rise - cycles_rise) < 0.5
        assert cycles_rise > 3  # a blurred edge
