"""core.render: pixels against closed forms, passes, tiling / threads / executors, cancel."""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.backends.protocol import Capabilities, default_surface
from core.frame import BACKGROUND_DEPTH
from core.render import RenderCancelled, render
from core.render.camera import ray_grid
from core.scene import (
    DEFAULT_PASSES,
    Camera,
    Ellipsoids,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SunLight,
    World,
)

pytestmark = pytest.mark.embreex


def at(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def camera(**kw):
    kw.setdefault("resolution_x", 40)
    kw.setdefault("resolution_y", 30)
    return Camera(at([0.0, 0.0, 8.0]), **kw)  # looks down -Z at the origin


def ray_sphere(o, d, c, r):
    """The test's own ray-sphere root (textbook quadratic, fine for these sizes)."""
    f = o - c
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", f, d)
    disc = b * b - a * (np.einsum("ij,ij->i", f, f) - r * r)
    t = (-b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / a
    return np.where(disc >= 0, t, np.inf)


def test_pixels_match_the_closed_form():
    c, r, albedo = np.array([0.3, -0.2, 0.0]), 1.5, np.array([0.8, 0.5, 0.2])
    light = PointLight(at([2.0, 3.0, 4.0]), energy=300.0, color=(1.0, 0.9, 0.8))
    world = World((0.1, 0.2, 0.3), strength=0.5)
    scene = Scene(camera(), Spheres([c], [r], [albedo]), lights=[light], world=world)
    frame = render(scene, RenderSettings(), workers=1)
    o, d = ray_grid(scene.camera).rays()
    t = ray_sphere(o, d, c, r).reshape(30, 40)
    hit = np.isfinite(t)
    assert 200 < hit.sum() < 1000
    p = o + np.where(np.isfinite(t), t, 0).reshape(-1, 1) * d
    n = (p - c) / r
    to_light = light.position - p
    d2 = np.einsum("ij,ij->i", to_light, to_light)
    cos = np.maximum(np.einsum("ij,ij->i", n, to_light) / np.sqrt(d2), 0)
    expected = albedo / np.pi * light.color * 300 * (cos / (4 * np.pi * d2))[:, None]
    expected += albedo * world.color * world.strength  # the world: nothing occludes the sphere
    expected = expected.reshape(30, 40, 3)
    assert np.allclose(frame.combined[..., :3][hit], expected[hit], rtol=1e-5, atol=1e-7)
    assert np.allclose(frame.combined[..., :3][~hit], [0.05, 0.1, 0.15])
    assert np.all(frame.combined[..., 3] == 1)
    assert np.array_equal(frame.sphere_id >= 0, hit)
    assert np.allclose(frame.depth[hit], t[hit], rtol=1e-6)  # unit view-axis component: t = Z


def test_depth_normal_and_index_passes():
    # a huge sphere is a plane 10 units in front of the camera: Depth reads 10.0 everywhere
    big = Spheres([[0.0, 0.0, 8.0 - 10.0 - 1e6]], [1e6], pass_index=[5], object_id=[42])
    frame = render(Scene(camera(), big), RenderSettings(shading="NORMAL"), workers=1)
    assert np.allclose(frame.depth, 10.0, atol=1e-5)
    assert np.allclose(frame.normal, [0, 0, 1], atol=1e-5)
    assert np.all(frame.index_ob == 5) and np.all(frame.sphere_id == 42)
    assert np.allclose(frame.combined[..., :3], [0.5, 0.5, 1.0], atol=1e-5)  # n/2 + 1/2
    empty = render(Scene(camera(), Spheres([[50.0, 0, 0]], [1.0])), workers=1)
    assert np.all(empty.depth == BACKGROUND_DEPTH) and np.all(empty.sphere_id == -1)
    assert np.all(empty.index_ob == 0) and np.all(empty.normal == 0)


def test_film_transparent_and_clipping():
    spheres = Spheres([[0.0, 0, 0], [3.0, 0, 7.95]], [1.0, 0.2])  # the second is behind the
    scene = Scene(  # near clip plane (depth 0.05 < clip_start 0.1)
        camera(clip_end=7.5),
        spheres,
        lights=[SunLight(energy=2.0)],
        world=World((1.0, 1.0, 1.0), film_transparent=True),
    )
    frame = render(scene, workers=1)
    alpha = frame.combined[..., 3]
    assert set(np.unique(alpha)) == {0.0, 1.0}
    assert np.all(frame.combined[alpha == 0] == 0)
    assert np.all(np.isin(frame.sphere_id, [-1, 0]))
    # clip_end 7.5 cuts the front cap (depth 7..7.5) open: the inside far wall is not drawn
    # since it is beyond clip_end too, so only depths below 7.5 remain
    assert frame.depth[alpha == 1].max() < 7.5


def test_antialiasing_coverage_matches_the_disc_area():
    r = 1.0
    scene = Scene(
        camera(resolution_x=64, resolution_y=64),
        Spheres([[0.0, 0, 0]], [r]),
        world=World(film_transparent=True),
    )
    frame = render(
        scene, RenderSettings(samples=64, filter_type="BOX", filter_width=1.0), workers=1
    )
    alpha = frame.combined[..., 3]
    assert 0 < np.sum((alpha > 0) & (alpha < 1))  # soft edges
    # the silhouette of a sphere at distance D is a circle of angular radius asin(r / D)
    half = 18 / 50  # tan of half the horizontal field of view
    radius_px = np.tan(np.arcsin(r / 8.0)) / half * 32
    assert alpha.sum() == pytest.approx(np.pi * radius_px**2, rel=0.01)


def soft_scene():
    rng = np.random.default_rng(5)
    spheres = Spheres(rng.uniform(-2, 2, (30, 3)), rng.uniform(0.2, 0.6, 30), rng.random((30, 3)))
    ell = Ellipsoids([np.diag([1.5, 0.3, 0.8, 1.0]) + at([0, 0, -2]) - np.eye(4)])
    lights = [
        PointLight(at([2.0, 3.0, 5.0]), energy=500, radius=0.5),
        SunLight(energy=1.0, angle=0.2),
    ]
    return Scene(camera(resolution_x=37, resolution_y=23), spheres, ell, lights=lights)


def test_identical_pixels_for_any_tiling_workers_and_executor():
    scene = soft_scene()
    settings = dict(samples=4, light_samples=4)
    ref = render(scene, RenderSettings(tile_size=64, **settings), workers=1)
    assert (ref.sphere_id >= 0).mean() > 0.3
    variants = [
        render(scene, RenderSettings(tile_size=12, **settings), workers=1),
        render(scene, RenderSettings(tile_size=12, **settings), workers=2),
    ]
    with ThreadPoolExecutor(3) as pool:
        variants.append(render(scene, RenderSettings(tile_size=16, **settings), executor=pool))
    with ProcessPoolExecutor(1) as pool:  # tiles pickled to another process
        variants.append(render(scene, RenderSettings(tile_size=32, **settings), executor=pool))
    for f in variants:
        for name in ("combined", "depth", "normal", "index_ob", "sphere_id"):
            assert np.array_equal(getattr(f, name), getattr(ref, name)), name


def test_progress_and_cancel():
    scene = soft_scene()
    settings = RenderSettings(tile_size=8, light_samples=2)  # 5 × 3 = 15 tiles
    seen = []
    render(scene, settings, progress=seen.append, workers=2)
    assert len(seen) == 15 and seen == sorted(seen) and seen[-1] == 1.0
    for workers in (1, 2):
        polls, done = [], []
        with pytest.raises(RenderCancelled):
            render(
                scene,
                settings,
                progress=done.append,
                workers=workers,
                cancel=lambda polls=polls: polls.append(1) or len(polls) > 3,
            )
        assert len(done) < 15 - 4  # stopped early, without finishing the frame


class PlainBackend:
    """Only the protocol's required methods, no optional capability, no declared shadow epsilon
    and no materials."""

    capabilities = Capabilities()

    def __init__(self, inner):
        self.inner = inner

    def __len__(self):
        return len(self.inner)

    def nearest(self, origins, directions, t_min, t_max, workers=None):
        return self.inner.nearest(origins, directions, t_min, t_max, workers)

    def occluded(self, origins, directions, t_min, t_max, workers=None):
        return self.inner.occluded(origins, directions, t_min, t_max, workers)

    def surface(self, hits):
        return default_surface(hits)


def test_a_backend_with_only_the_protocol_renders_grey():
    scene = Scene(
        camera(), Spheres([[0.0, 0, 0]], [1.5], colors=[[1.0, 0, 0]]), lights=[SunLight(energy=3.0)]
    )
    ours = render(scene, workers=1)
    plain = render(scene, workers=1, backend=PlainBackend(AnalyticBackend.from_scene(scene)))
    hit = ours.sphere_id >= 0
    assert np.array_equal(plain.sphere_id, ours.sphere_id)
    assert np.allclose(plain.combined[hit][:, 1], ours.combined[hit][:, 0] * 0.8, rtol=1e-6)


def test_bad_arguments():
    scene = Scene(camera(), Spheres([[0.0, 0, 0]], [1.0]))
    with pytest.raises(ValueError, match="scene"):
        render("scene")
    with pytest.raises(ValueError, match="workers"):
        render(scene, workers=0)
    with pytest.raises(ValueError, match="executor"):
        render(scene, executor=object())


def test_tiles_streamed_without_a_frame_in_bounded_memory():
    import tracemalloc

    from core.frame import Frame
    from core.render import place

    scene = Scene(
        camera(resolution_x=512, resolution_y=512),
        Spheres([[0.0, 0, 0]], [2.0]),
        lights=[SunLight(energy=2.0)],
    )
    settings = RenderSettings(tile_size=64)
    stored = render(scene, settings, workers=1)
    rebuilt = Frame.allocate(512, 512, settings.passes)
    tracemalloc.start()
    result = render(scene, settings, workers=1, on_tile=lambda r: place(rebuilt, r), store=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert result is None
    assert np.array_equal(rebuilt.combined, stored.combined)
    frame_bytes = sum(getattr(stored, k).nbytes for k in settings.passes)
    assert peak < frame_bytes / 3  # only tiles in flight, not a frame
    with pytest.raises(ValueError, match="on_tile"):
        render(scene, settings, store=False)


def test_combined_backend_equals_one_backend():
    from core.backends.combined import CombinedBackend

    scene = soft_scene()
    s = scene.spheres
    half = len(s) // 2

    def part(sl):
        return Spheres(s.centers[sl], s.radii[sl], s.colors[sl], s.pass_index[sl], s.object_id[sl])

    combined = CombinedBackend(
        AnalyticBackend(part(slice(0, half))),
        PlainBackend(AnalyticBackend(part(slice(half, None)), scene.ellipsoids)),
    )
    settings = RenderSettings(samples=1, light_samples=2, tile_size=64)
    ref = render(scene, settings, workers=1)
    ours = render(scene, settings, workers=1, backend=combined)
    hit = ref.sphere_id >= 0
    assert np.array_equal(ours.sphere_id, ref.sphere_id)
    assert np.allclose(ours.depth, ref.depth) and np.allclose(ours.normal, ref.normal)
    # the second backend has no materials: its hits are default grey, the others keep colours
    first = np.isin(ref.sphere_id, s.object_id[:half]) & hit
    assert np.array_equal(ours.combined[first], ref.combined[first])


def test_inside_a_sphere_the_inner_wall_is_lit_like_cycles_back_faces():
    # camera and light inside a sphere of radius 20: every pixel sees the inner wall
    room = Spheres([[0.0, 0.0, 8.0]], [20.0], colors=[[0.5, 0.5, 0.5]])
    light = PointLight(at([0.0, 0.0, 8.0]), energy=1000.0)  # at the centre
    frame = render(Scene(camera(), room, lights=[light]), workers=1)
    assert np.all(frame.sphere_id == 0)
    # from the centre every wall point is at 20 with the inward normal facing the light
    assert np.allclose(frame.combined[..., :3], 0.5 / np.pi * 1000 / (4 * np.pi * 400), rtol=1e-6)
    o, d = ray_grid(camera()).rays()
    inward = -(o + frame.depth.reshape(-1, 1) * d - [0.0, 0.0, 8.0]) / 20
    assert np.allclose(frame.normal.reshape(-1, 3), inward, atol=1e-5)


class Unculled(AnalyticBackend):
    """The analytic backend with every culling switched off (the reference): no per-tile sphere
    lists, no shadow-ray culling or hints, no kept cube maps."""

    capabilities = replace(
        AnalyticBackend.capabilities,
        restrictable=False,
        culls_occluders=False,
        prepares_frame=False,
    )


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_culling_changes_no_pixel(kind):
    rng = np.random.default_rng(21)
    centers = rng.uniform(-6, 6, (400, 3)) * [1, 1, 1.5]
    radii = rng.uniform(0.05, 0.6, 400)
    centers[:3] = [[0.3, 0.1, 7.9], [0.0, 0.0, 12.0], [30.0, 0.0, 0.0]]  # at, behind, aside
    radii[:3] = [0.5, 1.0, 25.0]
    spheres = Spheres(centers, radii, rng.random((400, 3)))
    lights = [
        PointLight(at([3.0, 4.0, 9.0]), energy=800.0),
        PointLight(at([-3.0, 2.0, 6.0]), energy=300.0, radius=0.4),
        SunLight(energy=1.0),
    ]
    world = World((0.2, 0.2, 0.2))
    cam = camera(type=kind, ortho_scale=9.0, shift_x=0.1, resolution_x=47, resolution_y=31)
    scene = Scene(cam, spheres, lights=lights, world=world)
    settings = RenderSettings(
        samples=4,
        light_samples=4,
        tile_size=16,
        world_samples=4,
        ao_samples=4,
        passes=(*DEFAULT_PASSES, "ao"),
    )
    culled = render(scene, settings, workers=1)
    reference = render(scene, settings, workers=1, backend=Unculled(spheres))
    assert (culled.sphere_id >= 0).mean() > 0.3
    for name in ("combined", "depth", "normal", "index_ob", "sphere_id", "ao"):
        assert np.array_equal(getattr(culled, name), getattr(reference, name)), name


def test_passes_left_out_are_not_computed_and_change_nothing():
    """A Combined-only render (F12 with a new view layer) gives the same Combined, and its tiles
    carry no data passes (they are not computed)."""
    from core.render import tiles
    from core.render.tile import render_tile

    scene = Scene(
        camera(resolution_x=64, resolution_y=48),
        Spheres([[0.0, 0, 0], [1.2, 0.5, -1.0]], [1.5, 0.8]),
        lights=[PointLight(at([2.0, 3.0, 4.0]), energy=500.0)],
    )
    full = render(scene, RenderSettings(), workers=1)
    settings = RenderSettings(passes=("combined",))
    alone = render(scene, settings, workers=1)
    assert np.array_equal(alone.combined, full.combined)
    assert alone.depth is None and alone.index_ob is None and alone.sphere_id is None
    tile = render_tile(scene, settings, tiles(64, 48, 32)[0])
    assert tile.depth is None and tile.normal is None and tile.sphere_id is None
    with_depth = render(scene, RenderSettings(passes=("combined", "depth")), workers=1)
    assert np.array_equal(with_depth.depth, full.depth) and with_depth.sphere_id is None


def test_sample_keys_are_exact_integers_past_float64_precision():
    """Sample identities stay uint64 (uint64 + int64 would make them float64, exact only below
    2**53): in a 2**28-wide frame, rows past 2**27, at 8 samples, every key is exact."""
    from core.render.tile import Tile, sample_keys

    width = 2**28
    tile = Tile(width - 4, 2**27 + 5, 4, 2)
    keys = sample_keys(np.arange(8), tile, width, 8, 7)
    assert keys.dtype == np.uint64
    pixels = [(2**27 + 5 + i // 4) * width + width - 4 + i % 4 for i in range(8)]
    assert keys.tolist() == [p * 8 + 7 for p in pixels]
    assert keys.max() > 2**58  # far past float64's exact integers


@pytest.mark.parametrize("shading", ["SHADED", "NORMAL", "DEPTH", "INDEX"])
def test_a_scene_without_spheres_renders_the_world(shading):
    """No spheres and no ellipsoids: every pass is background (a scene whose objects were all
    skipped still renders)."""
    scene = Scene(camera(), lights=[PointLight(at([0.0, 0.0, 5.0]))], world=World((0.1, 0.2, 0.3)))
    settings = RenderSettings(shading=shading, passes=("combined", "depth", "normal", "index_ob"))
    frame = render(scene, settings, workers=2)
    assert frame.combined.shape == (30, 40, 4)
    np.testing.assert_array_equal(frame.depth, BACKGROUND_DEPTH)
    np.testing.assert_array_equal(frame.index_ob, 0.0)
    if shading == "SHADED":
        np.testing.assert_allclose(
            frame.combined[..., :3], np.broadcast_to((0.1, 0.2, 0.3), (30, 40, 3))
        )
