"""render.py and the add-on's render engine (F12) make the same image of the same .blend: the
scripts take their settings from the add-on's one settings function (render_settings), Cycles' pixel
filter and (animated) seed included."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from exr import read_exr
from script_helpers import REPO, make_sphere_blend

pytestmark = pytest.mark.bpy

pytest.importorskip("bpy")


HERE = Path(__file__).resolve().parent

ENGINE_RENDER = """
import sys
sys.path[:0] = [{repo!r}]
import bpy
from blender_scripts import project

package = project.load_project()  # registers the add-on
bpy.ops.wm.open_mainfile(filepath={blend!r})
scene = bpy.context.scene
scene.analytic_spheres.shading = "NORMAL"
scene.analytic_spheres.samples = 4
# Cycles' anti-aliasing, saved in the .blend: both must render with it
scene.cycles.pixel_filter_type = "GAUSSIAN"
scene.cycles.filter_width = 2.5
scene.cycles.seed = 7
scene.cycles.use_animated_seed = True
scene.render.engine = "ANALYTIC_SPHERES"
settings = scene.render.image_settings
if hasattr(settings, "media_type"):
    settings.media_type = "IMAGE"
settings.file_format = "OPEN_EXR"
settings.color_depth = "32"
settings.color_mode = "RGBA"
scene.render.filepath = {exr!r}
scene.render.use_file_extension = False
bpy.ops.render.render(write_still=True)
bpy.ops.wm.save_as_mainfile(filepath={blend!r})
project.unregister_package(package)
"""


def test_script_render_equals_the_engines_f12_render(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "ball.blend", resolution=(21, 17))
    engine_exr, script_exr = tmp_path / "engine.exr", tmp_path / "script.exr"
    code = ENGINE_RENDER.format(repo=str(REPO), blend=str(blend), exr=str(engine_exr))
    made = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert made.returncode == 0 and engine_exr.exists(), made.stderr
    result = script("render.py", blend, "-o", script_exr, "--samples", "4", "--quiet")
    assert result.returncode == 0, result.stderr
    engine, ours = read_exr(engine_exr), read_exr(script_exr)
    assert set(engine) == set(ours) == {"R", "G", "B", "A"}
    assert np.ptp(ours["R"]) > 0.1  # not a blank image
    for channel in "RGBA":
        np.testing.assert_allclose(ours[channel], engine[channel], atol=1e-6, err_msg=channel)
    # NORMAL shading (the scene's setting): the sphere's centre pixel faces the camera (-Y).
    normal = np.array([ours[c][8, 10] for c in "RGB"])
    assert np.ptp(normal) > 0.1
