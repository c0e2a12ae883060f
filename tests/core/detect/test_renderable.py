"""core.detect.renderable: the reasons instances and spheres are skipped for, and
core.detect.instances leaving the skipped ones out of a placement."""

from collections import Counter

import numpy as np

from core.detect import renderable
from core.detect.instances import LocalSpheres, place_spheres
from core.detect.renderable import REASONS, instance_reasons, sphere_reasons


def matrices(n, scale=1.0):
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] *= scale
    m[:, 0, 3] = np.arange(n)
    return m


def keep_mask(m, radii):
    """(keep (N,) bool, {reason: count}) of N unit-centred spheres, each placed by its own
    matrix (N, 4, 4) with its own radius (N,), through place_spheres."""
    radii = np.asarray(radii, np.float64)
    n = len(radii)
    local = LocalSpheres.concatenate([np.zeros((1, 3))] * n, [r[None] for r in radii], [None] * n)
    placed = place_spheres(m, np.arange(n), local, np.zeros((n, 3)), np.zeros(n, np.int64))
    keep = ~np.isin(np.arange(n), placed.skipped.instance)
    return keep, dict(Counter(REASONS[c] for c in placed.skipped.reason))


def test_keep_mask_names_each_reason():
    m = matrices(8)
    radii = np.ones(8)
    m[0, 1, 3] = np.nan  # NaN location
    m[1, 2, 3] = np.inf  # infinite location
    m[2, :3, :3] = 0.0  # scale 0
    m[3, 2, 2] = 0.0  # flat: scale 0 on one axis
    m[4, 0, 1] = -np.inf  # infinite linear part
    radii[5] = -0.5
    radii[6] = 0.0
    radii[7] = np.nan
    keep, counts = keep_mask(m, radii)
    assert not keep.any()
    assert counts == {
        "non-finite transform": 3,
        "zero scale": 2,
        "non-finite radius": 1,
        "zero radius": 1,
        "negative radius": 1,
    }


def test_huge_and_tiny_but_finite_values_are_kept():
    m = matrices(4)
    m[0, :3, :3] *= 1e100  # huge scale
    m[1, :3, 3] = 1e150  # far away
    m[2, :3, :3] *= 1e-30  # tiny scale
    m[3, :3, :3] = np.diag([1e3, 1e-2, 3.0])  # uneven, not singular (as core.scene decides)
    radii = np.array([1e100, 1.0, 1e-30, 2.0])
    keep, counts = keep_mask(m, radii)
    assert keep.all() and counts == {}


def test_overflow_of_finite_values_is_out_of_range():
    m = matrices(2, scale=1e150)
    keep, counts = keep_mask(m, [1e200, 1.0])
    np.testing.assert_array_equal(keep, [False, True])
    assert counts == {"out of range": 1}


def test_reason_codes_and_their_order():
    m = matrices(2)
    m[0, :3, :3] = 0.0
    m[0, 0, 3] = np.nan  # both: the non-finite entry is reported
    assert list(instance_reasons(m)) == [renderable.NON_FINITE_TRANSFORM, renderable.KEPT]
    codes = sphere_reasons([[np.nan, 0, 0], [0, 0, 0], [0, 0, 0]], [0.0, np.inf, 1.0])
    assert [REASONS[c] if c >= 0 else None for c in codes] == [
        "non-finite position",
        "non-finite radius",
        None,
    ]


def test_place_spheres_leaves_out_skipped_instances_and_spheres():
    local = LocalSpheres.concatenate(
        [np.zeros((1, 3)), np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])],
        [np.ones(1), np.array([1.0, 0.0, 0.5])],
        [None, None],
    )
    m = matrices(4)
    m[1, :3, :3] = 0.0  # instance 1 (entry 0) at scale 0
    m[2, :3, :3] = np.diag([1.0, 2.0, 3.0])  # instance 2 (entry 1): ellipsoids
    m[3, 1, 3] = np.nan  # instance 3 (entry 1): its three spheres skipped
    entries = np.array([0, 0, 1, 1])
    placed = place_spheres(m, entries, local, np.full((4, 3), 0.5), np.zeros(4, np.int64))
    assert len(placed.spheres) == 1 and len(placed.ellipsoids) == 2  # radius 0 left out
    np.testing.assert_array_equal(placed.spheres.object_id, [0])
    np.testing.assert_array_equal(placed.ellipsoids.object_id, [2, 2])
    np.testing.assert_array_equal(placed.ellipsoid_source, [1, 3])
    np.testing.assert_array_equal(placed.instance_kept, [True, False, True, False])
    np.testing.assert_array_equal(placed.skipped.instance, [1, 2, 3, 3, 3])
    reasons = [REASONS[c] for c in placed.skipped.reason]
    assert reasons == ["zero scale", "zero radius"] + ["non-finite transform"] * 3


def test_place_spheres_of_only_skipped_instances_is_empty():
    local = LocalSpheres.concatenate([np.zeros((1, 3))], [np.ones(1)], [None])
    placed = place_spheres(
        matrices(3, scale=0.0), np.zeros(3, np.int64), local, np.zeros((3, 3)), np.zeros(3)
    )
    assert len(placed.spheres) == 0 and len(placed.ellipsoids) == 0
    assert len(placed.skipped) == 3
