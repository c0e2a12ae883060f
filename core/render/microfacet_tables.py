"""Albedo tables of GGX for the energy compensation of multiscatter GGX and Principled layering.

Cycles 4.x does not trace multiple scattering between microfacets: it scales the single-scatter
GGX lobe by 1/E(μo) (Kulla and Conty 2017, with the Fresnel of the missing bounces folded in
through E_avg) and weighs the diffuse base under the specular layer by one minus the layer's
albedo. It reads three precomputed tables, with the same grids and (bi/tri)linear lookups here:

    E(r, μ)      32 × 32   ∫ f_ss cos θi dωi with F = 1: the directional albedo of GGX at
                           roughness r (= √α, Blender's roughness) seen at cos θo = μ;
    E_avg(r)     32        ∫₀¹ 2μ E(r, μ) dμ;
    s(r, μ, z)   16³       the visible-normal average of the IOR-Schlick blend s(h·ωo, η)
                           (core.render.microfacet.schlick_ior_blend) over reflections that stay
                           above the surface, η = ior_from_f0(z⁴): the Principled specular's
                           albedo is then F0·tint + (1 - F0·tint)·s (its E not included, as
                           Cycles).

Grid nodes lie at i/(n - 1), clamped to [1e-4, 1] (z to [1e-4, 0.99]), as Cycles' precompute.
Cycles integrates by Monte Carlo (2²⁰ to 2²⁶ Sobol samples per node); here each node is a
Gauss-Legendre product rule over the two uniforms of visible-normal sampling, where the
integrands are smooth (E: G2/G1 ≤ 1) or have one jump at the horizon (s), so the tables agree
with Cycles' to its own noise (≈1e-4). The numbers live in
``core.render.microfacet_table_data``; ``python -m core.render.microfacet_tables`` writes them
(a few seconds) and the tests recompute some nodes.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from .microfacet import (
    ggx_lambda,
    ior_from_f0,
    sample_visible_normals,
    schlick_ior_blend,
)

E_SIZE = 32
S_SIZE = 16


def node_values(size: int, hi: float = 1.0) -> np.ndarray:
    """(size,) the table's grid nodes i/(size - 1), clamped to [1e-4, hi]."""
    return np.clip(np.arange(size) / (size - 1), 1e-4, hi)


def ior_of_z(z) -> np.ndarray:
    """The IOR of the s table's third axis: ior_from_f0(z⁴) (most nodes at common IORs)."""
    return ior_from_f0(np.asarray(z, np.float64) ** 4)


def z_of_ior(eta) -> np.ndarray:
    """The s table's third coordinate of IOR η: √|(η - 1)/(η + 1)|."""
    eta = np.asarray(eta, np.float64)
    return np.sqrt(np.abs((eta - 1.0) / (eta + 1.0)))


def _reflections(rough, mu, order):
    """Visible-normal reflections at every (rough, mu) pair (M,) on an order × order
    Gauss-Legendre rule: (cos θi (M, Q), cos h·ωo (M, Q), weights (Q,)) with Q = order²."""
    x, w = np.polynomial.legendre.leggauss(order)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    u = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    weights = np.outer(w, w).ravel()
    alpha = np.asarray(rough, np.float64) ** 2
    mu = np.asarray(mu, np.float64)
    m, q = len(mu), len(u)
    wo = np.stack([np.sqrt(1.0 - mu * mu), np.zeros(m), mu], axis=1)
    h = sample_visible_normals(
        np.repeat(wo, q, axis=0), np.repeat(alpha, q), np.tile(u, (m, 1))
    ).reshape(m, q, 3)
    cos_ho = np.einsum("mqk,mk->mq", h, wo)
    cos_i = 2.0 * cos_ho * h[..., 2] - mu[:, None]
    return cos_i, cos_ho, weights


