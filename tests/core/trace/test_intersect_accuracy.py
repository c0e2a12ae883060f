"""Accuracy of ``intersect_spheres`` against an exact reference (mpmath, 60 digits).

Units. For a ray (o, d) and a sphere (c, r), f = o - c, l = distance of c from the ray's line,
h = sqrt(r² - l²) the half chord, eps = the dtype's machine epsilon (2^-52, 2^-23) and
    U = eps · max(|f|, r)    ("one ulp of max(|o - c|, r)", a length).
Errors are distances along the ray, |t - t*|·|d|, in units of U; t* is the exact nearest root
t > 0 of the exact binary inputs.

Asserted bounds; in brackets the maxima measured on this file's populations (6k exact float64,
6k exact + 200k float64-referenced float32 rays, also scaled to 2^±600 / 2^±70) and, after the
slash, on 2M further float32 and 40k further exact float64 rays:
* hit/miss agrees with the exact answer unless the ray is within TANGENCY_ULP = 4 U of tangency
  (|l - r| <= 4 U) or its origin within 4 U of the surface (||f| - r| <= 4 U)  [2.2 / 2.2 U];
* rays that are not grazing (h >= r/2): |t - t*|·|d| <= T_ULP = 5 U  [f64 3.8, f32 4.2 /
  f64 3.6, f32 4.2 U];
* every hit: <= COND_ULP = 3 U · (1 + min(r/h, sqrt(r/U)))  [2.1 / 2.1]. The factor is the problem's
  own conditioning: a ray moved sideways by δ moves a grazing hit point by δ·r/h (at most
  ~sqrt(r·δ)); no formulation does better from inputs rounded to U.
The textbook b² - 4ac root is shown to fail on a small sphere far from the eye (r = 0.1 at
1e7), so these tests guard the formulation, not just the code's current state.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from reference import (
    COND_ULP,
    T_ULP,
    ambiguous,
    conditioning,
    eps_of,
    error_in_ulp,
    exact_pairs,
    float64_pairs,
    naive_root,
)

from core.trace.intersect import intersect_spheres, occluded_spheres

DTYPES = (np.float64, np.float32)
RAYS_PER_SPHERE = 20


def log_uniform(rng, lo, hi, size):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), size))


def signed_coords(rng, size):
    """Coordinates log-uniform in magnitude over 1e-3..1e7, random signs."""
    return log_uniform(rng, 1e-3, 1e7, size) * rng.choice([-1.0, 1.0], size)


def unit_vectors(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def random_spheres(rng, n_spheres, per):
    """Sphere of each ray: n_spheres spheres, each repeated ``per`` times (C (K, 3), R (K,))."""
    c = signed_coords(rng, (n_spheres, 3))
    r = log_uniform(rng, 1e-4, 1e4, n_spheres)
    return np.repeat(c, per, axis=0), np.repeat(r, per)


def aimed_rays(rng, n_spheres, per, dtype):
    """Rays aimed at points within 1.3 r of their sphere's centre (most hit).

    Origins are log-uniform like the centres; a quarter start near their sphere instead (at
    1e-3..1e3 radii from the centre: inside, on the way out, just outside). Direction lengths are
    log-uniform over 1e-3..1e3 (t is in units of d). Returns (o, d, C, R) in ``dtype``.
    """
    centers, radii = random_spheres(rng, n_spheres, per)
    n = len(radii)
    o = signed_coords(rng, (n, 3))
    near = rng.random(n) < 0.25
    k = int(near.sum())
    o[near] = centers[near] + (radii[near] * log_uniform(rng, 1e-3, 1e3, k))[:, None] * (
        unit_vectors(rng, k)
    )
    target = centers + (radii * rng.uniform(0, 1.3, n))[:, None] * unit_vectors(rng, n)
    d = (target - o) * log_uniform(rng, 1e-3, 1e3, n)[:, None]
    return tuple(x.astype(dtype) for x in (o, d, centers, radii))


def grazing_rays(rng, n_spheres, per, dtype):
    """Rays aimed at the sphere's silhouette: l = r·(1 + δ), |δ| log-uniform 1e-17..1e-3."""
    centers, radii = random_spheres(rng, n_spheres, per)
    n = len(radii)
    o = signed_coords(rng, (n, 3))
    axis = centers - o
    w = unit_vectors(rng, n)
    w -= (np.einsum("ij,ij->i", w, axis) / np.einsum("ij,ij->i", axis, axis))[:, None] * axis
    w /= np.linalg.norm(w, axis=1)[:, None]
    delta = log_uniform(rng, 1e-17, 1e-3, n) * rng.choice([-1.0, 1.0], n)
    d = centers + (radii * (1 + delta))[:, None] * w - o
    return tuple(x.astype(dtype) for x in (o, d, centers, radii))


