"""The material table as the compiled BSDF (core.kernels.bsdf_kernel) takes it: one row of
constants per material, computed once per frame with core.render.bsdf's numpy expressions.

``row_constants(materials)`` -> (K, COLUMNS) float64: per material row what core.render.bsdf's
``SurfaceBsdf._layers`` computes from the material alone (roughness, α, the mirror test, the
energy compensation's E_avg, metallic, the metal tint, the dielectric specular's IOR, its table
coordinate, F0 and hemispherical Fresnel average); the kernel adds what depends on the view
and on the sphere's base colour. ``albedo_tables()``: the GGX tables E (32, 32) and s
(16, 16, 16) of core.render.microfacet_tables as the kernel reads them.
"""

from __future__ import annotations

import numpy as np

from ..materials import DISTRIBUTIONS, GLOSSY, PRINCIPLED, Materials
from ..render.microfacet import (
    SINGULAR_ALPHA_SQ,
    f0_from_ior,
    ior_from_f0,
    schlick_ior_average_blend,
)
from ..render.microfacet_tables import ggx_average_albedo, tables, z_of_ior
from .arrays import plain

MULTI_GGX = DISTRIBUTIONS.index("MULTI_GGX")

# columns of row_constants
KIND = 0  # 0: Lambert (Diffuse), PRINCIPLED_ROW or GLOSSY_ROW
ROUGH = 1  # Blender's roughness r (the tables' coordinate)
ALPHA = 2  # α = r²
SINGULAR = 3  # 1: a mirror (α² <= SINGULAR_ALPHA_SQ: no GGX lobe in evaluation)
MULTI = 4  # 1: MULTI_GGX (energy compensation)
E_AVG = 5  # E_avg(r)
METALLIC = 6  # Principled's metallic (0 on other kinds)
TINT = 7  # 7..9: the metal's specular tint, clamped to 1
SPEC = 10  # 1: a dielectric specular layer (Principled, η != 1, metallic < 1)
ETA = 11  # its IOR η (after Specular IOR Level)
ETA_Z = 12  # the s table's coordinate of η
SPEC_F0 = 13  # 13..15: its F0 × tint, clamped to [0, 1]
SPEC_F_AVG = 16  # 16..18: its hemispherical Fresnel average
COLUMNS = 19

PRINCIPLED_ROW = 1.0
GLOSSY_ROW = 2.0


def row_constants(materials: Materials) -> np.ndarray:
    """(K, COLUMNS) float64 constants of the material rows (see the module); EMISSION rows are
    marked Lambert (the caller declines them)."""
    kind = materials.kind
    principled = kind == PRINCIPLED
    rough = materials.roughness
    alpha = rough * rough
    out = np.zeros((len(kind), COLUMNS))
    out[:, KIND] = np.where(principled, PRINCIPLED_ROW, np.where(kind == GLOSSY, GLOSSY_ROW, 0))
    out[:, ROUGH] = rough
    out[:, ALPHA] = alpha
    out[:, SINGULAR] = alpha * alpha <= SINGULAR_ALPHA_SQ
    out[:, MULTI] = materials.distribution == MULTI_GGX
    out[:, E_AVG] = ggx_average_albedo(rough)
    out[:, METALLIC] = np.where(principled, materials.metallic, 0.0)
    out[:, TINT : TINT + 3] = np.minimum(materials.specular_tint, 1.0)
    # core.render.bsdf: Specular IOR Level rescales F0 (0.5: as is)
    ior, level = materials.ior, materials.specular_ior_level
    f0 = f0_from_ior(ior)
    rescaled = level != 0.5
    f0 = np.where(rescaled, f0 * 2.0 * level, f0)
    eta = np.where(rescaled, ior_from_f0(f0), ior)
    eta = np.where(rescaled & (ior < 1.0), 1.0 / eta, eta)
    row_spec = principled & (eta != 1.0) & (materials.metallic < 1.0)
    eta = np.where(row_spec, eta, 1.5)  # any IOR where unused
    row_f0 = np.clip(f0[:, None] * materials.specular_tint, 0.0, 1.0)
    out[:, SPEC] = row_spec
    out[:, ETA] = eta
    out[:, ETA_Z] = z_of_ior(eta)
    out[:, SPEC_F0 : SPEC_F0 + 3] = row_f0
    out[:, SPEC_F_AVG : SPEC_F_AVG + 3] = (
        row_f0 + (1.0 - row_f0) * schlick_ior_average_blend(eta)[:, None]
    )
    return out


def albedo_tables() -> tuple[np.ndarray, np.ndarray]:
    """(E (32, 32) [μ, r], s (16, 16, 16) [z, μ, r]) float64, C-contiguous."""
    e, _, s = tables()
    return plain(e, np.float64), plain(s, np.float64)
