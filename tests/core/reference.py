"""Independent references for the ray-sphere tests (never imports core).

* ``exact_pairs``: mpmath at 60 significant digits, one (ray, sphere) pair at a time, from the exact
  binary values of the float inputs. Slow (~0.1 ms a pair): a few thousand pairs per test.
* ``float64_pairs``: the same quantities, vectorised in float64 from float32 inputs; its error is
  ~1e-16 relative to |o - c|, far below float32's 6e-8, so it is an accurate reference for
  float32 results (the tests check it against ``exact_pairs`` as well).
* ``scalar_roots`` / ``scalar_root`` / ``scalar_nearest``: a tiny scalar solver in Python floats
  (math module), one ray against a list of spheres, for the vectorised-equals-scalar property.
* ``naive_root``: the textbook b² - 4ac root, only to show that it fails where the core must not.

Geometry of a pair (o, d, c, r), f = o - c: ``l`` is the distance from c to the ray's line,
``gap = l - r`` (negative: the line passes through the sphere), ``half_chord = sqrt(r² - l²)``
(0 on a miss), ``scale = max(|f|, r)``. Distances are in length units; ``t`` is in units of d.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np

DPS = 60  # 200 bits: f = o - c of float64 inputs spanning 1e-3..1e7 needs < 90 bits, f·f < 180


def exact_pairs(o, d, c, r):
    """Exact nearest root t > 0 of each pair, rounded to float64.

    o, d, c: (K, 3), r: (K,) (any float dtype; converted exactly). Returns a dict of (K,) float64
    arrays: ``t`` (inf on a miss or when both roots are <= 0), ``t0`` <= ``t1`` (both roots,
    NaN on a miss), ``gap``, ``half_chord``, ``fnorm`` (|f|), ``scale`` (max(|f|, r)), ``dlen``
    (|d|).
    """
    o = np.asarray(o, dtype=np.float64)  # float32 -> float64 is exact
    d = np.asarray(d, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    keys = ("t", "t0", "t1", "gap", "half_chord", "fnorm", "scale", "dlen")
    out = {k: np.empty(len(r)) for k in keys}
    mpf = mpmath.mpf
    with mpmath.workdps(DPS):
        for k in range(len(r)):
            f = [mpf(o[k, i]) - mpf(c[k, i]) for i in range(3)]
            dd = [mpf(d[k, i]) for i in range(3)]
            rr = mpf(r[k])
            a = dd[0] ** 2 + dd[1] ** 2 + dd[2] ** 2
            b = f[0] * dd[0] + f[1] * dd[1] + f[2] * dd[2]
            ff = f[0] ** 2 + f[1] ** 2 + f[2] ** 2
            l2 = ff - b * b / a  # squared distance of the centre from the line
            l = mpmath.sqrt(max(l2, 0))
            disc = rr * rr - l2  # (r² - l²): half chord squared, in length units
            t = mpmath.inf
            roots = (mpmath.nan, mpmath.nan)
            h = mpf(0)
            if disc >= 0:
                h = mpmath.sqrt(disc)
                alen = mpmath.sqrt(a)
                s = -b / alen  # signed distance along the ray to the foot of the centre
                roots = ((s - h) / alen, (s + h) / alen)
                t = next((root for root in roots if root > 0), mpmath.inf)
            fnorm = mpmath.sqrt(ff)
            out["t"][k] = float(t)
            out["t0"][k], out["t1"][k] = float(roots[0]), float(roots[1])
            out["gap"][k] = float(l - rr)
            out["half_chord"][k] = float(h)
            out["fnorm"][k] = float(fnorm)
            out["scale"][k] = float(max(fnorm, rr))
            out["dlen"][k] = float(mpmath.sqrt(a))
    return out


def float64_pairs(o, d, c, r):
    """``exact_pairs``' quantities, vectorised in float64 (Hearn-Baker form, stable roots).

    Accurate to a few float64 ulp of max(|f|, r) away from tangency: a reference for float32.
    """
    o, d, c, r = (np.asarray(x, dtype=np.float64) for x in (o, d, c, r))
    f = o - c
    dlen = np.linalg.norm(d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d / dlen[:, None]
    b = np.einsum("ij,ij->i", f, u)
    p = f - b[:, None] * u
    l = np.linalg.norm(p, axis=1)
    fnorm = np.linalg.norm(f, axis=1)
    disc = (r - l) * (r + l)
    h = np.sqrt(np.maximum(disc, 0))
    q = -(b + np.copysign(h, b))  # roots -b ± h without cancellation: q and C / q
    cc = (fnorm - r) * (fnorm + r)
    with np.errstate(divide="ignore", invalid="ignore"):
        other = np.where(q == 0, 0.0, cc / q)
    near = np.minimum(q, other)
    far = np.maximum(q, other)
    t = np.where(near > 0, near, np.where(far > 0, far, np.inf)) / dlen
    t = np.where(disc >= 0, t, np.inf)
    return {
        "t": t,
        "gap": l - r,
        "half_chord": h,
        "fnorm": fnorm,
        "scale": np.maximum(fnorm, r),
        "dlen": dlen,
    }


def scalar_roots(o, d, c, r):
    """Both roots (t0 <= t1) of one ray and one sphere in Python floats, or None (no real root).

    o, d, c: 3-sequences of floats, r a float; t in units of d. Same formulation as the core
    (perpendicular-distance discriminant, q = -(b + copysign(sqrt(Δ), b)), roots C/q and q),
    written independently with the math module.
    """
    dlen = math.sqrt(sum(x * x for x in d))
    if not (dlen > 0 and math.isfinite(dlen)):
        return None
    u = [x / dlen for x in d]
    f = [o[i] - c[i] for i in range(3)]
    b = sum(f[i] * u[i] for i in range(3))
    p = [f[i] - b * u[i] for i in range(3)]
    l = math.sqrt(sum(x * x for x in p))
    disc = (r - l) * (r + l)
    if not disc >= 0:
        return None
    q = -(b + math.copysign(math.sqrt(disc), b))
    fl = math.sqrt(sum(x * x for x in f))
    cc = (fl - r) * (fl + r)
    t0 = cc / q if q != 0 else 0.0
    lo, hi = sorted((t0 / dlen, q / dlen))
    return lo, hi


def scalar_root(o, d, c, r, t_min=0.0, t_max=math.inf):
    """Nearest root of one ray and one sphere inside (t_min, t_max), Python floats; inf if none."""
    roots = scalar_roots(o, d, c, r)
    return next((x for x in roots or () if t_min < x < t_max), math.inf)


def scalar_nearest(o, d, centers, radii, t_min=0.0, t_max=math.inf):
    """(t, index) of one ray's nearest sphere (smaller index on ties); (inf, -1) on a miss."""
    best = (math.inf, -1)
    for j, (c, r) in enumerate(zip(centers, radii, strict=True)):
        t = scalar_root(o, d, c, r, t_min, t_max)
        if t < best[0]:
            best = (t, j)
    return best


