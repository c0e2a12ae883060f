"""Numba kernel functions: core.render.bsdf.SurfaceBsdf's reflectance at one shading point.

Imported only by core.kernels.loader (it imports numba). ``setup`` computes, for one point on
a Principled or Glossy surface, what SurfaceBsdf._layers computes from the view (cos θo
floored at COS_FLOOR, Smith Λ(ωo), the MULTI_GGX energy compensation from the E table, the
metal's F82 constants from the base colour, the dielectric specular's weight and the diffuse
layering weight from the s table) and the material's row of core.kernels.bsdf_tables; ``f``
then gives the BSDF (three channels, 1/sr) at any light direction, as SurfaceBsdf.reflectance:
the diffuse lobe plus the weighted Fresnel colours times the single-scatter GGX lobe, nothing
for a mirror, zero below the surface; ``sample`` and ``pdf`` draw directions from it and give
their density, as SurfaceBsdf.sample and eval (the lobe picked with the probability of
SurfaceBsdf.p_diffuse). The operations follow the numpy code's order; the
microfacet tables are read with core.render.microfacet_tables' (bi/tri)linear lookups.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..render.microfacet import COS_FLOOR
from .bsdf_tables import (
    ALPHA,
    E_AVG,
    ETA,
    ETA_Z,
    GLOSSY_ROW,
    KIND,
    METALLIC,
    MULTI,
    ROUGH,
    SINGULAR,
    SPEC,
    SPEC_F0,
    SPEC_F_AVG,
    TINT,
)
from .camera_kernel import JIT, orthonormal_basis

F82_F = 6.0 / 7.0  # core.render.microfacet.f82_tint_b's constants, as Python computes them
F82_F5 = F82_F**5
F82_SCALE = 7.0 / (F82_F5 * F82_F)

# columns of a point's set-up (``setup``)
COS_O = 0  # cos θo, floored
LAMBDA_O = 1  # Smith Λ(ωo)
ALPHA2 = 2  # α² of the lobe (1 for a mirror)
MIRROR = 3  # 1: no GGX lobe in evaluation
DIFFUSE = 4  # 4..6: the diffuse lobe's albedo / π
METAL = 7  # 1: a metal lobe (metallic > 0)
METAL_W = 8  # 8..10: its weight (metallic × energy compensation)
METAL_F0 = 11  # 11..13: its F82 F0
METAL_B = 14  # 14..16: its F82 b
SPECULAR = 17  # 1: a dielectric specular lobe
SPEC_W = 18  # 18..20: its weight ((1 - metallic) × energy compensation)
SPEC_F0_C = 21  # 21..23: its F0 × tint
SPEC_ETA = 24  # its IOR
GLOSSY = 25  # 1: a Glossy BSDF's lobe
GLOSSY_W = 26  # 26..28: its weight (base colour × energy compensation)
WO = 29  # 29..31: the unit direction towards the viewer
P_DIFFUSE = 32  # the probability that ``sample`` picks the diffuse lobe
ALPHA_C = 33  # α of the lobe (for its visible normals)
SETUP_COLUMNS = 34


@numba.njit(**JIT)
def linear(x, size):
    """core.render.microfacet_tables._linear for one x: (index, next index, fraction)."""
    x = min(max(x, 0.0), 1.0) * (size - 1)
    i = min(int(x), size - 1)
    return i, min(i + 1, size - 1), x - i


@numba.njit(**JIT)
def lookup_2d(table, x, y):
    """Bilinear interpolation of an (ny, nx) table at (x, y) in [0, 1]² (lookup_2d)."""
    ny, nx = table.shape
    i, i1, tx = linear(x, nx)
    j, j1, ty = linear(y, ny)
    a = (1.0 - tx) * table[j, i] + tx * table[j, i1]
    b = (1.0 - tx) * table[j1, i] + tx * table[j1, i1]
    return (1.0 - ty) * a + ty * b


@numba.njit(**JIT)
def lookup_3d(table, x, y, z):
    """Trilinear interpolation of an (nz, ny, nx) table at (x, y, z) in [0, 1]³ (lookup_3d)."""
    k, k1, tz = linear(z, table.shape[0])
    return (1.0 - tz) * lookup_2d(table[k], x, y) + tz * lookup_2d(table[k1], x, y)


@numba.njit(**JIT)
def ggx_lambda(alpha2, cos):
    """Smith Λ of GGX at cos θ (core.render.microfacet.ggx_lambda)."""
    cos2 = max(cos * cos, 1e-300)
    tan2 = max(1.0 / cos2 - 1.0, 0.0)
    return 0.5 * (math.sqrt(1.0 + alpha2 * tan2) - 1.0)


@numba.njit(**JIT)
def schlick_ior_blend(cos, eta):
    """core.render.microfacet.schlick_ior_blend for one cosine and IOR."""
    q = (eta - 1.0) / (eta + 1.0)
    f0 = q * q
    c = abs(cos)
    g2 = eta * eta - 1.0 + c * c
    if g2 <= 0:
        fresnel = 1.0
    else:
        g = math.sqrt(g2)
        a = (g - c) / (g + c)
        b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        fresnel = 0.5 * a * a * (1.0 + b * b)
    return min(max((fresnel - f0) / max(1.0 - f0, 1e-300), 0.0), 1.0)


@numba.njit(**JIT)
def compensated(f_avg, multi, e_avg, missing):
    """MULTI_GGX's energy compensation 1 + F_ms (1 - E)/E of a lobe of Fresnel average f_avg
    (1 for GGX)."""
    if not multi:
        return 1.0
    return 1.0 + f_avg * e_avg / (1.0 - f_avg * (1.0 - e_avg)) * missing


@numba.njit(**JIT)
def setup(out, row, base_r, base_g, base_b, nx, ny, nz, wx, wy, wz, e_table, s_table):
    """Write into out (SETUP_COLUMNS,) the set-up of a point with unit normal n facing the
    viewer, unit direction w towards it, base colour (linear RGB) and material constants
    ``row`` (core.kernels.bsdf_tables.row_constants, a Principled or Glossy row); e_table
    (32, 32) and s_table (16, 16, 16): core.kernels.bsdf_tables.albedo_tables."""
    base = (max(base_r, 0.0), max(base_g, 0.0), max(base_b, 0.0))
    cos_o = min(max((nx * wx + ny * wy) + nz * wz, COS_FLOOR), 1.0)
    rough = row[ROUGH]
    mirror = row[SINGULAR] > 0
    alpha2 = 1.0 if mirror else row[ALPHA] * row[ALPHA]
    multi = row[MULTI] > 0
    e = lookup_2d(e_table, rough, cos_o) if multi else 1.0
    missing = (1.0 - e) / e
    e_avg = row[E_AVG]
    out[COS_O] = cos_o
    out[LAMBDA_O] = ggx_lambda(alpha2, cos_o)
    out[ALPHA2] = alpha2
    out[MIRROR] = 1.0 if mirror else 0.0
    out[WO], out[WO + 1], out[WO + 2] = wx, wy, wz
    metallic = row[METALLIC]
    out[METAL] = 1.0 if metallic > 0 else 0.0
    for c in range(3 if metallic > 0 else 0):  # (not read without a metal lobe)
        f0 = min(base[c], 1.0)
        schlick = f0 + (1.0 - f0) * F82_F5
        b = schlick * F82_SCALE * (1.0 - row[TINT + c])
        average = f0 + (1.0 - f0) / 21.0 - b / 126.0
        out[METAL_W + c] = metallic * compensated(average, multi, e_avg, missing)
        out[METAL_F0 + c] = f0
        out[METAL_B + c] = b
    out[ALPHA_C] = row[ALPHA]
    estimate = 0.0  # the GGX lobe's albedo estimate at μo (for the lobe choice)
    if metallic > 0:
        t = min(max(1.0 - cos_o, 0.0), 1.0)
        t2 = t * t
        t5 = t2 * t2 * t
        m = 0.0
        for c in range(3):
            m += out[METAL_W + c] * _f82(out[METAL_F0 + c], out[METAL_B + c], t, t5)
        estimate += m / 3.0
    layer = 1.0
    out[SPECULAR] = row[SPEC]
    out[SPEC_ETA] = row[ETA]
    if row[SPEC] > 0:
        s = lookup_3d(s_table, rough, cos_o, row[ETA_Z])
        top = -np.inf
        m = 0.0
        for c in range(3):
            f0 = row[SPEC_F0 + c]
            energy = compensated(row[SPEC_F_AVG + c], multi, e_avg, missing)
            out[SPEC_W + c] = (1.0 - metallic) * energy
            out[SPEC_F0_C + c] = f0
            reflectance = f0 + (1.0 - f0) * s
            top = max(top, energy * e * reflectance)
            m += out[SPEC_W + c] * reflectance
        layer = min(max(1.0 - top, 0.0), 1.0)
        estimate += m / 3.0
    else:
        for c in range(3):
            out[SPEC_W + c] = 0.0
            out[SPEC_F0_C + c] = row[SPEC_F0 + c]
    glossy = row[KIND] == GLOSSY_ROW
    out[GLOSSY] = 1.0 if glossy else 0.0
    diffuse = 0.0
    m = 0.0
    for c in range(3):
        if glossy:
            out[GLOSSY_W + c] = base[c] * compensated(base[c], multi, e_avg, missing)
            out[DIFFUSE + c] = 0.0
            m += out[GLOSSY_W + c]
        else:
            albedo = base[c] * ((1.0 - metallic) * layer)
            out[GLOSSY_W + c] = 0.0
            out[DIFFUSE + c] = albedo / np.pi
            diffuse += albedo
    if glossy:
        estimate += m / 3.0
    diffuse /= 3.0
    total = diffuse + estimate
    out[P_DIFFUSE] = diffuse / total if total > 0 else 1.0


@numba.njit(**JIT)
def f(s, nx, ny, nz, ix, iy, iz):
    """The BSDF (r, g, b) in 1/sr at the unit light direction i of a point with unit normal n
    and set-up s (``setup``); zero below the surface (core.render.bsdf.SurfaceBsdf.reflectance)."""
    cos_i = (nx * ix + ny * iy) + nz * iz
    if not cos_i > 0:
        return 0.0, 0.0, 0.0
    hx, hy, hz = ix + s[WO], iy + s[WO + 1], iz + s[WO + 2]
    norm = max(math.sqrt((hx * hx + hy * hy) + hz * hz), 1e-300)
    hx, hy, hz = hx / norm, hy / norm, hz / norm
    cos_nh = (nx * hx + ny * hy) + nz * hz
    d0, d1, d2 = s[DIFFUSE], s[DIFFUSE + 1], s[DIFFUSE + 2]
    if s[MIRROR] > 0 or not cos_nh > 0:
        return d0, d1, d2
    cos_hi = min(max((hx * ix + hy * iy) + hz * iz, 0.0), 1.0)
    alpha2 = s[ALPHA2]
    c2 = min(cos_nh * cos_nh, 1.0)
    den = 1.0 - c2 + alpha2 * c2
    d = alpha2 / (np.pi * (den * den))
    g2 = 1.0 / (1.0 + s[LAMBDA_O] + ggx_lambda(alpha2, cos_i))
    lobe = d * g2 / (4.0 * s[COS_O] * cos_i)
    fr, fg, fb = 0.0, 0.0, 0.0
    if s[METAL] > 0:  # F82-tint
        t = min(max(1.0 - cos_hi, 0.0), 1.0)
        t2 = t * t
        t5 = t2 * t2 * t
        fr += s[METAL_W] * _f82(s[METAL_F0], s[METAL_B], t, t5)
        fg += s[METAL_W + 1] * _f82(s[METAL_F0 + 1], s[METAL_B + 1], t, t5)
        fb += s[METAL_W + 2] * _f82(s[METAL_F0 + 2], s[METAL_B + 2], t, t5)
    if s[SPECULAR] > 0:  # IOR-Schlick
        blend = schlick_ior_blend(cos_hi, s[SPEC_ETA])
        fr += s[SPEC_W] * (s[SPEC_F0_C] + (1.0 - s[SPEC_F0_C]) * blend)
        fg += s[SPEC_W + 1] * (s[SPEC_F0_C + 1] + (1.0 - s[SPEC_F0_C + 1]) * blend)
        fb += s[SPEC_W + 2] * (s[SPEC_F0_C + 2] + (1.0 - s[SPEC_F0_C + 2]) * blend)
    if s[GLOSSY] > 0:
        fr += s[GLOSSY_W]
        fg += s[GLOSSY_W + 1]
        fb += s[GLOSSY_W + 2]
    return d0 + fr * lobe, d1 + fg * lobe, d2 + fb * lobe


@numba.njit(**JIT)
def _f82(f0, b, t, t5):
    """core.render.microfacet.fresnel_f82 for one channel, t = clip(1 - cos, 0, 1), t5 = t⁵."""
    return min(max(f0 + (1.0 - f0) * t5 - b * ((1.0 - t) * t) * t5, 0.0), 1.0)


@numba.njit(**JIT)
def pdf(s, nx, ny, nz, ix, iy, iz):
    """The solid-angle pdf with which ``sample`` draws the unit direction i (the lobes'
    mixture, core.render.bsdf.SurfaceBsdf.eval's pdf); 0 below the surface."""
    cos_i = (nx * ix + ny * iy) + nz * iz
    if not cos_i > 0:
        return 0.0
    hx, hy, hz = ix + s[WO], iy + s[WO + 1], iz + s[WO + 2]
    norm = max(math.sqrt((hx * hx + hy * hy) + hz * hz), 1e-300)
    hx, hy, hz = hx / norm, hy / norm, hz / norm
    cos_nh = (nx * hx + ny * hy) + nz * hz
    ggx = 0.0
    if not s[MIRROR] > 0 and cos_nh > 0:
        alpha2 = s[ALPHA2]
        c2 = min(cos_nh * cos_nh, 1.0)
        den = 1.0 - c2 + alpha2 * c2
        d = alpha2 / (np.pi * (den * den))
        ggx = d * (1.0 / (1.0 + s[LAMBDA_O])) / (4.0 * s[COS_O])
    p = s[P_DIFFUSE]
    return p * (cos_i / np.pi) + (1.0 - p) * ggx


@numba.njit(**JIT)
def sample(s, nx, ny, nz, u0, u1, pick):
    """(direction (3 floats), pdf): a direction drawn from the BSDF with uniforms u0, u1 and
    ``pick`` choosing the lobe (core.render.bsdf.SurfaceBsdf.sample): cosine-weighted for the
    diffuse lobe, a visible normal of GGX reflected for the other; pdf 0 below the surface,
    inf for a mirror's reflection."""
    (e1x, e1y, e1z), (e2x, e2y, e2z) = orthonormal_basis(nx, ny, nz)
    wx, wy, wz = s[WO], s[WO + 1], s[WO + 2]
    if pick < s[P_DIFFUSE]:  # core.lights.cosine_hemisphere
        r = math.sqrt(u0)
        phi = 2 * np.pi * u1
        a = r * math.cos(phi)
        b = r * math.sin(phi)
        c = math.sqrt(max(0.0, 1 - u0))
        ix = (e1x * a + e2x * b) + nx * c
        iy = (e1y * a + e2y * b) + ny * c
        iz = (e1z * a + e2z * b) + nz * c
        return (ix, iy, iz), pdf(s, nx, ny, nz, ix, iy, iz)
    if s[MIRROR] > 0:
        hx, hy, hz = nx, ny, nz
    else:
        lx = (wx * e1x + wy * e1y) + wz * e1z
        ly = (wx * e2x + wy * e2y) + wz * e2z
        h0, h1, h2 = visible_normal(lx, ly, s[COS_O], max(s[ALPHA_C], 1e-12), u0, u1)
        hx = (e1x * h0 + e2x * h1) + nx * h2
        hy = (e1y * h0 + e2y * h1) + ny * h2
        hz = (e1z * h0 + e2z * h1) + nz * h2
    c = 2.0 * ((wx * hx + wy * hy) + wz * hz)
    ix, iy, iz = c * hx - wx, c * hy - wy, c * hz - wz
    cos_i = (nx * ix + ny * iy) + nz * iz
    if not cos_i > 0:
        return (ix, iy, iz), 0.0
    if s[MIRROR] > 0:
        return (ix, iy, iz), np.inf
    return (ix, iy, iz), pdf(s, nx, ny, nz, ix, iy, iz)


@numba.njit(**JIT)
def visible_normal(x, y, z, a, u0, u1):
    """core.render.microfacet.sample_visible_normals for one direction (x, y, z) (local frame,
    z > 0) and roughness α = a: the half vector (3 floats)."""
    vx, vy, vz = a * x, a * y, z
    vl = math.sqrt((vx * vx + vy * vy) + vz * vz)
    vx, vy, vz = vx / vl, vy / vl, vz / vl
    lensq = vx * vx + vy * vy
    if lensq > 1e-14:
        inv = 1.0 / math.sqrt(lensq)
        t1x, t1y, t1z = -vy * inv, vx * inv, 0.0 * inv
    else:
        t1x, t1y, t1z = 1.0, 0.0, 0.0
    t2x, t2y, t2z = vy * t1z - vz * t1y, vz * t1x - vx * t1z, vx * t1y - vy * t1x
    r = math.sqrt(u0)
    phi = 2.0 * np.pi * u1
    p1, p2 = r * math.cos(phi), r * math.sin(phi)
    blend = 0.5 * (1.0 + vz)
    p2 = (1.0 - blend) * math.sqrt(max(0.0, 1.0 - p1 * p1)) + blend * p2
    p3 = math.sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2))
    hx = (t1x * p1 + t2x * p2) + vx * p3
    hy = (t1y * p1 + t2y * p2) + vy * p3
    hz = (t1z * p1 + t2z * p2) + vz * p3
    hx, hy, hz = a * hx, a * hy, max(hz, 0.0)
    hl = math.sqrt((hx * hx + hy * hy) + hz * hz)
    return hx / hl, hy / hl, hz / hl
