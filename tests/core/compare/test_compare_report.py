"""The analytic-vs-mesh comparison report and its heatmaps (real embreex, tiny images)."""

import dataclasses
import json

import numpy as np
import pytest

pytest.importorskip("embreex")

from core.compare.comparison import compare_uv_spheres  # noqa: E402
from core.compare.heatmap import (  # noqa: E402
    NO_DATA,
    SILHOUETTE_COLORS,
    colormap,
    comparison_heatmaps,
    error_heatmap,
    silhouette_heatmap,
)
from core.compare.report import REPORT_FIELDS, compare_views, timing_report  # noqa: E402
from core.render.camera import ray_grid  # noqa: E402

pytestmark = pytest.mark.embreex
from core.compare.uvsphere import depth_error_bound, inscribed_ratio, radial_gap_bound  # noqa: E402
from core.scene import Camera, Spheres  # noqa: E402

CENTERS = np.array([[0.0, 0.0, 0.0], [1.1, 0.6, -1.0], [-1.2, -0.4, 0.3]])
RADII = np.array([1.0, 0.45, 0.3])


def camera(width=96, height=72):
    m = np.eye(4)
    m[:3, :3] = np.array([[1, 0, 0], [0, 0.96, 0.28], [0, -0.28, 0.96]])  # tilted a little
    m[:3, 3] = [0.1, 1.7, 5.8]
    return Camera(matrix_world=m, resolution_x=width, resolution_y=height, lens=35)


def compare_uv(segments, rings):
    """(report, PixelErrors) of the spheres against UV spheres of one tessellation."""
    result = compare_uv_spheres(Spheres(CENTERS, RADII), camera(), segments, rings)
    return result.report, result.pixels


@pytest.fixture(scope="module")
def fine():
    return compare_uv(256, 128)


@pytest.fixture(scope="module")
def coarse():
    return compare_uv(8, 4)


def covered_by_spheres(cam):
    """(H, W) bool: pixel rays passing within r of some centre (independent of any tracer)."""
    grid = ray_grid(cam)
    o, d = grid.rays()
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    f = o[:, None, :] - CENTERS[None]
    along = np.einsum("nmk,nk->nm", f, u)
    b = np.linalg.norm(f - along[..., None] * u[:, None, :], axis=2)
    return ((b < RADII) & (along < 0)).any(axis=1).reshape(grid.height, grid.width)


def test_report_has_every_field_and_is_json(fine):
    report, _ = fine
    again = json.loads(json.dumps(report))
    assert again == report
    for section, keys in REPORT_FIELDS.items():
        assert set(keys) <= set(report[section]), section
    for key in ("abs", "rel_radius"):
        assert set(report["depth_error"][key]) == {"mean", "p95", "max", "count"}
    spheres = report["radial"]["spheres"]
    assert spheres["index"] == [0, 1, 2]
    assert {len(v) for v in spheres.values()} == {3}
    t = report["timings"]
    assert set(t["analytic"]) == {"build", "trace"} and set(t["mesh"]) == {"mesh", "build", "trace"}
    assert t["total_time_ratio"] == pytest.approx(t["total_mesh"] / t["total_analytic"])
    assert report["tessellation"]["segments_rings"] == [[256, 128]]


def test_silhouette_counts_match_an_independent_coverage(fine, coarse):
    covered = covered_by_spheres(camera())
    for report, pixels in (fine, coarse):
        sil = report["silhouette"]
        assert sil["analytic_pixels"] == covered.sum()
        np.testing.assert_array_equal(pixels.analytic_hit, covered)
        assert sil["mesh_only"] == 0  # the mesh is inscribed in the sphere
        assert sil["both"] + sil["analytic_only"] == sil["analytic_pixels"]
        assert sil["iou"] == pytest.approx(sil["both"] / sil["analytic_pixels"])
    assert fine[0]["silhouette"]["iou"] > 0.99 > coarse[0]["silhouette"]["iou"] > 0.7


def test_fine_mesh_shows_a_small_error_under_its_small_bound(fine):
    report, pixels = fine
    depth, radial = report["depth_error"], report["radial"]
    worst_b_bound = np.sqrt(1 - inscribed_ratio(256, 128) ** 2)  # bound at b -> h_min, over r
    assert depth["bound_violations"] == 0 and radial["violations"] == 0
    assert 0 < depth["rel_radius"]["p95"] < worst_b_bound < 0.02
    assert depth["rel_radius"]["max"] <= depth["bound_rel_max"] < 0.05
    assert 0 < radial["max_rel"] <= radial_gap_bound(256, 128) == pytest.approx(radial["bound_rel"])
    assert radial["max_ratio_to_bound"] > 0.5  # the gap bound is nearly reached
    assert report["normal_error_deg"]["max"] < report["normal_error_deg"]["flat_bound_deg"] < 2.5
    assert np.nanmax(np.abs(pixels.depth_rel)) == pytest.approx(depth["rel_radius"]["max"])