def trace_per_sphere(o, d, centers, radii, per, **kw):
    """t of each ray against its own sphere: one public call per sphere (``per`` rays each);
    checks on the way that index is 0 / -1 and that occluded_spheres agrees with it."""
    t = np.empty(len(radii), dtype=o.dtype)
    for s in range(0, len(radii), per):
        rows = slice(s, s + per)
        t[rows], index = intersect_spheres(
            o[rows], d[rows], centers[s : s + 1], radii[s : s + 1], **kw
        )
        assert index.dtype == np.int64
        assert np.array_equal(index, np.where(np.isfinite(t[rows]), 0, -1))
        blocked = occluded_spheres(o[rows], d[rows], centers[s : s + 1], radii[s : s + 1], **kw)
        assert np.array_equal(blocked, index >= 0)
    return t


POPULATIONS = {}


def population(kind: str, dtype):
    """(o, d, C, R, t, ref) for a seeded population, computed once per test session."""
    key = (kind, np.dtype(dtype).name)
    if key not in POPULATIONS:
        seed = {"aimed": 1, "grazing": 2, "large": 3}[kind] * 10 + (dtype == np.float32)
        rng = np.random.default_rng(seed)
        if kind == "large":  # float32 only: referenced by float64_pairs (validated below)
            o, d, c, r = aimed_rays(rng, 400, 500, dtype)
            t = trace_per_sphere(o, d, c, r, 500)
            ref = float64_pairs(o, d, c, r)
        else:
            make = aimed_rays if kind == "aimed" else grazing_rays
            o, d, c, r = make(rng, 200 if kind == "aimed" else 100, RAYS_PER_SPHERE, dtype)
            t = trace_per_sphere(o, d, c, r, RAYS_PER_SPHERE)
            ref = exact_pairs(o, d, c, r)
        POPULATIONS[key] = (o, d, c, r, t, ref)
    return POPULATIONS[key]


CASES = [("aimed", np.float64), ("aimed", np.float32), ("grazing", np.float64)]
CASES += [("grazing", np.float32), ("large", np.float32)]
CASE_IDS = [f"{k}-{np.dtype(dt).name}" for k, dt in CASES]


@pytest.mark.parametrize(("kind", "dtype"), CASES, ids=CASE_IDS)
def test_hit_or_miss_agrees_except_within_ulps_of_tangency(kind, dtype):
    o, d, c, r, t, ref = population(kind, dtype)
    assert t.dtype == dtype
    amb = ambiguous(ref, r.astype(np.float64), dtype)
    wrong = (np.isfinite(t) != np.isfinite(ref["t"])) & ~amb
    assert not wrong.any(), (
        f"{wrong.sum()} rays disagree on hit/miss, e.g. o={o[wrong][0]!r} d={d[wrong][0]!r} "
        f"c={c[wrong][0]!r} r={r[wrong][0]!r}: t={t[wrong][0]}, exact {ref['t'][wrong][0]}"
    )
    # The population must really test something: many hits, and few rays excused. float32 excuses
    # a third of its log-uniform rays: with |o - c| up to 1e7 and r down to 1e-4, U > r.
    hits = np.isfinite(ref["t"]).mean()
    assert hits > (0.45 if kind == "grazing" else 0.7)
    if dtype == np.float64:
        assert amb.mean() < (0.5 if kind == "grazing" else 0.01)
    else:
        assert amb.mean() < (0.95 if kind == "grazing" else 0.45)


