"""The GGX albedo tables: stored numbers against their recomputation and Cycles' own, lookups."""

import time

import numpy as np
import pytest

from core.render import microfacet_tables as mt


def test_stored_tables_are_what_the_integration_gives():
    e, e_avg, s = mt.tables()
    rough, mu = mt.node_values(32), mt.node_values(32)
    for j, i in [(0, 31), (5, 3), (17, 20), (31, 31), (31, 9)]:
        assert abs(mt.directional_albedo([rough[i]], [mu[j]])[0] - e[j, i]) < 1e-6
    for i in (0, 13, 31):
        assert abs(mt.average_albedo([rough[i]])[0] - e_avg[i]) < 1e-6
    r16, z16 = mt.node_values(16), mt.node_values(16, 0.99)
    for k, j, i in [(3, 4, 5), (10, 15, 8), (15, 0, 15)]:
        got = mt.schlick_blend_albedo([r16[i]], [r16[j]], [mt.ior_of_z(z16[k])])[0, 0]
        assert abs(got - s[k, j, i]) < 1e-6


@pytest.mark.parametrize(
    "row, col, cycles",  # Cycles' table_ggx_E (scene/shader.tables) at μ = row/31, r = col/31
    [
        (31, 31, 0.306853),
        (1, 1, 0.999451),
        (31, 15, 0.926694),
        (1, 5, 0.891678),
        (16, 24, 0.639428),
    ],
)
def test_albedo_table_agrees_with_cycles(row, col, cycles):
    assert abs(mt.tables()[0][row, col] - cycles) < 5e-4


def test_average_albedo_agrees_with_cycles():
    e_avg = mt.tables()[1]
    for i, cycles in [(31, 0.409137), (16, 0.870874), (8, 0.985805)]:  # table_ggx_Eavg
        assert abs(e_avg[i] - cycles) < 5e-4


def test_lookups_hit_the_nodes_and_interpolate_linearly():
    e = mt.tables()[0]
    x = np.array([0.0, 1.0, 10 / 31, 10.5 / 31])
    y = np.array([1.0, 0.0, 3 / 31, 3 / 31])
    got = mt.lookup_2d(e, x, y)
    np.testing.assert_allclose(got[:3], [e[31, 0], e[0, 31], e[3, 10]], rtol=1e-12)
    np.testing.assert_allclose(got[3], 0.5 * (e[3, 10] + e[3, 11]), rtol=1e-12)
    s = mt.tables()[2]
    z = np.array([4 / 15, 4.5 / 15])
    got = mt.lookup_3d(s, np.full(2, 2 / 15), np.full(2, 7 / 15), z)
    np.testing.assert_allclose(got, [s[4, 7, 2], 0.5 * (s[4, 7, 2] + s[5, 7, 2])], rtol=1e-12)


def test_tables_load_fast():
    mt.tables.cache_clear()
    start = time.perf_counter()
    mt.tables()
    assert time.perf_counter() - start < 0.2