def _chunked(f, rough, mu, *args, order, cells=8):
    """f(rough, mu, *args, order) over chunks of ``cells`` (rough, mu) pairs (bounded memory)."""
    rough, mu = np.atleast_1d(rough), np.atleast_1d(mu)
    parts = [
        f(rough[i : i + cells], mu[i : i + cells], *args, order=order)
        for i in range(0, len(mu), cells)
    ]
    return np.concatenate(parts)


def directional_albedo(rough, mu, order=160) -> np.ndarray:
    """(M,) E at roughness/cosine pairs (M,): the mean of G2/G1 (the single-scatter weight of a
    visible-normal sample) over reflections above the surface."""
    return _chunked(_directional_albedo, rough, mu, order=order)


def _directional_albedo(rough, mu, order):
    cos_i, _, weights = _reflections(rough, mu, order)
    alpha2 = (np.asarray(rough, np.float64) ** 4)[:, None]
    mu = np.asarray(mu, np.float64)[:, None]
    up = cos_i > 0
    ci = np.where(up, cos_i, 1.0)
    ratio = (1.0 + ggx_lambda(alpha2, mu)) / (1.0 + ggx_lambda(alpha2, mu) + ggx_lambda(alpha2, ci))
    return np.where(up, ratio, 0.0) @ weights


def average_albedo(rough, order=64) -> np.ndarray:
    """(M,) E_avg at roughnesses (M,): ∫₀¹ 2μ E(r, μ) dμ by Gauss-Legendre in μ."""
    x, w = np.polynomial.legendre.leggauss(order)
    mu, w = 0.5 * (x + 1.0), 0.5 * w
    rough = np.asarray(rough, np.float64)
    e = directional_albedo(np.repeat(rough, order), np.tile(mu, len(rough)))
    return e.reshape(len(rough), order) @ (2.0 * mu * w)


def schlick_blend_albedo(rough, mu, eta, order=128) -> np.ndarray:
    """(M, K) s at roughness/cosine pairs (M,) for IORs η (K,): the mean over visible-normal
    reflections of the IOR-Schlick blend at h·ωo, counting reflections below the surface as
    0 (as Cycles' precompute does)."""
    return _chunked(_schlick_blend_albedo, rough, mu, eta, order=order)


def _schlick_blend_albedo(rough, mu, eta, order):
    cos_i, cos_ho, weights = _reflections(rough, mu, order)
    eta = np.asarray(eta, np.float64)
    out = np.empty((len(cos_i), len(eta)))
    up = cos_i > 0
    for k, e in enumerate(eta):  # a loop over the (few) table IORs
        s = schlick_ior_blend(cos_ho.ravel(), np.full(cos_ho.size, e)).reshape(cos_ho.shape)
        out[:, k] = np.where(up, s, 0.0) @ weights
    return out


def compute_tables():
    """(E (32, 32) [μ, r], E_avg (32,) [r], s (16, 16, 16) [z, μ, r]) from scratch (seconds)."""
    r32 = node_values(E_SIZE)
    rr, mm = np.meshgrid(r32, r32, indexing="xy")  # rows: μ, columns: r
    e = directional_albedo(rr.ravel(), mm.ravel()).reshape(E_SIZE, E_SIZE)
    e_avg = average_albedo(r32)
    r16 = node_values(S_SIZE)
    rr, mm = np.meshgrid(r16, r16, indexing="xy")
    eta = ior_of_z(node_values(S_SIZE, 0.99))
    s = schlick_blend_albedo(rr.ravel(), mm.ravel(), eta).T.reshape(S_SIZE, S_SIZE, S_SIZE)
    return np.clip(e, 0, 1), np.clip(e_avg, 0, 1), np.clip(s, 0, 1)


@cache
def tables():
    """The stored tables as arrays (see compute_tables)."""
    from .microfacet_table_data import GGX_E, GGX_E_AVG, SCHLICK_IOR_S

    return (
        np.array(GGX_E).reshape(E_SIZE, E_SIZE),
        np.array(GGX_E_AVG),
        np.array(SCHLICK_IOR_S).reshape(S_SIZE, S_SIZE, S_SIZE),
    )


