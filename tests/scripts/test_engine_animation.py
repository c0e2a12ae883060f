"""An animation rendered through our render engine, the way a farm runs ``blender -b f.blend -a``
(PyPI bpy equivalent: ``bpy.ops.render.render(animation=True)``), writes three correct frames."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from exr import read_exr
from script_helpers import ANIMATE, REPO, expected_mask, make_sphere_blend

pytestmark = pytest.mark.bpy

pytest.importorskip("bpy")


def test_engine_renders_three_frames(tmp_path):
    blend = make_sphere_blend(tmp_path / "anim.blend", animate=True)
    code = ANIMATE.format(repo=str(REPO), blend=str(blend), pattern=str(tmp_path / "frame_###"))
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=240
    )
    assert result.returncode == 0, result.stderr[-2000:]
    names = sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".exr")
    assert names == ["frame_001.exr", "frame_002.exr", "frame_003.exr"]
    for frame in (1, 2, 3):
        images = read_exr(tmp_path / f"frame_{frame:03d}.exr")
        depth = images["ViewLayer.Depth.Z"]
        np.testing.assert_array_equal(depth < 1e9, expected_mask(float(frame - 1)))