def test_coarse_mesh_shows_the_large_error(coarse, fine):
    report, _ = coarse
    depth, radial = report["depth_error"], report["radial"]
    assert depth["bound_violations"] == 0 and radial["violations"] == 0
    assert depth["rel_radius"]["max"] > 0.2  # an 8x4 sphere is far from round
    assert depth["rel_radius"]["max"] > 20 * fine[0]["depth_error"]["rel_radius"]["max"]
    assert radial["bound_rel"] == pytest.approx(radial_gap_bound(8, 4))
    assert radial["max_rel"] > 0.8 * radial_gap_bound(8, 4)
    assert report["normal_error_deg"]["max"] > 15


def test_depth_errors_stay_under_the_per_pixel_bound(coarse):
    _, pixels = coarse
    grid = ray_grid(camera())
    o, d = grid.rays()
    u = (d / np.linalg.norm(d, axis=1, keepdims=True)).reshape(grid.height, grid.width, 3)
    err = pixels.depth
    ok = np.isfinite(err)
    # the sphere each pixel sees: the nearest one whose ball the ray enters
    f = o[0] - CENTERS
    along = np.einsum("mk,hwk->hwm", f, u)
    b = np.linalg.norm(f[None, None] - along[..., None] * u[:, :, None, :], axis=-1)
    t_ball = np.where(b < RADII, -along - np.sqrt(np.maximum(RADII**2 - b**2, 0)), np.inf)
    s = np.argmin(t_ball, axis=-1)
    bound = depth_error_bound(b[ok, s[ok]], RADII[s[ok]], 8, 4)
    assert (err[ok] <= np.nan_to_num(bound, nan=0) + 1e-6).all()
    assert (err[ok] >= -1e-6).all()


def test_mismatched_views_and_bad_spheres_raise(fine):
    from core.compare.report import ViewHits

    report, _ = fine
    a = ViewHits(np.full((2, 3), np.inf), -np.ones((2, 3), int), *(np.zeros((2, 3, 3)),) * 3)
    b = ViewHits(np.full((3, 2), np.inf), -np.ones((3, 2), int), *(np.zeros((3, 2, 3)),) * 3)
    with pytest.raises(ValueError, match="views differ in size"):
        compare_views(a, b, CENTERS, RADII, 8, 4)
    a.sphere[0, 0] = 7
    with pytest.raises(ValueError, match="sphere 7"):
        compare_views(a, a, CENTERS, RADII, 8, 4)
    empty = compare_views(b, b, CENTERS, RADII, 8, 4)
    assert empty["silhouette"]["iou"] == 1.0 and empty["depth_error"]["abs"]["max"] is None
    json.dumps(empty)
    assert timing_report(None)["total_time_ratio"] is None


def test_colormap_is_viridis():
    cm = pytest.importorskip("matplotlib.cm")
    x = np.linspace(0, 1, 501)
    np.testing.assert_allclose(colormap(x), cm.viridis(x)[:, :3], atol=0.025)


def test_error_heatmap_colours_and_legend():
    values = np.full((40, 320), np.nan)
    values[10:30, 20:300] = np.linspace(0.0, 2.0, 280)[None]
    img = error_heatmap(values)
    s = 2  # legend scale for a 320 px wide image
    assert img.shape == (40 + 17 * s, 320, 4) and img.dtype == np.float32
    np.testing.assert_allclose(img[0, 0], NO_DATA)
    np.testing.assert_allclose(img[20, 20, :3], colormap(0.0), atol=1e-6)
    np.testing.assert_allclose(img[20, 299, :3], colormap(1.0), atol=1e-6)
    bar = img[40 + 4 * s]
    np.testing.assert_allclose(bar[8, :3], colormap(0.0), atol=0.01)  # bar runs min -> max
    np.testing.assert_allclose(bar[-9, :3], colormap(1.0), atol=0.01)
    labels = img[40 + 10 * s : 40 + 15 * s]
    white = (labels[..., :3] == 1).all(axis=-1)
    assert white[:, :40].any() and white[:, 140:180].any() and white[:, -40:].any()  # 0, 1, 2
    with pytest.raises(ValueError, match="vmax"):
        error_heatmap(values, vmin=1.0, vmax=0.5)
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        error_heatmap(np.zeros(5))


