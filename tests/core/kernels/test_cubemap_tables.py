"""The compiled cube-map build and tables (core.kernels.cubemap_build, core.kernels.
cubemap_tables) against the numpy code: the key order, the cell lists, the float64 query tables
and the unshadowed spheres, bit for bit, for points outside, inside and among the spheres, with
and without reach, with ties, spheres straddling cube faces, huge and tiny radii, and none."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from ray_scenes import overlapping_spheres  # noqa: E402

from core.kernels import loader  # noqa: E402
from core.kernels.cubemap_tables import cell_chunks, query_tables_compiled  # noqa: E402
from core.trace.binning import key_order  # noqa: E402
from core.trace.cubemap import CubeMap  # noqa: E402


def numpy_map(*args):
    loader.switch_off(True)
    try:
        cube = CubeMap.around(*args)
        with np.errstate(over="ignore"):  # bounds beyond float32's range
            tables = cube._tables(np.float64)
        unshadowed = cube.unshadowed() if cube.reach == 0 else None
        return cube, tables, unshadowed
    finally:
        loader.switch_off(False)


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    np.testing.assert_array_equal(a.view(np.uint8), b.view(np.uint8))


def assert_same_map(eye, c, r, cells, reach=0.0, workers=None):
    ours = CubeMap.around(eye, c, r, cells, reach)
    reference, tables, unshadowed = numpy_map(eye, c, r, cells, reach)
    assert ours.grids == reference.grids
    for name in ("start", "items", "key", "sphere_key", "holds_eye"):
        same_bits(getattr(ours, name), getattr(reference, name))
    for mine, theirs in zip(ours._tables(np.float64), tables, strict=True):
        same_bits(mine, theirs)
    if reach == 0:
        same_bits(ours.unshadowed(), unshadowed)
    assert loader.failure() is None  # the kernels ran (a failing one falls back to numpy)
    return ours


def scattered(rng, m, lo, hi):
    """m spheres with centres in [-20, 20]³ and log-uniform radii in [lo, hi]."""
    c = rng.uniform(-20, 20, (m, 3))
    return c, np.exp(rng.uniform(np.log(lo), np.log(hi), m))


@pytest.mark.parametrize("eye", [(3.0, -40.0, 7.5), (0.25, 0.5, -0.75), (60.0, 0.0, 0.0)])
@pytest.mark.parametrize("reach", [0.0, 0.3])
def test_tables_equal_the_numpy_code(eye, reach):
    rng = np.random.default_rng(int(10 * reach) + 3)
    c, r = overlapping_spheres(rng, 3000, np.float64)
    assert_same_map(eye, c, r, 20_000, reach)


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_many_spheres_split_over_threads(workers, monkeypatch):
    """More spheres than one chunk (core.kernels.cubemap_build.MIN_CHUNK): the chunks' lists
    join in the key order, for any number of workers."""
    monkeypatch.setattr("core.kernels.cubemap_build.MIN_CHUNK", 1000)
    rng = np.random.default_rng(workers)
    c, r = scattered(rng, 20_000, 0.01, 0.5)
    for module in (
        "core.trace.threads",
        "core.kernels.cubemap_build",
        "core.kernels.cubemap_tables",
    ):
        monkeypatch.setattr(f"{module}.default_workers", lambda: workers)
    assert_same_map((30.0, 25.0, 40.0), c, r, 1 << 14)
    assert_same_map((0.0, 0.0, 0.0), c, r, 1 << 14)


def test_spheres_straddling_cube_faces_and_holding_the_point():
    """Centres on the cube's edges and diagonals (|g_k| equal), spheres that hold the point or
    touch it, huge and tiny radii."""
    rng = np.random.default_rng(7)
    d = np.array([(1, 1, 0), (1, -1, 1), (-1, -1, -1), (0, 0, 1), (1, 0, -1), (0, -1, 0)], float)
    c = np.concatenate([d * s for s in rng.uniform(0.5, 30, 40)])
    r = np.concatenate([np.full(6, s) for s in np.exp(rng.uniform(-12, 4, 40))])
    c = np.concatenate([c, [(0.1, 0.0, 0.0), (2.0, 0.0, 0.0)]])
    r = np.concatenate([r, [0.5, 2.0]])  # holds the point; touches it
    assert_same_map((0.0, 0.0, 0.0), c, r, 4096)
    assert_same_map((0.0, 0.0, 0.0), c * 1e150, r * 1e150, 4096)
    assert_same_map((5.0, 5.0, 5.0), c * 1e-150, r * 1e-150, 4096, 1e-151)


def test_equal_keys_keep_the_index_order():
    """Many spheres at the same distance (ties, among them 0.0 and -0.0 keys)."""
    c = np.array([(3.0, 0.0, 0.0), (0.0, 3.0, 0.0), (0.0, 0.0, -3.0)] * 50)
    c = c + np.repeat(np.arange(50), 3)[:, None] * 1e-3
    r = np.ones(len(c))
    ours = assert_same_map((0.0, 0.0, 0.0), c, r, 2048)
    assert len(ours.items) > len(c)
    c = np.array([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-2.0, 0.0, 0.0), (0.0, 0.0, 1.0)] * 30)
    assert_same_map((0.0, 0.0, 0.0), c, np.ones(len(c)), 512)  # keys 0.0, from the point


def test_key_order_equals_numpy_lexsort():
    kern = loader.kernels()
    rng = np.random.default_rng(2)
    key = np.concatenate(
        [
            rng.normal(size=5000) * 10.0 ** rng.integers(-300, 300, 5000),
            [0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, -5e-324, 0.0, -0.0],
            np.repeat(rng.normal(size=20), 30),  # ties
        ]
    )
    key = key[rng.permutation(len(key))]
    for keys in (key, key[:0], key[:1], np.full(100, 2.5)):
        order, sorted_key = np.empty(len(keys), np.int64), np.empty(len(keys))
        kern.cubemap_build.key_order(keys, order, sorted_key)
        np.testing.assert_array_equal(order, key_order(keys)[0])
        same_bits(sorted_key, keys[order])


def test_no_spheres_and_one():
    for m in (0, 1):
        c, r = np.full((m, 3), 4.0), np.ones(m)
        assert_same_map((0.0, 0.0, 0.0), c, r, 64)
        assert_same_map((0.0, 0.0, 0.0), c, r, 64, 0.5)


def test_next_bounds_round_down_to_float32():
    """Keys whose bounds round up in float32, overflow it, are tiny or negative."""
    kern = loader.kernels()
    key = np.array([-1e39, -3.0, -1e-46, 0.0, 1e-46, 1 + 2**-30, 3.4e38, 3.5e38, 1e300])
    start = np.array([0, 4, 4, len(key)])
    rows, items32, bounds = query_tables_compiled(
        np.zeros(3), np.zeros((1, 3)), np.ones(1), 0.0, start, np.zeros(len(key), int), key, 1e-9
    )
    assert kern is not None and items32.dtype == np.int32
    nxt = np.full(len(key), np.inf)
    nxt[:-1] = key[1:] - (1e-9 + 1e-9 * np.abs(key[1:]))
    nxt[3] = np.inf  # the first cell's last item
    with np.errstate(over="ignore"):
        low = nxt.astype(np.float32)
    same_bits(
        bounds, np.where(low > nxt, np.nextafter(low, np.float32(-np.inf)), low).astype(float)
    )


def test_cell_chunks_cover_the_cells():
    start = np.array([0, 0, 5, 5, 9, 30, 30, 31])
    for workers in (1, 2, 3, 8):
        chunks = cell_chunks(start, workers)
        assert chunks[0][0] == 0 and chunks[-1][1] == len(start) - 1
        assert all(a[1] == b[0] for a, b in zip(chunks[:-1], chunks[1:], strict=True))
    assert cell_chunks(np.zeros(1, np.int64), 2) == []


def test_declines_without_kernels():
    loader.switch_off(True)
    try:
        args = (np.zeros(3), np.zeros((0, 3)), np.zeros(0), 0.0, np.zeros(1, int))
        assert query_tables_compiled(*args, np.zeros(0, int), np.zeros(0), 1e-9) is None
    finally:
        loader.switch_off(False)
