"""core.render.lens: the aperture, lens rays and depth-of-field renders (against Cycles:
tests/cycles)."""

from dataclasses import replace

import numpy as np
import pytest
from camera_matrices import look_at

from core.backends.analytic import AnalyticBackend
from core.render import render
from core.render.camera import project, ray_grid, view
from core.render.lens import (
    Lens,
    aperture_points,
    camera_lens,
    lens_rays,
    lens_sample_set,
    lens_samples,
)
from core.render.sampling import filter_offsets
from core.render.tile import Tile, render_tile
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, SunLight, World


def uniform(n, seed=0):
    return np.random.default_rng(seed).random((n, 2))


def test_lens_from_the_camera_as_cycles():
    assert camera_lens(Camera()) is None  # DOF off: a pinhole
    assert camera_lens(Camera(focus_distance=0)) is None  # Blender allows 0 with DOF off
    lens = camera_lens(Camera(use_dof=True, lens=50, aperture_fstop=2.0, aperture_blades=2))
    assert lens.radius == pytest.approx(0.05 / 4) and lens.blades == 0  # < 3 blades: a disk
    ortho = camera_lens(Camera(type="ORTHO", use_dof=True, aperture_fstop=0.25, aperture_blades=5))
    assert ortho.radius == pytest.approx(2.0) and ortho.blades == 5
    for bad in (
        dict(aperture_fstop=-1),
        dict(aperture_ratio=0),
        dict(aperture_blades=-1),
        dict(focus_distance=0),
    ):
        with pytest.raises(ValueError):
            Camera(use_dof=True, **bad)


def test_disk_samples_fill_the_disk_of_the_radius_uniformly():
    lens = Lens(radius=0.3, focus_distance=5.0, blades=0, rotation=0.0, ratio=1.0)
    p = aperture_points(uniform(200_000), lens)
    r = np.hypot(p[:, 0], p[:, 1])
    assert r.max() <= 0.3 + 1e-12 and r.max() > 0.299
    assert np.mean(r < 0.15) == pytest.approx(0.25, abs=0.005)  # area fraction
    assert np.abs(p.mean(axis=0)).max() < 0.002


@pytest.mark.parametrize("blades,rotation", [(3, 0.0), (6, 0.4), (7, -1.0)])
def test_polygon_samples_fill_the_rotated_polygon(blades, rotation):
    lens = Lens(radius=2.0, focus_distance=5.0, blades=blades, rotation=rotation, ratio=1.0)
    p = aperture_points(uniform(200_000), lens)
    corners = rotation + (2 * np.arange(blades) + 1) * np.pi / blades  # Cycles' corners
    apothem = 2.0 * np.cos(np.pi / blades)
    for k in range(blades):  # inside every edge, the edge's normal halfway between corners
        mid = corners[k] + np.pi / blades
        assert (p @ [np.cos(mid), np.sin(mid)]).max() <= apothem + 1e-9
    gaps = [np.hypot(*(p - 2.0 * np.array([np.cos(a), np.sin(a)])).T).min() for a in corners]
    assert max(gaps) < 0.05  # every corner is reached
    inner = np.hypot(p[:, 0], p[:, 1]) < 1.0  # uniform: area fraction of the inscribed disk
    area = blades / 2 * 4.0 * np.sin(2 * np.pi / blades)
    assert inner.mean() == pytest.approx(np.pi / area, abs=0.005)


def test_ratio_squeezes_x_as_cycles():
    lens = Lens(radius=1.0, focus_distance=5.0, blades=0, rotation=0.0, ratio=2.0)
    p = aperture_points(uniform(50_000), lens)
    assert np.abs(p[:, 0]).max() == pytest.approx(0.5, abs=0.01)
    assert np.abs(p[:, 1]).max() == pytest.approx(1.0, abs=0.01)


