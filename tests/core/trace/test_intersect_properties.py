"""Invariances of ``intersect_spheres`` (hypothesis), and agreement with a scalar solver.

Exact laws (bit-identical t and index), because the inputs are chosen so that the transformed
inputs are exact in floating point and the solver only sees f = o - c, d/|d| and |d|:
* translating scene and rays by a vector on the data's dyadic grid;
* scaling positions and radii by 4^k (t scales by 4^k; powers of 4, not 2, because square roots
  of powers of 4 are exact: the solver may take sqrt(r - l)·sqrt(r + l));
* scaling the directions by 2^k (t scales by 2^-k).
Approximate laws, for arbitrary factors / vectors (where rounding the transformed inputs moves the
ray by up to ~eps·S, S the size of the coordinates involved): hit/miss agrees unless the ray is
within 16·eps·S of tangency or its origin within 16·eps·S of the surface, and
    |Δt|·|d| <= 16·eps·S·(1 + min(r/h, sqrt(r/(eps·S))))      (h the half chord)
(see test_intersect_accuracy for why the conditioning factor is the problem's own).
Vectorised = scalar: the public call and a Python-float scalar solver (tests/core/reference.py,
same formulation, independent code) agree within 4·eps·max(|f|, r)·(same factor) per sphere;
the nearest index agrees unless two spheres' t lie within that tolerance.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference import float64_pairs, scalar_nearest, scalar_root, scalar_roots

from core.trace.intersect import intersect_spheres

DTYPES = st.sampled_from([np.float64, np.float32])
SETTINGS = settings(max_examples=150, deadline=None)
APPROX_ULP = 16.0
SCALAR_ULP = 4.0


def dyadic(bits: int, frac_bits: int):
    """Floats k / 2^frac_bits with |k| < 2^bits: exact in float32 when bits <= 24."""
    return st.integers(-(2**bits) + 1, 2**bits - 1).map(lambda k: k / 2.0**frac_bits)


def vec(elem):
    return st.tuples(elem, elem, elem)


@st.composite
def dyadic_scene(draw, dtype):
    """(origins, directions, centers, radii, shift) on a dyadic grid; all sums stay exact.

    float64: coordinates k/2^10, |k| < 2^21; shifts k/2^10, |k| < 2^31 (sums < 2^33 ulps).
    float32: coordinates k/2^6, |k| < 2^14; shifts |k| < 2^20 (sums within 24 bits).
    """
    bits, frac, shift_bits = (21, 10, 31) if dtype == np.float64 else (14, 6, 20)
    m = draw(st.integers(1, 6))
    n = draw(st.integers(1, 8))
    centers = draw(st.lists(vec(dyadic(bits, frac)), min_size=m, max_size=m))
    radii = draw(
        st.lists(st.integers(1, 2**bits // 4).map(lambda k: k / 2.0**frac), min_size=m, max_size=m)
    )
    origins = draw(st.lists(vec(dyadic(bits, frac)), min_size=n, max_size=n))
    # directions: towards a sphere's surface neighbourhood, or arbitrary
    directions = []
    for k in range(n):
        j = draw(st.integers(0, m - 1))
        aim = draw(st.booleans())
        if aim:
            offset = draw(vec(st.floats(-1.2, 1.2)))
            target = np.add(centers[j], np.multiply(offset, radii[j]))
            d = target - np.asarray(origins[k])
        else:
            d = np.asarray(draw(vec(dyadic(bits, frac))))
        directions.append(d)
    shift = draw(vec(dyadic(shift_bits, frac)))
    arrays = (origins, directions, centers, radii, shift)
    return tuple(np.asarray(a, dtype=dtype) for a in arrays)


@given(data=st.data(), dtype=DTYPES)
@SETTINGS
def test_dyadic_translation_changes_nothing(data, dtype):
    o, d, c, r, v = data.draw(dyadic_scene(dtype))
    t, i = intersect_spheres(o, d, c, r)
    t2, i2 = intersect_spheres(o + v, d, c + v, r)
    assert np.array_equal(i, i2)
    assert np.array_equal(t, t2)  # bit-identical: o + v and c + v are exact
    tb, ib = intersect_spheres(o + v, d, c + v, r, method="brute")
    assert np.array_equal(tb, t) and np.array_equal(ib, i)


@given(data=st.data(), dtype=DTYPES, k=st.integers(-15, 15))
@SETTINGS
def test_power_of_four_scaling_of_positions_scales_t_exactly(data, dtype, k):
    o, d, c, r, _ = data.draw(dyadic_scene(dtype))
    s = dtype(4.0**k)
    t, i = intersect_spheres(o, d, c, r)
    t2, i2 = intersect_spheres(o * s, d, c * s, r * s)
    assert np.array_equal(i, i2)
    assert np.array_equal(t * s, t2)


@given(data=st.data(), dtype=DTYPES, k=st.integers(-30, 30))
@SETTINGS
def test_power_of_two_direction_scaling_divides_t_exactly(data, dtype, k):
    o, d, c, r, _ = data.draw(dyadic_scene(dtype))
    s = dtype(2.0**k)
    t, i = intersect_spheres(o, d, c, r)
    t2, i2 = intersect_spheres(o, d * s, c, r)
    assert np.array_equal(i, i2)
    assert np.array_equal(t / s, t2)


# ---- approximate laws: one sphere, general floats --------------------------------------------


def sane(lo, hi):
    """Floats in [lo, hi] with magnitudes below 1e-6 flushed to 0: subnormal and extreme values
    are the job of the dedicated tests at the end of this file."""
    return st.floats(lo, hi).map(lambda x: x if abs(x) > 1e-6 else 0.0)


COORD = sane(-1e4, 1e4)


@st.composite
def one_sphere_rays(draw, dtype, n=8):
    """One sphere (c (1,3), r (1,)) and n rays aimed within 1.5 r of its centre (most hit)."""
    c = np.array([draw(vec(COORD))])
    r = np.array([draw(st.floats(1e-3, 1e3))])
    o = np.array(draw(st.lists(vec(COORD), min_size=n, max_size=n)))
    # (no subnormal offsets: test_subnormal_direction_components_do_not_break_the_ray's job)
    offset = sane(-1.5, 1.5)
    offsets = np.array(draw(st.lists(vec(offset), min_size=n, max_size=n)))
    d = c + offsets * r - o
    d *= draw(st.floats(1e-2, 1e2))
    assume(np.all(np.linalg.norm(d, axis=1) > 1e-6 * (np.abs(o).max() + 1)))
    return tuple(a.astype(dtype) for a in (o, d, c, r))


def approx_tolerance(o, d, c, r, dtype, size):
    """(tolerance on t (N,), ambiguous (N,) bool) for a ray perturbed by ~eps·size sideways."""
    ref = float64_pairs(o, d, np.repeat(c, len(o), 0), np.repeat(r, len(o)))
    u = float(np.finfo(dtype).eps) * size
    r64 = float(r[0])
    with np.errstate(divide="ignore"):
        cond = 1 + np.minimum(r64 / ref["half_chord"], np.sqrt(r64 / u))
    tol = APPROX_ULP * u * cond / ref["dlen"]
    amb = (np.abs(ref["gap"]) <= APPROX_ULP * u) | (np.abs(ref["fnorm"] - r64) <= APPROX_ULP * u)
    return tol, amb


def assert_close(t, i, t2, i2, tol, amb):
    agree = ~amb
    assert np.array_equal(i[agree], i2[agree])
    both = agree & np.isfinite(t) & np.isfinite(t2)
    err = np.abs(t[both].astype(np.float64) - t2[both])
    assert (err <= tol[both]).all(), f"|Δt| {err.max():.3g} > {tol[both][np.argmax(err)]:.3g}"


@given(data=st.data(), dtype=DTYPES, shift=vec(sane(-1e5, 1e5)))
@SETTINGS
def test_translation_changes_t_only_by_rounding(data, dtype, shift):
    o, d, c, r = data.draw(one_sphere_rays(dtype))
    v = np.array(shift, dtype)
    t, i = intersect_spheres(o, d, c, r)
    o2, c2 = o + v, c + v
    t2, i2 = intersect_spheres(o2, d, c2, r)
    size = max(np.abs(o).max(), np.abs(c).max(), np.abs(o2).max(), np.abs(c2).max(), r[0])
    tol, amb = approx_tolerance(o, d, c, r, dtype, float(size))
    assert_close(t, i, t2, i2, tol, amb)


@given(data=st.data(), dtype=DTYPES, s=st.floats(1e-3, 1e3))
@SETTINGS
def test_scaling_positions_scales_t(data, dtype, s):
    o, d, c, r = data.draw(one_sphere_rays(dtype))
    s = dtype(s)
    t, i = intersect_spheres(o, d, c, r)
    t2, i2 = intersect_spheres(o * s, d, c * s, r * s)
    size = max(np.abs(o).max(), np.abs(c).max(), r[0])
    tol, amb = approx_tolerance(o, d, c, r, dtype, float(size))
    assert_close(t, i, t2 / np.float64(s), i2, tol, amb)


@given(data=st.data(), dtype=DTYPES, k=st.floats(1e-3, 1e3))
@SETTINGS
def test_scaling_directions_divides_t(data, dtype, k):
    o, d, c, r = data.draw(one_sphere_rays(dtype))
    k = dtype(k)
    t, i = intersect_spheres(o, d, c, r)
    t2, i2 = intersect_spheres(o, d * k, c, r)
    size = max(np.abs(o - c).max(), r[0])
    tol, amb = approx_tolerance(o, d, c, r, dtype, float(size))
    assert_close(t, i, t2 * np.float64(k), i2, tol, amb)


# ---- vectorised = scalar ------------------------------------------------------------------


@st.composite
def small_scene(draw, dtype):
    """Up to 5 spheres and 6 rays (aimed or arbitrary), random per-ray t_min / t_max."""
    m = draw(st.integers(1, 5))
    n = draw(st.integers(1, 6))
    c = np.array(draw(st.lists(vec(sane(-100, 100)), min_size=m, max_size=m)))
    r = np.array(draw(st.lists(sane(1e-2, 50), min_size=m, max_size=m)))
    o = np.array(draw(st.lists(vec(sane(-100, 100)), min_size=n, max_size=n)))
    d = np.empty((n, 3))
    for k in range(n):
        if draw(st.booleans()):
            j = draw(st.integers(0, m - 1))
            d[k] = c[j] + np.array(draw(vec(sane(-1.2, 1.2)))) * r[j] - o[k]
        else:  # magnitudes below 1e-3 (subnormals...) are test_extreme_direction_lengths' job
            d[k] = draw(vec(st.floats(-10, 10).map(lambda x: x if abs(x) > 1e-3 else 0.0)))
    norms = np.linalg.norm(d, axis=1)
    assume(np.all((norms == 0) | (norms > 1e-3)))
    t_min = np.array(draw(st.lists(st.sampled_from([0.0, -1.0, 0.5, 2.0]), min_size=n, max_size=n)))
    t_max = np.array(
        draw(st.lists(st.sampled_from([np.inf, 1.0, 3.0, 100.0]), min_size=n, max_size=n))
    )
    return tuple(a.astype(dtype) for a in (o, d, c, r, t_min, t_max))


@given(data=st.data(), dtype=DTYPES)
@settings(max_examples=300, deadline=None)
def test_vectorised_result_equals_the_scalar_solver(data, dtype):
    """Per ray: a hit is a root (within tolerance) of the sphere it names, inside (t_min, t_max),
    and no sphere is clearly nearer; a miss means no sphere has a root clearly inside. Spheres
    within tolerance of tangency or with a root within tolerance of t_min / t_max are excused."""
    o, d, c, r, t_min, t_max = data.draw(small_scene(dtype))
    t, index = intersect_spheres(o, d, c, r, t_min, t_max)
    assert t.dtype == dtype and index.dtype == np.int64
    eps = float(np.finfo(dtype).eps)
    cs = [[float(x) for x in row] for row in c]  # the scalar solver sees the same (rounded) data
    rs = [float(x) for x in r]
    for k in range(len(o)):
        ok, dk = [float(x) for x in o[k]], [float(x) for x in d[k]]
        lo, hi = float(t_min[k]), float(t_max[k])
        geo = float64_pairs(
            np.repeat(o[k : k + 1], len(c), 0), np.repeat(d[k : k + 1], len(c), 0), c, r
        )
        roots, tol, excused = [], [], []
        for j in range(len(c)):
            u = eps * geo["scale"][j]
            with np.errstate(divide="ignore"):
                cond = 1 + min(rs[j] / geo["half_chord"][j], math.sqrt(rs[j] / u))
            tol.append(SCALAR_ULP * u * cond / geo["dlen"][j])
            roots.append(scalar_roots(ok, dk, cs[j], rs[j]) or ())
            near_edge = abs(geo["gap"][j]) <= SCALAR_ULP * u
            near_bound = any(abs(x - b) <= tol[j] for x in roots[j] for b in (lo, hi))
            excused.append(near_edge or near_bound)
        inside = [scalar_root(ok, dk, cs[j], rs[j], lo, hi) for j in range(len(c))]
        got_t, got_j = float(t[k]), int(index[k])
        if got_j >= 0:
            assert lo < got_t < hi
            assert excused[got_j] or any(abs(got_t - x) <= tol[got_j] for x in roots[got_j])
            for j in range(len(c)):  # nothing clearly nearer
                assert excused[j] or inside[j] >= got_t - tol[j] - tol[got_j]
        else:
            assert got_t == math.inf and got_j == -1
            assert all(excused[j] or inside[j] == math.inf for j in range(len(c)))
        best_t, best_j = scalar_nearest(ok, dk, cs, rs, lo, hi)
        if not any(excused) and best_j >= 0 and got_j != best_j:  # only a near tie may swap
            assert abs(inside[got_j] - best_t) <= tol[got_j] + tol[best_j]


def test_extreme_direction_lengths_divide_t_too():
    """Scaling a direction by 2^k divides t by 2^k for every k where t stays representable: the
    direction's length must not be computed as sqrt(d·d) overflowing / underflowing on the way.

    From (0, 0, -5) along +z·2^k to the unit sphere at 0: t = 4/2^k. float64 |d|² overflows at
    k >= 512 and underflows below k = -537; float32 at k >= 64 and k < -74.
    """
    bad = {}
    for dtype, ks in ((np.float64, range(-1000, 1001, 37)), (np.float32, range(-120, 121, 7))):
        ks = np.array(ks)
        scale = 2.0 ** ks.astype(np.float64)
        with np.errstate(over="ignore", divide="ignore"):
            expected = (4 / scale).astype(dtype)
            keep = np.isfinite(expected) & (expected > 0) & np.isfinite(scale.astype(dtype))
        keep &= scale.astype(dtype) > 0
        o = np.tile(np.array([0, 0, -5], dtype), (keep.sum(), 1))
        d = np.zeros((keep.sum(), 3), dtype)
        d[:, 2] = scale[keep]
        t, i = intersect_spheres(o, d, np.zeros((1, 3), dtype), np.ones(1, dtype))
        wrong = (t != expected[keep]) | (i != 0)
        if wrong.any():
            bad[np.dtype(dtype).name] = ks[keep][wrong].tolist()
    assert not bad, f"t != 4/2^k (or a miss) for these k: {bad}"


def test_scaling_holds_over_the_whole_exponent_range():
    """Scaling positions and radii by 2^k scales t by 2^k (to 4 ulp of max(|f|, r), the same
    index) for every k that keeps the data and t normal floats: no intermediate (|f|², |f|² - r²,
    Δ) may overflow or underflow on the way.

    Scene: the unit sphere at 0; rays from (0, 0, -5) and (0.5, 0.25, -5) along +z, from the
    centre along (1, 2, 3), from (0.5, 0, 0) inside along -x. float64 k in -1015..1015, float32
    k in -120..120. Wrong answers show up as misses or as the far root.
    """
    bad = {}
    for dtype, ks in ((np.float64, range(-1015, 1016, 29)), (np.float32, range(-120, 121, 5))):
        o = np.array([[0, 0, -5], [0.5, 0.25, -5], [0, 0, 0], [0.5, 0, 0]], dtype)
        d = np.array([[0, 0, 1], [0, 0, 1], [1, 2, 3], [-1, 0, 0]], dtype)
        c = np.zeros((1, 3), dtype)
        r = np.ones(1, dtype)
        t0, i0 = intersect_spheres(o, d, c, r)
        assert (i0 == 0).all()
        # 4 U: U = eps·max(|f|, r) in units of d, |f| <= 5.1 here
        tol = 4 * np.finfo(dtype).eps * np.maximum(np.linalg.norm(o, axis=1), 1)
        tol /= np.linalg.norm(d, axis=1)
        for k in ks:
            s = 2.0**k
            t, i = intersect_spheres(o * dtype(s), d, c * dtype(s), r * dtype(s))
            close = np.abs(t.astype(np.float64) / s - t0) <= tol
            if not (np.array_equal(i, i0) and close.all()):
                bad.setdefault(np.dtype(dtype).name, []).append(k)
    assert not bad, f"t(2^k scene) != 2^k t(scene) for these k: {bad}"


def test_subnormal_direction_components_do_not_break_the_ray():
    """A direction with a subnormal component is a fine direction: straight at the unit sphere
    from (0, 0, -5) with a 1e-310 (float64) / 1e-40 (float32) sideways part still hits at t = 4;
    likewise an origin inside, off the axis by a subnormal amount."""
    for dtype, tiny in ((np.float64, 1e-310), (np.float32, 1e-40)):
        c, r = np.zeros((1, 3), dtype), np.ones(1, dtype)
        o = np.array([[0, 0, -5], [0, 0, -5], [tiny, 0, 0], [0, 0, 0.5]], dtype)
        d = np.array([[tiny, 0, 1], [0, tiny, -1], [0, 0, 1], [tiny, tiny, 1]], dtype)
        t, i = intersect_spheres(o, d, c, r)
        assert i.tolist() == [0, -1, 0, 0], f"{np.dtype(dtype).name}: {t}, {i}"
        assert np.allclose(t[[0, 2, 3]], [4, 1, 0.5], rtol=4 * np.finfo(dtype).eps)