def test_silhouette_heatmap_colours(coarse):
    _, pixels = coarse
    maps = comparison_heatmaps(pixels)
    assert set(maps) == {"depth_error", "normal_error", "silhouette"}
    sil = maps["silhouette"]
    h, w = pixels.analytic_hit.shape
    only_a = pixels.analytic_hit & ~pixels.mesh_hit
    assert only_a.any()
    np.testing.assert_allclose(sil[:h][only_a] - SILHOUETTE_COLORS["analytic only"], 0, atol=1e-7)
    both = pixels.analytic_hit & pixels.mesh_hit
    np.testing.assert_allclose(sil[:h][both] - SILHOUETTE_COLORS["both"], 0, atol=1e-7)
    with pytest.raises(ValueError, match="one shape"):
        silhouette_heatmap(np.zeros((2, 2), bool), np.zeros((2, 3), bool))


def test_frames_give_the_same_report_as_hit_records():
    from core.backends.analytic import AnalyticBackend
    from core.backends.mesh import MeshBackend
    from core.compare.comparison import trace_view
    from core.compare.report import ViewHits, compare_frames
    from core.compare.uvsphere import uv_spheres
    from core.frame import BACKGROUND_DEPTH, Frame
    from core.scene import Spheres

    cam = camera(64, 48)
    v, t, sphere = uv_spheres(CENTERS, RADII, 12, 6)
    backends = [
        (AnalyticBackend(Spheres(CENTERS, RADII)), None),
        (MeshBackend(v, t, sphere), sphere),
    ]
    frames, views = [], []
    grid = ray_grid(cam)
    for backend, lookup in backends:
        views.append(trace_view(backend, cam, sphere_of_primitive=lookup)[0])
        hits = backend.nearest_grid(grid, cam.clip_start, cam.clip_end)
        frame = Frame.allocate(64, 48, ("depth", "normal", "sphere_id"))
        frame.depth[:] = np.where(hits.hit, hits.t, BACKGROUND_DEPTH).reshape(48, 64)  # t = Z
        frame.normal[:] = hits.normal.reshape(48, 64, 3)
        frame.sphere_id[:] = np.where(hits.hit, hits.object, -1).reshape(48, 64)
        frames.append(frame)
    from_frames = compare_frames(*frames, cam, CENTERS, RADII, 12, 6)
    from_hits = compare_views(*views, CENTERS, RADII, 12, 6)
    assert from_frames["silhouette"] == from_hits["silhouette"]
    assert from_frames["radial"]["violations"] == 0
    assert from_frames["depth_error"]["bound_violations"] == 0
    for key in ("mean", "max"):
        assert from_frames["depth_error"]["abs"][key] == pytest.approx(
            from_hits["depth_error"]["abs"][key], rel=1e-3
        )
    assert from_frames["normal_error_deg"]["max"] == pytest.approx(
        from_hits["normal_error_deg"]["max"], abs=1e-3
    )
    with pytest.raises(ValueError, match="no depth pass"):
        ViewHits.from_frame(Frame.allocate(64, 48, ("normal", "sphere_id")), cam)
    lens = dataclasses.replace(cam, use_dof=True, aperture_fstop=2.8, focus_distance=5.0)
    with pytest.raises(ValueError, match="depth of field"):
        ViewHits.from_frame(frames[0], lens)


def test_summary_lines_quote_the_report(coarse):
    from core.compare.report import summary_lines

    report, _ = coarse
    lines = summary_lines(report)
    assert len(lines) == 5 and all(len(line) < 100 for line in lines)
    assert f"{report['silhouette']['iou']:.4f}" in lines[0]
    assert f"{report['depth_error']['rel_radius']['max']:.2e}" in lines[1]
    assert "0 violations" in lines[3]


def test_scene_backends_give_the_stand_ins_their_primitives_materials():
    """The full-scene mesh backend shades each stand-in triangle with its primitive's colour and
    material row, so the two renders differ in geometry only."""
    from core.backends.hits import Hits
    from core.compare.comparison import StandIns, scene_backends
    from core.scene import Ellipsoids, Spheres

    spheres = Spheres(
        CENTERS, RADII, colors=np.eye(3)[: len(RADII)], material=[1, 0, 2][: len(RADII)]
    )
    ellipsoids = Ellipsoids([np.diag([0.3, 0.2, 0.1, 1.0])], material=[2])
    stand_ins = StandIns.uv_spheres(spheres, ellipsoids, 12, 6)
    _, mesh = scene_backends(spheres, ellipsoids, stand_ins)
    rows = np.arange(len(stand_ins.triangles))
    hits = Hits(
        t=np.ones(len(rows)),
        primitive=rows,
        object=rows,
        position=np.zeros((len(rows), 3)),
        normal=np.tile([0.0, 0, 1], (len(rows), 1)),
    )
    surface = mesh.surface(hits)
    owner = stand_ins.primitive
    expected = np.r_[spheres.material, ellipsoids.material][owner]
    np.testing.assert_array_equal(surface.materials(), expected)
    np.testing.assert_array_equal(surface.color, np.r_[spheres.colors, ellipsoids.colors][owner])