def test_lens_samples_are_stratified_per_pixel_and_independent_of_the_tile():
    samples = 16
    base = lens_sample_set(samples, seed=3)
    pixels = np.array([5, 77, 10_000], np.uint64)
    u = np.stack([lens_samples(base, s, pixels, 3) for s in range(samples)], axis=1)
    assert u.min() >= 0 and u.max() < 1
    cells = np.floor(base * 4).astype(int)  # one sample in each of the 4 x 4 cells
    assert len({tuple(c) for c in cells}) == samples
    for per_pixel in u:  # each pixel turns the whole set by its own shift (Cranley-Patterson)
        shift = (per_pixel[0] - base[0]) % 1.0
        turned = (base + shift) % 1.0
        np.testing.assert_allclose(
            np.minimum(abs(per_pixel - turned), 1 - abs(per_pixel - turned)), 0, atol=1e-12
        )
    assert np.ptp(u[:, 0], axis=0).min() > 0.01  # the pixels' shifts differ
    alone = lens_samples(base, 7, pixels[1:2], 3)
    assert np.array_equal(alone[0], u[1, 7])


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_lens_rays_meet_at_the_plane_of_focus(kind):
    """All lens rays of a pixel centre pass through its pinhole ray's point at the focus
    distance (sharp there), spread elsewhere, and t is the depth along the view axis."""
    cam = Camera(
        look_at((1, -6, 2), (0, 0, 0)),
        type=kind,
        use_dof=True,
        focus_distance=5.5,
        aperture_fstop=0.3,
        aperture_blades=6,
        aperture_rotation=0.2,
        aperture_ratio=1.3,
        shift_x=0.1,
        resolution_x=9,
        resolution_y=7,
    )
    v, lens = view(cam), camera_lens(cam)
    pinhole_o, pinhole_d = ray_grid(v, 4, 2, 1, 1).rays()
    focus = pinhole_o[0] + 5.5 * pinhole_d[0]  # pinhole rays have t = depth too
    rays = [lens_rays(v, lens, 4, 2, 1, 1, (0.5, 0.5), u[None]) for u in uniform(64)]
    o, d, t_min, t_max = (np.concatenate(parts) for parts in zip(*rays, strict=True))
    np.testing.assert_allclose(o + 5.5 * d, np.broadcast_to(focus, o.shape), atol=1e-12)
    assert np.ptp(o + 9.0 * d, axis=0).max() > 0.05  # blurred away from it
    np.testing.assert_allclose(((o + 3.0 * d) - v.position) @ v.forward, 3.0, atol=1e-12)
    np.testing.assert_allclose((o - v.position) @ v.forward, 0.0, atol=1e-12)  # on the lens
    q = project(v, [focus])[0]
    assert q[:2] == pytest.approx([4.5, 2.5])
    if kind == "PERSP":  # Cycles: the pinhole ray's clip distances along each lens ray
        cos_pinhole = 1 / np.linalg.norm(pinhole_d[0])
        cos_lens = 1 / np.linalg.norm(d, axis=1)
        np.testing.assert_allclose(t_min, cam.clip_start * cos_lens / cos_pinhole)
        np.testing.assert_allclose(t_max, cam.clip_end * cos_lens / cos_pinhole)
    else:
        np.testing.assert_allclose(t_min, cam.clip_start)


def scene_with_spheres(**camera):
    rng = np.random.default_rng(4)
    centers = rng.uniform(-3, 3, (80, 3))  # >= 64: point maps on
    centers[:, 1] = rng.uniform(-4, 6, 80)
    spheres = Spheres(centers, rng.uniform(0.1, 0.6, 80), rng.random((80, 3)))
    cam = Camera(look_at((0.3, -9, 1), (0, 0, 0)), resolution_x=41, resolution_y=29, **camera)
    lights = [SunLight(look_at((0, 0, 0), (-1, 1.5, -2)), energy=3.0), PointLight(energy=50.0)]
    return Scene(cam, spheres, lights=lights, world=World((0.1, 0.1, 0.1)))


