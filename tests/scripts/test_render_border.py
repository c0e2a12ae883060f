"""A .blend's render border: the region is rendered as Blender does, with crop the result has
the border's size, without crop the full frame with the outside transparent."""

from __future__ import annotations

import numpy as np
import pytest
from exr import read_exr
from script_helpers import make_sphere_blend

pytestmark = pytest.mark.bpy

bpy = pytest.importorskip("bpy")


# Border x 0.25..0.75, y 0.5..1.0 (Blender's y is up) of 33 x 33: columns 8..23, rows 0..16.
COLUMNS, ROWS = slice(8, 24), slice(0, 17)


def bordered(blend, out, crop: bool):
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    render = bpy.context.scene.render
    render.use_border, render.use_crop_to_border = True, crop
    render.border_min_x, render.border_max_x = 0.25, 0.75
    render.border_min_y, render.border_max_y = 0.5, 1.0
    bpy.ops.wm.save_as_mainfile(filepath=str(out), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return out


def channels(images, layer: str = "ViewLayer."):
    return {k[len(layer) :]: v for k, v in images.items() if k.startswith(layer)} or images


@pytest.mark.parametrize("crop", [True, False], ids=["crop", "no-crop"])
def test_render_border_multilayer_and_single_layer(script, tmp_path, crop):
    blend = make_sphere_blend(tmp_path / "ball.blend")
    border = bordered(blend, tmp_path / "border.blend", crop)
    full, multi, single = tmp_path / "full.exr", tmp_path / "multi.exr", tmp_path / "single.exr"
    passes = ("--passes", "depth")
    for source, out, extra in (
        (blend, full, passes),
        (border, multi, passes),
        (border, single, ()),
    ):
        result = script("render.py", source, "-o", out, "--quiet", *extra)
        assert result.returncode == 0, result.stderr
    whole = channels(read_exr(full))
    assert whole["Depth.Z"].shape == (33, 33)
    assert (whole["Depth.Z"][ROWS, COLUMNS] < 1e9).sum() > 20  # the sphere is in the border
    for out, names in ((multi, ("Combined.A", "Combined.R", "Depth.Z")), (single, ("A", "R"))):
        images = channels(read_exr(out))
        for name in names:
            reference = whole["Combined." + name] if "." not in name else whole[name]
            image = images[name]
            if crop:
                assert image.shape == (17, 16), (out.name, name)
                np.testing.assert_array_equal(image, reference[ROWS, COLUMNS])
            else:
                assert image.shape == (33, 33), (out.name, name)
                np.testing.assert_array_equal(image[ROWS, COLUMNS], reference[ROWS, COLUMNS])
                outside = np.ones((33, 33), bool)
                outside[ROWS, COLUMNS] = False
                if name.endswith("A"):
                    assert np.all(image[outside] == 0.0)  # transparent outside the border
                    assert np.any(reference[outside] > 0)  # where the full render has the ball