@pytest.mark.parametrize(("kind", "dtype"), CASES, ids=CASE_IDS)
def test_t_within_stated_ulps_of_max_distance_and_radius(kind, dtype):
    o, d, c, r, t, ref = population(kind, dtype)
    r64 = r.astype(np.float64)
    both = np.isfinite(t) & np.isfinite(ref["t"]) & ~ambiguous(ref, r64, dtype)
    err = error_in_ulp(t, ref, dtype)[both]
    bound = COND_ULP * conditioning(ref, r64, dtype)[both]
    worst = int(np.argmax(err / bound))
    assert (err <= bound).all(), (
        f"t off by {err[worst]:.3g} U (bound {bound[worst]:.3g} U) for o={o[both][worst]!r} "
        f"d={d[both][worst]!r} c={c[both][worst]!r} r={r[both][worst]!r}"
    )
    plain = ref["half_chord"][both] >= 0.5 * r64[both]
    assert plain.sum() > (0 if kind == "grazing" else 0.5 * len(t))
    if plain.any():
        assert err[plain].max() <= T_ULP, f"non-grazing ray off by {err[plain].max():.3g} U"


@pytest.mark.parametrize("sign", [1, -1], ids=["huge", "tiny"])
@pytest.mark.parametrize(("kind", "dtype"), CASES, ids=CASE_IDS)
def test_same_bounds_for_scenes_scaled_to_the_ends_of_the_float_range(kind, dtype, sign):
    """The populations scaled by 2^±600 (float64) / 2^±70 (float32): squares of the data now
    overflow or underflow, so the solver must scale its norms; the exact answers scale exactly
    (t by 2^k, U by 2^k), so the same hit/miss rule and the same bounds must hold."""
    o, d, c, r, _, ref = population(kind, dtype)
    s = dtype(2.0 ** (sign * (600 if dtype == np.float64 else 70)))
    per = 500 if kind == "large" else RAYS_PER_SPHERE
    t = trace_per_sphere(o * s, d, c * s, r * s, per).astype(np.float64) / float(s)
    r64 = r.astype(np.float64)
    amb = ambiguous(ref, r64, dtype)
    assert not ((np.isfinite(t) != np.isfinite(ref["t"])) & ~amb).any()
    both = np.isfinite(t) & np.isfinite(ref["t"]) & ~amb
    err = error_in_ulp(t, ref, dtype)[both]
    assert (err <= COND_ULP * conditioning(ref, r64, dtype)[both]).all()
    plain = ref["half_chord"][both] >= 0.5 * r64[both]
    assert err[plain].max() <= T_ULP


@pytest.mark.parametrize("dtype", DTYPES)
def test_far_root_when_t_min_passes_the_near_one(dtype):
    """t_min between the two roots selects the far root, as accurately as the near one; t_max
    between them keeps the near root; a sliver of interval between the roots hits nothing."""
    o, d, c, r, t, ref = population("aimed", dtype)
    r64 = r.astype(np.float64)
    u = eps_of(dtype) * ref["scale"]
    chord = (ref["t1"] - ref["t0"]) * ref["dlen"]  # NaN on a miss
    sel = (ref["t0"] > 0) & (ref["half_chord"] >= 0.5 * r64) & ~ambiguous(ref, r64, dtype)
    sel &= chord > 1e3 * u  # the two roots are far apart compared with the error
    assert sel.sum() > 1000
    quarter = 0.25 * (ref["t1"] - ref["t0"])
    mid = (ref["t0"] + 2 * quarter).astype(dtype)
    lo, hi = (ref["t0"] + quarter).astype(dtype), (ref["t1"] - quarter).astype(dtype)
    o, d, c, r, mid, lo, hi = o[sel], d[sel], c[sel], r[sel], mid[sel], lo[sel], hi[sel]
    sub = {k: v[sel] for k, v in ref.items()}
    # rays of one sphere stay consecutive after the selection: one call per run of rays
    starts = np.flatnonzero(np.r_[True, (c[1:] != c[:-1]).any(axis=1) | (r[1:] != r[:-1])])
    ends = np.r_[starts[1:], len(r)]
    far = np.empty(len(r), dtype)
    near = np.empty(len(r), dtype)
    none = np.empty(len(r), dtype)
    for s, e in zip(starts, ends, strict=True):
        args = (o[s:e], d[s:e], c[s : s + 1], r[s : s + 1])
        far[s:e] = intersect_spheres(*args, t_min=mid[s:e])[0]
        near[s:e] = intersect_spheres(*args, t_max=mid[s:e])[0]
        none[s:e] = intersect_spheres(*args, t_min=lo[s:e], t_max=hi[s:e])[0]
    assert np.isinf(none).all()
    u = eps_of(dtype) * sub["scale"]
    err_far = np.abs(far.astype(np.float64) - sub["t1"]) * sub["dlen"] / u
    err_near = np.abs(near.astype(np.float64) - sub["t0"]) * sub["dlen"] / u
    assert err_far.max() <= T_ULP and err_near.max() <= T_ULP


