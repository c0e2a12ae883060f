"""core.passes: the one pass table, and the frame and tiles built from it."""

import numpy as np
import pytest

from core import passes
from core.frame import Frame
from core.render import place
from core.render.tile import Tile, TileResult


def test_every_pass_has_one_spec_and_blender_names_per_version():
    assert passes.KEYS == ("combined", "depth", "normal", "index_ob", "ao", "sphere_id")
    assert passes.DEFAULT_KEYS == ("combined", "depth", "normal", "index_ob", "sphere_id")
    assert len(set(passes.KEYS)) == len(passes.PASSES)
    index = passes.by_key("index_ob")
    assert passes.blender_name(index, (4, 2, 23)) == "IndexOB"
    assert passes.blender_name(index, (5, 0, 1)) == "Object Index"
    assert passes.by_blender_name("IndexOB") is index
    assert passes.by_blender_name("Object Index") is index
    assert passes.by_blender_name("Mist") is None
    assert passes.blender_name(passes.by_key("sphere_id"), (5, 0, 1)) is None
    ao = passes.by_key("ao")
    assert passes.blender_name(ao, (4, 2, 23)) == "AO"
    assert passes.blender_name(ao, (5, 0, 1)) == "Ambient Occlusion"
    assert passes.by_blender_name("Ambient Occlusion") is ao and ao.traced
    assert passes.by_option("index") is index and passes.OPTIONS == (
        "combined",
        "depth",
        "normal",
        "index",
        "ao",
    )
    with pytest.raises(ValueError, match="unknown pass 'mist'; known: combined"):
        passes.by_key("mist")
    with pytest.raises(ValueError, match="choose from combined, depth, normal, index, ao"):
        passes.by_option("index_ob")


def test_a_view_layer_enables_combined_and_its_switched_passes():
    class Layer:
        use_pass_z = True
        use_pass_normal = False
        use_pass_object_index = True
        use_pass_ambient_occlusion = True

    keys = ["combined", "depth", "index_ob", "ao"]
    assert [s.key for s in passes.enabled(Layer())] == keys


def test_frame_and_tiles_follow_the_table():
    frame = Frame.allocate(5, 4, passes.KEYS)
    for spec in passes.PASSES:
        image = frame.passes[spec.key]
        assert image.shape == spec.shape(4, 5) and image.dtype == spec.dtype
        assert np.all(image == spec.background)
        assert getattr(frame, spec.key) is image
    assert Frame.allocate(5, 4, ("combined",)).normal is None
    with pytest.raises(AttributeError):
        frame.mist  # noqa: B018
    tile = Tile(1, 2, 3, 2)
    result = TileResult(tile, {"combined": np.ones((2, 3, 4), np.float32)})
    assert result.depth is None and result.combined.shape == (2, 3, 4)
    place(frame, result)
    assert frame.combined[2:4, 1:4].min() == 1.0 and frame.combined.sum() == 2 * 3 * 4
