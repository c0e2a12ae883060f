"""The GGX microfacet model and its Fresnel terms, as Cycles 4.x / 5.0 evaluates them.

All angles enter as cosines against the shading normal n; arrays are float64, one row per
shading point ((N,) cosines, (N, 3) colours), α = roughness² (Blender's roughness squared).

Distribution and masking (Walter et al. 2007, Heitz 2014, "Understanding the masking-shadowing
function", eq. 72), isotropic:
    D(h)       = α² / (π (1 - c² + α² c²)²),        c = n·h
    Λ(ω)       = (√(1 + α² tan²θ) - 1) / 2,          G1(ω) = 1 / (1 + Λ(ω))
    G2(ωo, ωi) = 1 / (1 + Λ(ωo) + Λ(ωi))            (height-correlated Smith)
    f_ss · cos θi = F(h·ωo) · D(h) · G2 / (4 cos θo)   (the reflection BRDF times cos θi)
Visible normals (Heitz 2018, "Sampling the GGX distribution of visible normals") are drawn with
the density D_ωo(h) = G1(ωo) max(0, ωo·h) D(h) / cos θo; reflecting ωo about h gives ωi with
    pdf(ωi) = D_ωo(h) / (4 ωo·h) = D(h) G1(ωo) / (4 cos θo)   (per steradian).

Fresnel (Cycles' ``bsdf_util.h``):
    dielectric    the exact unpolarised reflectance of an interface of relative IOR η;
    F82-tint      Schlick's F0 + (1 - F0)(1 - c)⁵ minus b·c(1 - c)⁶, b chosen so that at
                  c = 1/7 (≈ 82°) the curve is Schlick's times the tint (Kutz et al. 2021);
    IOR-Schlick   Principled's dielectric specular: F0·tint … 1 interpolated by where the real
                  Fresnel of η lies between its own F0 and 1 (``exponent < 0`` in Cycles);
and the hemispherical averages F_avg = ∫ 2c F(c) dc used by the energy compensation.
"""

from __future__ import annotations

import numpy as np

#: Below this α_x·α_y Cycles treats a microfacet lobe as a perfect mirror (no evaluation).
SINGULAR_ALPHA_SQ = 2e-10
#: cos θo of a point seen edge-on, kept off 0 (the GGX lobe divides by it).
COS_FLOOR = 1e-9


def ggx_d(alpha2, cos_nh) -> np.ndarray:
    """(N,) GGX normal distribution D(h) per steradian of half vectors; alpha2 = α² (N,)."""
    c2 = np.minimum(np.asarray(cos_nh) ** 2, 1.0)
    return alpha2 / (np.pi * (1.0 - c2 + alpha2 * c2) ** 2)


def ggx_lambda(alpha2, cos) -> np.ndarray:
    """(N,) Smith Λ of GGX for directions at cos θ = ``cos`` (> 0) to the normal."""
    cos2 = np.maximum(np.asarray(cos, np.float64) ** 2, 1e-300)
    tan2 = np.maximum(1.0 / cos2 - 1.0, 0.0)
    return 0.5 * (np.sqrt(1.0 + alpha2 * tan2) - 1.0)


def ggx_g1(alpha2, cos) -> np.ndarray:
    """(N,) Smith masking G1 = 1 / (1 + Λ)."""
    return 1.0 / (1.0 + ggx_lambda(alpha2, cos))


def ggx_g2(alpha2, cos_o, cos_i) -> np.ndarray:
    """(N,) height-correlated masking-shadowing G2 = 1 / (1 + Λo + Λi)."""
    return 1.0 / (1.0 + ggx_lambda(alpha2, cos_o) + ggx_lambda(alpha2, cos_i))