def test_float64_reference_matches_mpmath_on_float32_inputs():
    """The vectorised float64 reference used for the 200k float32 rays is itself exact enough."""
    o, d, c, r, _, ref = population("aimed", np.float32)
    f64 = float64_pairs(o, d, c, r)
    r64 = r.astype(np.float64)
    amb = ambiguous(ref, r64, np.float64)
    assert np.array_equal(np.isfinite(f64["t"])[~amb], np.isfinite(ref["t"])[~amb])
    both = np.isfinite(f64["t"]) & np.isfinite(ref["t"]) & ~amb
    err = error_in_ulp(f64["t"], ref, np.float64)[both]
    assert (err <= COND_ULP * conditioning(ref, r64, np.float64)[both]).all()
    # in float32 units that is < 1e-3 U: negligible next to the asserted 3..5 U
    cond32 = conditioning(ref, r64, np.float32)[both]
    assert (err * eps_of(np.float64) / eps_of(np.float32) / cond32).max() < 1e-3


def exact_t(o, d, c, r):
    """mpmath nearest positive root of one ray (3-sequences, floats), as float."""
    ref = exact_pairs(np.array([o]), np.array([d]), np.array([c]), np.array([r]))
    return float(ref["t"][0])


def one(o, d, c, r, dtype=np.float64, **kw):
    t, index = intersect_spheres(
        np.array([o], dtype), np.array([d], dtype), np.array([c], dtype), np.array([r], dtype), **kw
    )
    return t[0], int(index[0])


# ---- the far, small sphere: r = 0.1 at 1e7 along +x, the ray 0.095 from the centre ----------


def test_far_small_sphere_is_hit_in_float64():
    t, index = one([0, 0, 0], [1, 0, 0], [1e7, 0.095, 0], 0.1)
    expected = 1e7 - np.sqrt(0.1**2 - 0.095**2)  # 1e7 - 0.0312...
    assert index == 0
    assert abs(t - exact_t([0, 0, 0], [1, 0, 0], [1e7, 0.095, 0], 0.1)) <= 2 * eps_of(float) * 1e7
    assert t == pytest.approx(expected, rel=0, abs=1e-8)
    assert one([0, 0, 0], [1, 0, 0], [1e7, 0.105, 0], 0.1) == (np.inf, -1)


def test_far_small_sphere_is_hit_in_float32_recentred():
    """Recentred on the sphere (centre 0, eye at -1e7): every input is exact in float32."""
    t, index = one([-1e7, 0.095, 0], [1, 0, 0], [0, 0, 0], 0.1, np.float32)
    assert index == 0 and t.dtype == np.float32
    exact = exact_t([-1e7, np.float32(0.095), 0], [1, 0, 0], [0, 0, 0], np.float32(0.1))
    assert abs(float(t) - exact) <= 2 * eps_of(np.float32) * 1e7  # 2 float32 ulp of 1e7
    assert one([-1e7, 0.105, 0], [1, 0, 0], [0, 0, 0], 0.1, np.float32)[1] == -1
    # and with the eye at the origin, the sphere at +1e7 (also exact in float32)
    t, index = one([0, 0, 0], [1, 0, 0], [1e7, 0.095, 0], 0.1, np.float32)
    assert index == 0 and abs(float(t) - exact) <= 2 * eps_of(np.float32) * 1e7