def _linear(x, size):
    """Cycles' lookup coordinates: (index (N,), next index (N,), fraction (N,)) of x in [0, 1]
    on ``size`` nodes."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0) * (size - 1)
    i = np.minimum(x.astype(np.int64), size - 1)
    return i, np.minimum(i + 1, size - 1), x - i


def lookup_1d(table, x) -> np.ndarray:
    """(N,) linear interpolation of a (n,) table at x (N,) in [0, 1]."""
    i, j, t = _linear(x, len(table))
    return (1.0 - t) * table[i] + t * table[j]


def lookup_2d(table, x, y) -> np.ndarray:
    """(N,) bilinear interpolation of an (ny, nx) table at (x, y) (N,) in [0, 1]²."""
    ny, nx = table.shape
    i, i1, tx = _linear(x, nx)
    j, j1, ty = _linear(y, ny)
    a = (1.0 - tx) * table[j, i] + tx * table[j, i1]
    b = (1.0 - tx) * table[j1, i] + tx * table[j1, i1]
    return (1.0 - ty) * a + ty * b


def lookup_3d(table, x, y, z) -> np.ndarray:
    """(N,) trilinear interpolation of an (nz, ny, nx) table at (x, y, z) (N,) in [0, 1]³."""
    k, k1, tz = _linear(z, table.shape[0])
    return (1.0 - tz) * _slice_2d(table, k, x, y) + tz * _slice_2d(table, k1, x, y)


def _slice_2d(table, k, x, y):
    """(N,) bilinear interpolation in the slices table[k] (k (N,) per point)."""
    _, ny, nx = table.shape
    i, i1, tx = _linear(x, nx)
    j, j1, ty = _linear(y, ny)
    a = (1.0 - tx) * table[k, j, i] + tx * table[k, j, i1]
    b = (1.0 - tx) * table[k, j1, i] + tx * table[k, j1, i1]
    return (1.0 - ty) * a + ty * b


def ggx_albedo(rough, mu) -> np.ndarray:
    """(N,) E(r, μ) from the table: GGX's directional albedo (F = 1)."""
    return lookup_2d(tables()[0], rough, mu)


def ggx_average_albedo(rough) -> np.ndarray:
    """(N,) E_avg(r) from the table."""
    return lookup_1d(tables()[1], rough)


def schlick_ior_albedo_blend(rough, mu, eta) -> np.ndarray:
    """(N,) s(r, μ, z(η)) from the table (z of |(η - 1)/(η + 1)|, as Cycles also for η < 1)."""
    return lookup_3d(tables()[2], rough, mu, z_of_ior(eta))


def _literal(name: str, values) -> str:
    flat = [f"{v:.6f}" for v in np.asarray(values).ravel()]
    rows = [", ".join(flat[i : i + 8]) for i in range(0, len(flat), 8)]
    return f"{name} = (\n" + "".join(f"    {row},\n" for row in rows) + ")\n"


def write_data_module(path) -> None:
    """Compute the tables and write them as the Python literals of microfacet_table_data."""
    e, e_avg, s = compute_tables()
    header = (
        '"""GGX albedo tables (generated by ``python -m core.render.microfacet_tables``; see that\n'
        "module for what they hold and how they are computed). Row-major: GGX_E [μ][r],\n"
        'GGX_E_AVG [r], SCHLICK_IOR_S [z][μ][r]."""\n\n'
        "# fmt: off\n"
    )
    body = "\n".join(
        [_literal("GGX_E", e), _literal("GGX_E_AVG", e_avg), _literal("SCHLICK_IOR_S", s)]
    )
    with open(path, "w", encoding="utf-8") as f:
        f.write(header + body + "# fmt: on\n")


if __name__ == "__main__":
    import pathlib

    write_data_module(pathlib.Path(__file__).with_name("microfacet_table_data.py"))
