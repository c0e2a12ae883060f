"""core.detect.uvtopology: a Blender UV sphere's segments x rings read back from its topology."""

import numpy as np
import pytest
from mesh_arrays import cube, icosahedron, merged, uv_sphere

from core.detect.spherefit import MeshArrays
from core.detect.uvtopology import uv_tessellation


@pytest.mark.parametrize("segments,rings", [(3, 3), (4, 3), (8, 4), (24, 12), (7, 5), (64, 32)])
def test_uv_spheres_give_back_their_segments_and_rings(segments, rings):
    assert uv_tessellation(uv_sphere(segments, rings)) == (segments, rings)


def test_k_copies_are_recognised_together():
    mesh = merged(*(uv_sphere(24, 12, 1.0, (3 * i, 0, 0)) for i in range(3)))
    assert uv_tessellation(mesh, 3) == (24, 12)
    assert uv_tessellation(mesh, 2) is None  # 3 spheres do not split into 2 equal parts


def test_other_closed_meshes_are_no_uv_sphere():
    assert uv_tessellation(icosahedron()) is None  # 10 "segments" by counts, no poles
    assert uv_tessellation(cube()) is None
    assert uv_tessellation(merged(uv_sphere(8, 4), uv_sphere(12, 6)), 2) is None


def test_a_pole_of_the_wrong_valence_is_no_uv_sphere():
    m = uv_sphere(8, 4)
    extra = np.concatenate([m.edges, [[0, len(m.vertices) - 1]]]).astype(np.int32)  # pole to pole
    assert uv_tessellation(MeshArrays(m.vertices, extra, m.loop_vertex, m.loop_edge,
                                      m.loop_start, m.loop_total)) is None  # fmt: skip
