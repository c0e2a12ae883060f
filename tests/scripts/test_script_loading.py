"""How the scripts start: an installed extension is enabled, a .blend saved with our engine opens
without Blender's "engine not available" line, rates print with a unit prefix, sweep.py takes a
.blend like the other scripts, and the comparison's summary names what it skipped."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import pytest
from script_helpers import REPO, make_sphere_blend, run_script

pytestmark = pytest.mark.bpy

SAVE_WITH_ENGINE = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {repo!r})
    import bpy
    from blender_scripts import project

    package = project.load_project()  # registers the engine
    bpy.ops.wm.open_mainfile(filepath={blend!r})
    bpy.context.scene.render.engine = "ANALYTIC_SPHERES"
    bpy.ops.wm.save_as_mainfile(filepath={blend!r})
    project.unregister_package(package)
    """
)


def blend_with_engine(path):
    """make_sphere_blend's scene, saved with ANALYTIC_SPHERES as its render engine."""
    make_sphere_blend(path, resolution=(16, 12))
    code = SAVE_WITH_ENGINE.format(repo=str(REPO), blend=str(path))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    return path


def test_a_blend_saved_with_our_engine_opens_without_an_error_and_rates_have_units(
    script, tmp_path
):
    blend = blend_with_engine(tmp_path / "engine.blend")
    result = script("render.py", blend, "-o", tmp_path / "out.png")
    assert result.returncode == 0, result.stderr
    output = result.stdout + result.stderr
    assert "not available" not in output and "ERROR" not in output, output
    (line,) = [text for text in result.stdout.splitlines() if "camera rays/s" in text]
    assert "(0.0 M" not in line
    assert any(f" {prefix}camera rays/s" in line for prefix in ("k ", "M ", "G ", ""))


def test_per_second_keeps_digits():
    from blender_scripts import cli

    assert cli.per_second(3072, 0.01, "camera rays") == "307 k camera rays/s"
    assert cli.per_second(2.5e7, 2.0, "camera rays") == "12.5 M camera rays/s"
    assert cli.per_second(5, 2.0, "rays") == "2.5 rays/s"


def test_sweep_py_takes_a_blend(script, tmp_path):
    pytest.importorskip("embreex")
    pytest.importorskip("matplotlib")
    blend = make_sphere_blend(tmp_path / "ball.blend", resolution=(24, 16))
    out = tmp_path / "sweep"
    result = script("sweep.py", blend, "-o", out, "--min-segments", "8", "--max-segments", "16")
    assert result.returncode == 0, result.stderr
    scene = json.loads((out / "sweep.json").read_text())["scene"]
    assert (scene["source"], scene["spheres"], scene["resolution"]) == ("ball.blend", 1, [24, 16])
    assert len((out / "sweep.csv").read_text().splitlines()) == 3  # header, 8x4, 16x8


def test_comparison_summary_names_the_skipped_objects():
    from blender_scripts.compare_scene import summary_lines

    report = {
        "timings": {
            "analytic": {"render": 1.0},
            "mesh": {"render": 2.0, "build": 0.5},
            "render_time_ratio": 2.0,
            "total_time_ratio": 1.5,
        },
        "depth_error": {
            "rel_radius": {"mean": 0.01, "p95": 0.02, "max": 0.03},
            "bound_rel_max": 0.04,
            "bound_violations": 0,
        },
        "normal_error_deg": {"mean": 1.0, "p95": 2.0, "max": 3.0},
        "silhouette": {"iou": 0.99, "analytic_only": 1, "mesh_only": 2},
    }
    extracted = SimpleNamespace(spheres=3, skipped=["Cube", "Plane"], seconds=0.1)
    lines = summary_lines(report, extracted, 8, 6)
    assert "skipped objects 2: Cube, Plane" in lines[0]
    assert "render time ratio mesh/analytic 2.00, total time ratio 1.50" in lines[2]


def test_an_installed_extension_is_enabled_for_the_scripts(script, tmp_path):
    """PyPI bpy starts each process with extensions disabled: the scripts enable an installed
    Analytic Spheres and run its code (report.json's "code" says which)."""
    sys.path.insert(0, str(REPO / "blender_scripts"))
    import build_extension

    sys.path.pop(0)
    (zip_path,) = build_extension.build(tmp_path / "dist", False, [], tmp_path / "wheels")
    env = {"BLENDER_USER_RESOURCES": str(tmp_path / "profile")}
    install = (
        "import bpy; print(bpy.ops.extensions.package_install_files("
        f"filepath={str(zip_path)!r}, repo='user_default', enable_on_install=False))"
    )
    done = subprocess.run(
        [sys.executable, "-c", install],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
    )
    assert "FINISHED" in done.stdout, done.stderr[-2000:]
    report = tmp_path / "r.json"
    result = run_script(
        "render.py", "-o", tmp_path / "o.png", "--resolution", "16x12", "--report", report, env=env
    )
    assert result.returncode == 0, result.stderr
    code = json.loads(report.read_text())["code"]
    assert code == "enabled extension bl_ext.user_default.analytic_spheres"