def test_naive_quadratic_fails_on_the_far_small_sphere():
    """The trap is real: b² - 4ac answers the far-small-sphere rays wrongly; ours does not.

    Rays from the origin along +x past a 0.1 sphere at x = 1e7, at offsets 0..0.2 from its centre:
    the naive form, fed the same float64 inputs, misjudges hit/miss on many and is off by ~1e7 ulp
    in t where it does hit, so a regression to it fails this test.
    """
    offsets = np.linspace(0.0, 0.2, 401)[1:]
    n = len(offsets)
    o = np.stack([np.zeros(n), -offsets, np.zeros(n)], axis=1)  # eye i passes offsets[i] away
    d = np.tile([1.0, 0.0, 0.0], (n, 1))
    c = np.tile([1e7, 0.0, 0.0], (n, 1))
    r = np.full(n, 0.1)
    ref = exact_pairs(o, d, c, r)
    hit = np.isfinite(ref["t"])
    assert 0.4 < hit.mean() < 0.6
    naive = naive_root(o, d, c, r)
    ours, index = intersect_spheres(o, d, c[:1], r[:1])
    assert np.array_equal(np.isfinite(ours), hit) and np.array_equal(index >= 0, hit)
    assert (np.abs(ours[hit] - ref["t"][hit]) <= 2 * eps_of(float) * 1e7).all()
    naive_wrong = np.isfinite(naive) != hit
    assert naive_wrong.mean() > 0.2, "the naive formula should misjudge hit/miss here"
    with np.errstate(invalid="ignore"):
        naive_err = np.abs(naive - ref["t"])[hit & np.isfinite(naive)]
    assert np.median(naive_err) > 1e5 * eps_of(float) * 1e7  # > 1e5 ulp of 1e7
    # a ray passing 0.095 from the centre (inside the sphere's 0.1): naive is wrong there too
    k = int(np.argmin(np.abs(offsets - 0.095)))
    assert not (abs(naive[k] - ref["t"][k]) <= 1e3 * eps_of(float) * 1e7)


# ---- a big sphere seen from just above its surface ------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
def test_big_sphere_from_just_above_its_surface(dtype):
    """r = 1e3, eye 0.01 above the surface: the near t is right, straight down to a few ulp of
    t itself (no |f|² - r² cancellation), obliquely within T_ULP of max(|f|, r) = 1e3."""
    eps = eps_of(dtype)
    for center in ([0.0, 0.0, 0.0], [125.5, -7.25, 3.0]):
        c = np.array(center, dtype)
        o = (c + np.array([0, 0, 1000.01], dtype)).astype(dtype)
        t, index = one(o, [0, 0, -1], c, 1e3, dtype)
        exact = exact_t(o, [0, 0, -1], c, np.float64(dtype(1e3)))
        assert index == 0
        assert 0.0099 < exact < 0.0101
        assert abs(float(t) - exact) <= 4 * eps * exact
        assert abs(float(t) - exact) <= T_ULP * eps * 1e3
    rng = np.random.default_rng(5)
    o = np.array([0, 0, 1000.01], dtype)
    for _ in range(200):  # oblique rays into the sphere, and rays out to space (miss)
        d = rng.normal(size=3)
        d[2] = -abs(d[2]) - 0.5
        d = d.astype(dtype)
        t, index = one(o, d, [0, 0, 0], 1e3, dtype)
        exact = exact_t(o, d, [0, 0, 0], np.float64(dtype(1e3)))
        assert index == 0
        assert abs(float(t) - exact) * np.linalg.norm(d.astype(float)) <= T_ULP * eps * 1e3
        assert one(o, -d, [0, 0, 0], 1e3, dtype) == (np.inf, -1)


# ---- rays along an axis through a pole ------------------------------------------------------


