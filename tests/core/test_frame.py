"""core.frame: pass layout and the one conversion to Blender's bottom-first buffers."""

import numpy as np
import pytest

from core.frame import BACKGROUND_DEPTH, Frame, from_blender, to_blender


def test_row_order_and_round_trip():
    image = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4)  # 2 rows, 3 columns
    flat = to_blender(image)
    assert flat.dtype == np.float32 and flat.shape == (24,)
    # Blender's buffer starts with the bottom-left pixel, channels interleaved
    assert flat[:4].tolist() == image[1, 0].tolist()
    assert flat[4:8].tolist() == image[1, 1].tolist()
    assert np.array_equal(from_blender(flat, 3, 2, 4), image)
    gray = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert to_blender(gray).tolist() == [3, 4, 1, 2]
    assert np.array_equal(from_blender(to_blender(gray), 2, 2, 1), gray)
    with pytest.raises(ValueError, match="expected 3x2x4"):
        from_blender(flat[:-1], 3, 2, 4)


def test_allocate_and_blender_pass_names():
    f = Frame.allocate(4, 3, ("combined", "depth", "index_ob"))
    assert f.combined.shape == (3, 4, 4) and f.combined.dtype == np.float32
    assert np.all(f.depth == BACKGROUND_DEPTH) and f.normal is None and f.sphere_id is None
    f.index_ob[0, 0] = 7  # top-left pixel
    assert f.blender_pass("IndexOB")[8] == 7  # the top row comes last in Blender's buffer
    assert np.array_equal(f.blender_pass("Object Index"), f.blender_pass("IndexOB"))
    assert f.blender_pass("Combined").size == 48
    with pytest.raises(ValueError, match="not rendered"):
        f.blender_pass("Normal")
    with pytest.raises(ValueError, match="unknown pass"):
        f.blender_pass("Mist")
