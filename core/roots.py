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


def nearest_root(f, d, radius, length, t_min, t_max):
    """Nearest ray-sphere root inside (t_min, t_max), or inf.

    f: (..., 3) origin minus centre; d: (..., 3) unit directions; radius (...); length (...): the
    length of the caller's direction, so that t = distance / length is in the caller's units, and
    t_min, t_max are in those units too. All broadcastable to (...). Returns t (...) in the dtype
    of the inputs.
    """
    # Component-wise products (no einsum): every strategy gets bit-identical results whatever
    # the array layout, so the acceleration structures return exactly what brute force returns.
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    b = fx * dx + fy * dy + fz * dz
    px, py, pz = fx - b * dx, fy - b * dy, fz - b * dz
    l = np.sqrt(px * px + py * py + pz * pz)
    disc = (radius - l) * (radius + l)
    hit = disc >= 0
    root = np.sqrt(np.where(hit, disc, 0))
    q = -(b + np.copysign(root, b))
    fl = np.sqrt(fx * fx + fy * fy + fz * fz)
    c = (fl - radius) * (fl + radius)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = c / q
    # q = 0 only when b = 0 and Δ = 0: the origin is itself the tangent point.
    t0 = np.where(q == 0, 0, t0)
    return choose_root(hit, t0 / length, q / length, t_min, t_max)


def choose_root(hit, t0, t1, t_min, t_max):
    """The smaller of the two roots inside (t_min, t_max), else the larger, else inf."""
    near = np.minimum(t0, t1)
    far = np.maximum(t0, t1)
    inf = np.array(np.inf, dtype=near.dtype)
    t = np.where((far > t_min) & (far < t_max), far, inf)
    t = np.where((near > t_min) & (near < t_max), near, t)
    return np.where(hit, t, inf)