def naive_root(o, d, c, r):
    """The textbook root (-b - sqrt(b² - a·C)) / a with C = |f|² - r², vectorised.

    Only here to show that the formulation matters: it loses every digit for small, far spheres.
    Returns the nearest positive root in units of d, inf if none.
    """
    f = o - c
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", f, d)
    cc = np.einsum("ij,ij->i", f, f) - r * r
    disc = b * b - a * cc
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
    near = (-b - root) / a
    far = (-b + root) / a
    t = np.where(near > 0, near, np.where(far > 0, far, np.inf))
    return np.where(disc >= 0, t, np.inf)


# --- error bounds in units of U = eps(dtype) · scale (see test_intersect_accuracy) -----------

TANGENCY_ULP = 4.0
T_ULP = 5.0
COND_ULP = 3.0


def eps_of(dtype) -> float:
    return float(np.finfo(dtype).eps)


def ambiguous(ref, radii, dtype):
    """Rays whose hit/miss (or near/far root) may flip under rounding to U (see module doc)."""
    u = eps_of(dtype) * ref["scale"]
    return (np.abs(ref["gap"]) <= TANGENCY_ULP * u) | (
        np.abs(ref["fnorm"] - radii) <= TANGENCY_ULP * u
    )


def error_in_ulp(t, ref, dtype):
    """|t - t*|·|d| / U for every ray (NaN where either side misses)."""
    with np.errstate(invalid="ignore"):
        err = np.abs(t.astype(np.float64) - ref["t"]) * ref["dlen"]
    return err / (eps_of(dtype) * ref["scale"])


def conditioning(ref, radii, dtype):
    """1 + min(r/h, sqrt(r/U)): how much a sideways error of U moves the hit point."""
    u = eps_of(dtype) * ref["scale"]
    with np.errstate(divide="ignore"):
        return 1 + np.minimum(radii / ref["half_chord"], np.sqrt(radii / u))