def sample_visible_normals(wo_local, alpha, u) -> np.ndarray:
    """(N, 3) half vectors in the local frame (z = normal) drawn from the visible normals of
    GGX with roughness α (N,) seen from unit ``wo_local`` (N, 3) (z > 0), uniforms u (N, 2)
    (Heitz 2018: stretch to α = 1, sample the projected hemisphere, unstretch)."""
    a = np.asarray(alpha, np.float64)
    v = np.stack([a * wo_local[:, 0], a * wo_local[:, 1], wo_local[:, 2]], axis=1)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    lensq = v[:, 0] ** 2 + v[:, 1] ** 2
    tilted = lensq > 1e-14
    inv = np.where(tilted, 1.0 / np.sqrt(np.where(tilted, lensq, 1.0)), 0.0)
    t1 = np.stack(
        [np.where(tilted, -v[:, 1] * inv, 1.0), np.where(tilted, v[:, 0] * inv, 0.0), 0 * inv],
        axis=1,
    )
    t2 = np.cross(v, t1)
    r = np.sqrt(u[:, 0])
    phi = 2.0 * np.pi * u[:, 1]
    p1, p2 = r * np.cos(phi), r * np.sin(phi)
    s = 0.5 * (1.0 + v[:, 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
    h = t1 * p1[:, None] + t2 * p2[:, None] + v * p3[:, None]
    h = np.stack([a * h[:, 0], a * h[:, 1], np.maximum(h[:, 2], 0.0)], axis=1)
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def reflect_pdf(alpha2, cos_o, cos_nh) -> np.ndarray:
    """(N,) solid-angle pdf of ωi = reflect(ωo, h) for h from the visible normals:
    D(h) G1(ωo) / (4 cos θo)."""
    return ggx_d(alpha2, cos_nh) * ggx_g1(alpha2, cos_o) / (4.0 * cos_o)


def fresnel_dielectric(cos, eta) -> np.ndarray:
    """(N,) unpolarised Fresnel reflectance at |cos| of the incidence angle for relative IOR
    η (N,); 1 under total internal reflection (Cycles' ``fresnel_dielectric_cos``)."""
    c = np.abs(cos)
    g2 = eta * eta - 1.0 + c * c
    tir = g2 <= 0
    g = np.sqrt(np.where(tir, 1.0, g2))
    a = (g - c) / (g + c)
    b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return np.where(tir, 1.0, 0.5 * a * a * (1.0 + b * b))


def f0_from_ior(eta) -> np.ndarray:
    """Normal-incidence reflectance ((η - 1)/(η + 1))²."""
    return ((eta - 1.0) / (eta + 1.0)) ** 2


def ior_from_f0(f0) -> np.ndarray:
    """The IOR > 1 whose normal-incidence reflectance is f0 (clamped to [0, 0.99], as
    Cycles)."""
    s = np.sqrt(np.clip(f0, 0.0, 0.99))
    return (1.0 + s) / (1.0 - s)


def dielectric_average(eta) -> np.ndarray:
    """∫₀¹ 2c F(c, η) dc for η >= 1: Kulla and Conty's fit, as Cycles
    (``fresnel_dielectric_Fss``)."""
    return (eta - 1.0) / (4.08567 + 1.00071 * eta)


def schlick_ior_blend(cos, eta) -> np.ndarray:
    """(N,) s in [0, 1]: where the real Fresnel of η at ``cos`` lies between its F0 and 1. The
    Principled specular's reflectance is F0·tint + (1 - F0·tint)·s (Cycles' generalized Schlick
    Fresnel with a negative exponent)."""
    f0 = f0_from_ior(eta)
    return np.clip((fresnel_dielectric(cos, eta) - f0) / np.maximum(1.0 - f0, 1e-300), 0.0, 1.0)


def schlick_ior_average_blend(eta) -> np.ndarray:
    """(N,) the hemispherical average of s (schlick_ior_blend), from dielectric_average."""
    f0 = f0_from_ior(eta)
    return np.clip((dielectric_average(eta) - f0) / np.maximum(1.0 - f0, 1e-300), 0.0, 1.0)


def f82_tint_b(f0, tint) -> np.ndarray:
    """(N, 3) the F82-tint b of F0 (N, 3) and tint (N, 3) in [0, 1]: Schlick(1/7)·tint =
    Schlick(1/7) - b·(1/7)(6/7)⁶."""
    f = 6.0 / 7.0
    f5 = f**5
    schlick = f0 + (1.0 - f0) * f5
    return schlick * (7.0 / (f5 * f)) * (1.0 - tint)


def fresnel_f82(cos, f0, b) -> np.ndarray:
    """(N, 3) the F82-tint conductor reflectance at cos (N,) with F0 (N, 3) and b (N, 3),
    clamped to [0, 1]."""
    s = np.clip(1.0 - np.asarray(cos), 0.0, 1.0)
    s2 = s * s
    s5 = (s2 * s2 * s)[:, None]  # products: float powers are several times slower
    return np.clip(f0 + (1.0 - f0) * s5 - b * ((1.0 - s) * s)[:, None] * s5, 0.0, 1.0)


def f82_average(f0, b) -> np.ndarray:
    """(N, 3) ∫₀¹ 2c F82(c) dc = F0 + (1 - F0)/21 - b/126 (exact for the unclamped curve)."""
    return f0 + (1.0 - f0) / 21.0 - b / 126.0