def test_dof_off_is_the_pinhole_grid_bit_for_bit():
    settings = RenderSettings(samples=4, passes=("combined", "depth", "normal"))
    pinhole = render(scene_with_spheres(), settings, workers=1)
    off = scene_with_spheres(focus_distance=3, aperture_fstop=0.1, aperture_blades=5)
    frame = render(off, settings, workers=1)
    for key in ("combined", "depth", "normal"):
        assert np.array_equal(getattr(frame, key), getattr(pinhole, key)), key


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_dof_render_is_independent_of_tiles_workers_and_culling(kind):
    dof = dict(use_dof=True, focus_distance=8.0, aperture_blades=6, aperture_rotation=0.3)
    dof["aperture_fstop"] = 0.5 if kind == "ORTHO" else 0.05
    scene = scene_with_spheres(type=kind, ortho_scale=8.0, **dof)
    passes = ("combined", "depth", "sphere_id")
    settings = RenderSettings(samples=8, tile_size=8, passes=passes)
    tiled = render(scene, settings, workers=2)
    whole = render_tile(scene, replace(settings, tile_size=64), Tile(0, 0, 41, 29), spheres=None)
    sharp = render(replace(scene, camera=replace(scene.camera, use_dof=False)), settings)
    assert np.abs(tiled.combined - sharp.combined).max() > 0.2  # visibly blurred
    for key in passes:
        assert np.array_equal(getattr(tiled, key), getattr(whole, key)), key


def test_depth_pass_is_the_first_samples_depth_along_the_view_axis():
    scene = scene_with_spheres(use_dof=True, focus_distance=8.0, aperture_fstop=0.05)
    settings = RenderSettings(samples=4, passes=("combined", "depth"))
    frame = render(scene, settings, workers=1)
    one = render(scene, replace(settings, samples=1), workers=1)
    hit = one.depth < 1e9
    sharp = render(replace(scene, camera=replace(scene.camera, use_dof=False)), settings)
    assert hit.mean() > 0.2
    assert np.abs(frame.depth[hit] - sharp.depth[hit]).max() > 0.1  # from the lens samples
    backend = AnalyticBackend.from_scene(scene)  # first sample's ray, traced again
    v, lens = view(scene.camera), camera_lens(scene.camera)
    offset = filter_offsets(4, settings.filter_type, settings.filter_width, settings.seed)[0]
    pixels = np.arange(41 * 29, dtype=np.uint64)
    u = lens_samples(lens_sample_set(4, settings.seed), 0, pixels, settings.seed)
    o, d, lo, hi = lens_rays(v, lens, 0, 0, 41, 29, offset, u)
    hits = backend.nearest(o, d, lo, hi)
    depth = np.where(hits.primitive >= 0, hits.t, frame.depth.reshape(-1))
    np.testing.assert_allclose(frame.depth.reshape(-1), depth, rtol=1e-6)


def test_the_lens_hint_changes_no_hit():
    """Perspective lens rays through the kept cube map of the lens's ball give the hits of the
    general path."""
    rng = np.random.default_rng(9)
    centers = rng.uniform(-4, 4, (300, 3))
    centers[:, 1] = rng.uniform(-5, 8, 300)
    radii = rng.uniform(0.05, 0.5, 300)
    backend = AnalyticBackend(Spheres(centers, radii))
    assert backend.point_maps
    cam = Camera(look_at((0.3, -9, 1), (0, 0, 0)), resolution_x=41, resolution_y=29)
    cam = replace(cam, use_dof=True, focus_distance=6.0, aperture_fstop=0.02, aperture_ratio=0.7)
    v, lens = view(cam), camera_lens(cam)
    o, d, lo, hi = lens_rays(v, lens, 0, 0, 41, 29, (0.3, 0.6), uniform(41 * 29, seed=2))
    plain = backend.nearest(o, d, lo, hi)
    hinted = backend.nearest(o, d, lo, hi, near=(v.position, lens.radius / 0.7))
    hit = plain.primitive >= 0
    assert 0.2 < hit.mean() < 0.95 and len(np.unique(plain.primitive[hit])) > 20
    assert np.array_equal(plain.primitive, hinted.primitive)
    assert np.array_equal(plain.t, hinted.t)