def assert_matches_exact(o, d, c, r, dtype):
    """One ray against one sphere agrees with the exact answer under the module's rules."""
    o, d, c = (np.asarray(x, dtype) for x in (o, d, c))
    r = dtype(r)
    t, index = one(o, d, c, r, dtype)
    ref = exact_pairs(o[None], d[None], c[None], np.array([r]))
    exact = float(ref["t"][0])
    if ambiguous(ref, np.array([float(r)]), dtype)[0]:
        # hit/miss may go either way; a hit must still be one of the two roots
        roots = (ref["t0"][0], ref["t1"][0])
        u = eps_of(dtype) * ref["scale"][0] / ref["dlen"][0]
        assert index == -1 or min(abs(float(t) - x) for x in roots) <= COND_ULP * u * 1e3
        return
    assert (index == 0) == np.isfinite(exact), f"o={o} d={d} c={c} r={r}: t={t}, exact {exact}"
    if index == 0:
        err = error_in_ulp(np.array([t]), ref, dtype)[0]
        bound = COND_ULP * conditioning(ref, np.array([float(r)]), dtype)[0]
        assert err <= min(bound, T_ULP), f"o={o} d={d} c={c} r={r}: {err:.3g} U"
    else:
        assert t == np.inf


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("radius", [1.0, 0.3, 1e3, 1e-4, 2.0**-10])
def test_rays_along_an_axis_through_the_poles(dtype, radius):
    """Along ±x, ±y, ±z through the centre: from 5 r before the pole, from the (rounded) pole
    itself inwards and outwards, from beyond the far pole; centres at 0 and far away."""
    r = dtype(radius)
    for center in ([0.0, 0.0, 0.0], [1.5, -2.25, 1e3], [-1e5, 3.0, 0.125]):
        c = np.array(center, dtype)
        for axis in range(3):
            for sign in (1.0, -1.0):
                e = np.zeros(3, dtype)
                e[axis] = sign
                assert_matches_exact(c - 5 * r * e, 2.5 * e, c, r, dtype)
                assert_matches_exact(c - r * e, e, c, r, dtype)
                assert_matches_exact(c - r * e, -e, c, r, dtype)
                assert_matches_exact(c + 2 * r * e, e, c, r, dtype)
                assert_matches_exact(c + 2 * r * e, -e / 3, c, r, dtype)
        # the exactly representable cases: centre 0, pole at (0, 0, -r)
        if center == [0.0, 0.0, 0.0]:
            e = np.array([0, 0, 1], dtype)
            t, index = one(-r * e, e, c, r, dtype)
            assert index == 0 and abs(float(t) - 2 * float(r)) <= 2 * eps_of(dtype) * float(r)
            assert one(-r * e, -e, c, r, dtype) == (np.inf, -1)  # roots 0 and -2r: t > 0 fails
            assert one(-5 * r * e, e, c, r, dtype)[1] == 0


@pytest.mark.parametrize("dtype", DTYPES)
def test_axis_ray_exactly_tangent_at_the_equator_hits(dtype):
    """Power-of-two data make l = r exactly: Δ = 0, one hit at t = 5 r (to 2 ulp of |f|, which
    is irrational); moved sideways well past the tangency margin, the ray misses."""
    for r in (1.0, 2.0**-12, 2.0**12):
        c = np.array([0.5, -3.0, 8.0], dtype)
        for axis, side in ((2, 0), (0, 1), (1, 2)):
            e = np.zeros(3)
            e[axis] = 1
            off = np.zeros(3)
            off[side] = r
            o = (c + off - 5 * r * e).astype(dtype)
            t, index = one(o, e, c, r, dtype)
            assert index == 0 and abs(float(t) - 5 * r) <= 2 * eps_of(dtype) * 5.1 * r
            o_out = o.copy()
            step = max(64 * eps_of(dtype) * 5.1 * r, 8 * abs(float(np.spacing(o[side]))))
            o_out[side] = o[side] + dtype(step) * (1 if c[side] <= o[side] else -1)
            assert one(o_out, e, c, r, dtype) == (np.inf, -1)
            assert_matches_exact(o_out, e, c, r, dtype)


# ---- rays from the exact centre -------------------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
def test_rays_from_the_exact_centre_hit_at_r_over_length(dtype):
    """From the centre, every direction hits at t = r/|d| (the far root; the near one is -r/|d|)."""
    rng = np.random.default_rng(11)
    n = 400
    eps = eps_of(dtype)
    for center, radius in [([0, 0, 0], 1.0), ([1e6, -2e6, 3.5], 2.5e3), ([-1e-3, 7.0, 1e3], 1e-4)]:
        d = unit_vectors(rng, n) * log_uniform(rng, 1e-3, 1e3, n)[:, None]
        d[:6] = [[1, 0, 0], [0, -1, 0], [0, 0, 1], [-3, 0, 0], [0, 0, -1e-3], [1, 1, 1]]
        d = d.astype(dtype)
        c = np.array([center], dtype)
        r = np.array([radius], dtype)
        t, index = intersect_spheres(np.repeat(c, n, axis=0), d, c, r)
        assert (index == 0).all() and t.dtype == dtype
        dlen = np.array([float(mpmath.norm([mpmath.mpf(float(x)) for x in row])) for row in d])
        expected = float(r[0]) / dlen
        # both are distances along the ray: in units of U = eps·r
        err = np.abs(t.astype(np.float64) - expected) * dlen / (eps * float(r[0]))
        assert err.max() <= 2.0, f"from the centre t is off by {err.max():.3g} ulp of r"
