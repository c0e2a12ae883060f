"""The seed's cases of the public intersection API, on hand-made rays."""

import numpy as np
import pytest

from core import intersect_spheres, occluded_spheres

UNIT = (np.zeros((1, 3)), np.ones(1))


def one(o, d, centers=UNIT[0], radii=UNIT[1], **kw):
    t, i = intersect_spheres(np.array([o], float), np.array([d], float), centers, radii, **kw)
    return t[0], i[0]


def test_two_roots_give_the_nearest():
    assert one([0, 0, -5], [0, 0, 1]) == (4.0, 0)


def test_tangent_ray_hits_once():
    t, i = one([1, 0, -5], [0, 0, 1])
    assert i == 0 and t == pytest.approx(5.0)


def test_no_real_root_misses():
    assert one([0, 1.5, -5], [0, 0, 1]) == (np.inf, -1)


def test_roots_behind_the_origin_are_discarded():
    assert one([0, 0, 5], [0, 0, 1]) == (np.inf, -1)


def test_origin_inside_hits_the_far_side():
    assert one([0, 0, 0.5], [0, 0, 1]) == (0.5, 0)
    assert one([0, 0, 0], [0, 0, -1]) == (1.0, 0)


def test_t_is_in_units_of_the_given_direction():
    assert one([0, 0, -5], [0, 0, 2]) == (2.0, 0)


def test_interval_is_open_and_selects_the_far_root():
    assert one([0, 0, -5], [0, 0, 1], t_min=4.0) == (6.0, 0)
    assert one([0, 0, -5], [0, 0, 1], t_max=4.0) == (np.inf, -1)


def test_equal_t_smaller_index_wins():
    centers = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0.0]])
    t, i = one([0, 0, -5], [0, 0, 1], centers, np.ones(3))
    assert (t, i) == (4.0, 0)


def test_invalid_rays_miss_and_empty_inputs_work():
    o = np.array([[0, 0, -5], [np.nan, 0, 0], [0, 0, -5], [0, 0, -5.0]])
    d = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 0], [np.inf, 0, 0.0]])
    t, i = intersect_spheres(o, d, *UNIT)
    assert t.tolist() == [4.0, np.inf, np.inf, np.inf]
    assert i.tolist() == [0, -1, -1, -1]
    t, i = intersect_spheres(o, d, np.zeros((0, 3)), np.zeros(0))
    assert np.isinf(t).all() and (i == -1).all() and i.dtype == np.int64
    t, i = intersect_spheres(np.zeros((0, 3)), np.zeros((0, 3)), *UNIT)
    assert t.shape == (0,) and i.shape == (0,)
    assert occluded_spheres(o, d, *UNIT).tolist() == [True, False, False, False]


def test_bad_spheres_name_the_first_bad_index():
    with pytest.raises(ValueError, match="sphere 1"):
        intersect_spheres(np.zeros((1, 3)), np.ones((1, 3)), np.zeros((3, 3)), [1, 0, -1])
    with pytest.raises(ValueError, match="sphere 2"):
        intersect_spheres(
            np.zeros((1, 3)), np.ones((1, 3)), [[0, 0, 0], [1, 1, 1], [0, np.inf, 0]], [1, 1, 1]
        )


def test_wrong_shapes_name_the_argument():
    with pytest.raises(ValueError, match=r"origins .*\(4,\)"):
        intersect_spheres(np.zeros(4), np.ones((1, 3)), *UNIT)
    with pytest.raises(ValueError, match="radii"):
        intersect_spheres(np.zeros((1, 3)), np.ones((1, 3)), np.zeros((2, 3)), np.ones(3))
    with pytest.raises(ValueError, match="t_min"):
        intersect_spheres(np.zeros((2, 3)), np.ones((2, 3)), *UNIT, t_min=np.zeros(3))


def test_dtypes_are_kept_and_promoted():
    o32 = np.array([[0, 0, -5]], np.float32)
    d32 = np.array([[0, 0, 1]], np.float32)
    c32, r32 = np.zeros((1, 3), np.float32), np.ones(1, np.float32)
    assert intersect_spheres(o32, d32, c32, r32)[0].dtype == np.float32
    assert intersect_spheres(o32, d32, c32, np.ones(1))[0].dtype == np.float64


@pytest.mark.parametrize("point", ([0.5, -30.0, 2.0], [np.nan, 0.0, 0.0]), ids=("eye", "nan"))
@pytest.mark.parametrize("dtype", (np.float64, np.float32))
def test_broadcast_origins_answer_like_copied_ones(point, dtype):
    """One point broadcast to every ray (np.broadcast_to, never copied out) gives what the
    materialised origins give, with any workers and bounds (a NaN point: every ray misses)."""
    rng = np.random.default_rng(3)
    c = rng.uniform(-10, 10, (200, 3)).astype(dtype)
    r = rng.uniform(0.2, 1.0, 200).astype(dtype)
    d = (rng.uniform(-10, 10, (5000, 3)) - np.nan_to_num(point)).astype(dtype)
    shared = np.broadcast_to(np.asarray(point, dtype), d.shape)
    copied = np.ascontiguousarray(shared)
    t_max = rng.uniform(0.5, 2.0, len(d)).astype(dtype)
    for hi in (np.inf, t_max):
        t0, i0 = intersect_spheres(copied, d, c, r, 0.0, hi, method="brute")
        for workers in (1, 2):
            t, i = intersect_spheres(shared, d, c, r, 0.0, hi, workers=workers)
            assert np.array_equal(i, i0) and np.array_equal(t, t0)
            blocked = occluded_spheres(shared, d, c, r, 0.0, hi, workers=workers)
            assert np.array_equal(blocked, i0 >= 0)
    assert (i0 >= 0).any() == bool(np.isfinite(point).all())
