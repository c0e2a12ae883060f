"""The ray-sphere quadratic, solved without cancellation (Ray Tracing Gems ch. 7, pbrt-v4).

For a ray o + t·d with unit d and a sphere (c, r), put f = o - c. The quadratic in t is
    t² + 2 b t + C = 0,   b = f·d,   C = |f|² - r².
* The discriminant from the perpendicular distance (Hearn-Baker): the ray's closest point to the
  centre is f - b d, at distance l; Δ = r² - l² = (r - l)(r + l). This keeps its digits when the
  sphere is small and far away, where b² - C subtracts two huge, nearly equal numbers.
* C = (|f| - r)(|f| + r) keeps its digits when the origin is close to the surface.
* Roots without cancellation: q = -(b + copysign(√Δ, b)); t0 = C / q, t1 = q. (copysign, not sign:
  sign(0) = 0 would make q = 0 and the roots NaN for a ray through the centre.)
* The hit is the nearest root inside the open interval (t_min, t_max): roots behind the origin are
  discarded, an origin inside the sphere hits the far side, a tangent ray (Δ = 0) hits once.
"""

from __future__ import annotations

import numpy as np


def nearest_root(f, d, radius, length, t_min, t_max, scaled=False):
    """Nearest ray-sphere root inside (t_min, t_max), or inf.

    f: (..., 3) origin minus centre; d: (..., 3) unit directions; radius (...); length (...): the
    length of the caller's direction, so that t = distance / length is in the caller's units, and
    t_min, t_max are in those units too. All broadcastable to (...). Returns t (...) in the dtype
    of the inputs. scaled: use scaled norms and split products (√Δ = √(r-l)·√(r+l), t0 =
    (|f|-r)·((|f|+r)/q)) so nothing overflows or underflows anywhere in the float range; the
    caller asks for it when the data leave ``safe_range`` (it costs about a third more).
    """
    return nearest_root_xyz(
        (f[..., 0], f[..., 1], f[..., 2]),
        (d[..., 0], d[..., 1], d[..., 2]),
        radius,
        length,
        t_min,
        t_max,
        scaled,
    )


def nearest_root_xyz(f, d, radius, length, t_min, t_max, scaled=False, c_term=None):
    """``nearest_root`` with f and d given as three component arrays each (structure of arrays).

    c_term: optionally C = (|f| - r)·(|f| + r) per pair, computed beforehand exactly as here
    (rays sharing one origin share it per sphere); the unscaled result is bit for bit the same.
    """
    # Component-wise products (no einsum): every strategy gets bit-identical results whatever
    # the array layout, so the acceleration structures return exactly what brute force returns.
    fx, fy, fz = f
    dx, dy, dz = d
    b = fx * dx + fy * dy + fz * dz
    px, py, pz = fx - b * dx, fy - b * dy, fz - b * dz
    if scaled:
        l = norm3(px, py, pz)
        hit = l <= radius
        with np.errstate(invalid="ignore"):
            root = np.where(hit, np.sqrt(radius - l) * np.sqrt(radius + l), 0)
    else:
        l = np.sqrt(px * px + py * py + pz * pz)
        disc = (radius - l) * (radius + l)
        hit = disc >= 0
        root = np.sqrt(np.where(hit, disc, 0))
    q = -(b + np.copysign(root, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        if scaled:
            fl = norm3(fx, fy, fz)
            t0 = (fl - radius) * ((fl + radius) / q)
        else:
            if c_term is None:
                c_term = sphere_c_term(fx, fy, fz, radius)
            t0 = c_term / q
    # q = 0 only when b = 0 and Δ = 0: the origin is itself the tangent point.
    t0 = np.where(q == 0, 0, t0)
    return choose_root(hit, t0 / length, q / length, t_min, t_max)


def near_root_outside(f, d, radius, c_term, length, t_max):
    """``nearest_root_xyz`` where the origin is outside the sphere (C > 0) and t_min lies below
    the sphere's near distance (a caller's check of |f| - r against its rays' t_min), t_min >= 0:
    then the hit is the near root C/q with q = √Δ - b > 0, or nothing. Bit for bit what
    nearest_root returns in that case (q = -(b + copysign(√Δ, b)) = √Δ - b exactly for b < 0;
    min(C/q, q)/length = min(t0/length, t1/length)), with a quarter fewer operations."""
    fx, fy, fz = f
    dx, dy, dz = d
    b = fx * dx + fy * dy + fz * dz
    px, py, pz = fx - b * dx, fy - b * dy, fz - b * dz
    l = np.sqrt(px * px + py * py + pz * pz)
    disc = (radius - l) * (radius + l)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.sqrt(disc) - b  # NaN where Δ < 0: then t is NaN, and fails t < t_max
        t = np.minimum(c_term / q, q) / length
    return np.where((b < 0) & (t < t_max), t, np.array(np.inf, dtype=t.dtype))


def sphere_c_term(fx, fy, fz, radius):
    """C = (|f| - r)·(|f| + r), the constant term of the unscaled quadratic (see the module)."""
    fl = np.sqrt(fx * fx + fy * fy + fz * fz)
    return (fl - radius) * (fl + radius)


def safe_range(dtype) -> tuple[float, float]:
    """(smallest radius, largest |coordinate|) for which the unscaled formulas are exact enough:
    no square of a coordinate overflows, no square of a radius-sized length underflows."""
    if np.dtype(dtype) == np.float32:
        return 2.0**-55, 2.0**60
    return 2.0**-480, 2.0**500


def norm3(x, y, z):
    """Euclidean length of (x, y, z), scaled so that squares neither overflow nor underflow."""
    m = np.maximum(np.maximum(np.abs(x), np.abs(y)), np.abs(z))
    # 1/m, capped for subnormal (or zero) m where it would overflow: a power of two that still
    # lifts the components into the normal range.
    cap = np.asarray(2.0**100 if m.dtype == np.float32 else 2.0**900, dtype=m.dtype)
    with np.errstate(divide="ignore", over="ignore"):
        inv = np.minimum(1 / m, cap)
    x, y, z = x * inv, y * inv, z * inv
    return np.sqrt(x * x + y * y + z * z) / inv


def choose_root(hit, t0, t1, t_min, t_max):
    """The smaller of the two roots inside (t_min, t_max), else the larger, else inf."""
    near = np.minimum(t0, t1)
    far = np.maximum(t0, t1)
    inf = np.array(np.inf, dtype=near.dtype)
    t = np.where((far > t_min) & (far < t_max), far, inf)
    t = np.where((near > t_min) & (near < t_max), near, t)
    return np.where(hit, t, inf)
