"""render.py and compare.py end to end with the real bpy: the files they write hold the right
pixels (checked against geometry computed here, not against our renderer)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from exr import read_exr
from script_helpers import HALF_WIDTH, SIZE, expected_mask, make_sphere_blend

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

bpy = pytest.importorskip("bpy")


def depth_pass(images):
    return images["ViewLayer.Depth.Z"]


def index_pass(images):
    key = next(
        k
        for k in images
        if k.startswith("ViewLayer.") and k.endswith("Index.X") or k == "ViewLayer.IndexOB.X"
    )
    return images[key], key


def test_sphere_blend_to_multilayer_exr(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "ball.blend")
    out = tmp_path / "render.exr"
    report = tmp_path / "report.json"
    result = script(
        "render.py", blend, "-o", out, "--passes", "depth,normal,index", "--report", report
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.blend", "render.exr", "report.json"]
    images = read_exr(out)
    depth = depth_pass(images)
    hit = depth < 1e9
    np.testing.assert_array_equal(hit, expected_mask(0.0))
    assert depth[16, 16] == pytest.approx(9.0, abs=1e-5)
    normal = np.stack([images[f"ViewLayer.Normal.{c}"] for c in "XYZ"], axis=-1)
    np.testing.assert_allclose(normal[16, 16], (0.0, -1.0, 0.0), atol=1e-5)
    index, key = index_pass(images)
    expected_name = "Object Index" if bpy.app.version >= (5, 0, 0) else "IndexOB"
    assert key == f"ViewLayer.{expected_name}.X"
    assert set(np.unique(index[hit])) == {5.0}
    assert np.all(images["ViewLayer.Combined.A"][hit] == 1.0)
    lit = images["ViewLayer.Combined.R"][hit]
    assert lit.max() > 0.01  # the point light reaches the sphere
    data = json.loads(report.read_text())
    assert data["frames"][0]["spheres"] == 1 and data["width"] == SIZE


def test_three_animated_frames(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "anim.blend", animate=True)
    result = script(
        "render.py", blend, "-o", tmp_path / "frame_###.exr", "--passes", "depth", "--frames", "1:3"
    )
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".exr")
    assert names == ["frame_001.exr", "frame_002.exr", "frame_003.exr"]
    for frame in (1, 2, 3):
        depth = depth_pass(read_exr(tmp_path / f"frame_{frame:03d}.exr"))
        np.testing.assert_array_equal(depth < 1e9, expected_mask(float(frame - 1)))


def test_scene_without_spheres_is_one_warning_line(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "cube.blend", sphere=False)
    result = script("render.py", blend, "-o", tmp_path / "out.png")
    assert result.returncode == 0, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("render.py: warning: "), result.stderr
    assert "no spheres" in lines[0].lower()
    assert (tmp_path / "out.png").exists()


def test_demo_png(script, tmp_path):
    out = tmp_path / "demo.png"
    result = script("render.py", "--resolution", "64x36", "-o", out, "--workers", "1")
    assert result.returncode == 0, result.stderr
    assert "336 spheres" in result.stdout
    image = bpy.data.images.load(str(out))
    try:
        assert tuple(image.size) == (64, 36)
        pixels = np.zeros(64 * 36 * 4, np.float32)
        image.pixels.foreach_get(pixels)
        assert np.ptp(pixels.reshape(-1, 4)[:, :3]) > 0.2  # not a blank image
    finally:
        bpy.data.images.remove(image)


def test_mesh_backend_sees_the_inscribed_mesh(script, tmp_path):
    """--backend mesh: the 8×4 UV mesh of the ball is inside the sphere (every mesh pixel is a
    sphere pixel), contains the ball of radius h_min (DESIGN.md), and is visibly smaller."""
    pytest.importorskip("embreex")
    blend = make_sphere_blend(tmp_path / "ball.blend")
    out = tmp_path / "mesh.exr"
    result = script(
        "render.py", blend, "-o", out, "--passes", "depth", "--backend", "mesh",
        "--tessellation", "8x4",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    mesh_hit = depth_pass(read_exr(out)) < 1e9
    sphere_hit = expected_mask(0.0)
    h_min = np.cos(np.pi / 8) * np.cos(np.pi / 8)  # cos(pi/n_s) cos(pi/(2 n_r)), 8 x 4
    assert not np.any(mesh_hit & ~sphere_hit)
    inner = expected_mask_radius(h_min)
    assert not np.any(inner & ~mesh_hit)
    assert mesh_hit.sum() < sphere_hit.sum()


def expected_mask_radius(radius: float, size: int = SIZE) -> np.ndarray:
    """Pixels whose centre ray passes within ``radius`` of the origin (camera as above)."""
    px = 2 * HALF_WIDTH / size
    u = -HALF_WIDTH + (np.arange(size) + 0.5) * px
    v = HALF_WIDTH - (np.arange(size) + 0.5) * px
    uu, vv = np.meshgrid(u, v)
    d = np.stack([uu, np.ones_like(uu), vv], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.array([0.0, 10.0, 0.0])
    along = d @ c
    return (c @ c - along**2) < radius**2


def test_render_backend_compare_writes_both_renders_heatmaps_and_report(script, tmp_path):
    pytest.importorskip("embreex")
    blend = make_sphere_blend(tmp_path / "ball.blend")
    result = script(
        "render.py", blend, "-o", tmp_path / "ball.png", "--backend", "compare",
        "--tessellation", "8x4",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        ["ball.blend", "ball.png", "ball_mesh.png", "ball_depth_error.png",
         "ball_normal_error.png", "ball_silhouette.png", "ball_report.json"]
    )  # fmt: skip
    report = json.loads((tmp_path / "ball_report.json").read_text())
    assert report["spheres_found"] == 1
    assert report["tessellation"]["segments_rings"] == [[8, 4]]
    sil = report["silhouette"]
    assert sil["mesh_only"] == 0 and sil["analytic_only"] > 0  # the mesh is inscribed
    assert sil["analytic_pixels"] == expected_mask(0.0).sum()
    assert report["depth_error"]["bound_violations"] == 0


def test_render_runs_the_code_of_a_built_extension_zip(script, tmp_path):
    """--extension ZIP: the scripts run exactly what users install (built by build_extension)."""
    import subprocess
    import sys

    from script_helpers import SCRIPTS

    built = subprocess.run(
        [sys.executable, str(SCRIPTS / "build_extension.py"), "--output-dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert built.returncode == 0, built.stderr
    (zip_path,) = tmp_path.glob("analytic_spheres-*.zip")
    blend = make_sphere_blend(tmp_path / "ball.blend")
    report = tmp_path / "report.json"
    result = script(
        "render.py", blend, "-o", tmp_path / "ball.exr", "--passes", "depth",
        "--extension", zip_path, "--report", report,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    assert data["code"] == f"extension zip {zip_path.name}"
    np.testing.assert_array_equal(
        depth_pass(read_exr(tmp_path / "ball.exr")) < 1e9, expected_mask(0.0)
    )
