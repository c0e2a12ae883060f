"""BSDFs at shading points: what a surface reflects towards the viewer, per light direction.

A ``SurfaceBsdf`` holds N shading points (unit normals n (N, 3) facing the viewer, unit
directions wo (N, 3) towards it) and their material parameters (core.materials) and answers:
    eval(wi)   -> (f·cos θi (N, 3), pdf (N,)): the BSDF times the cosine at unit light
                  directions wi (N, 3), and the solid-angle pdf with which ``sample`` picks them;
    sample(u)  -> (wi (N, 3), pdf (N,)): directions drawn from the BSDF with uniforms u (N, 3)
                  (u[:, 2] picks the lobe of a layered BSDF; pdf is the mixture's, as eval's);
    lambert    -> bool: every point is a Lambert surface (cosine sampling is then exact importance
                  sampling, and f·cos = albedo·cos θ/π);
    emission   -> (N, 3) radiance each point emits towards the viewer, W/(m²·sr).
Radiance from a light of radiance L along wi is then f·cos · L · V. Also: ``reflectance(wi)``,
the BSDF f (N, 3) itself (1/sr), and ``albedo`` (N, 3), the weight of the diffuse lobe (the base
colour of a Lambert surface).

The closures are Cycles 4.x / 5.0's (``kernel/svm/closure.h``), every point one of:
    DIFFUSE     f = ρ/π, ρ the base colour;
    GLOSSY      f = colour · f_ggx, without Fresnel;
    EMISSION    f = 0;
    PRINCIPLED  metallic·f_ggx·F82(F0 = base, tint = specular tint)
                + (1 - metallic)·[f_ggx·F_spec + base/π · (1 - max_rgb A_spec(μo))],
with f_ggx the single-scatter GGX lobe of α = roughness² (core.render.microfacet), F_spec
Principled's IOR-Schlick dielectric Fresnel from F0 = F0(IOR)·2·specular_ior_level times the
specular tint, and A_spec the specular layer's albedo estimate (Cycles' ``bsdf_albedo`` and
``closure_layering_weight``: F0 + (1 - F0)·s(r, μo, η) from core.render.microfacet_tables).
MULTI_GGX multiplies each GGX lobe by Cycles' energy compensation
    1 + F_ms·(1 - E(μo))/E(μo),   F_ms = F_avg·E_avg / (1 - F_avg·(1 - E_avg)),
(Kulla and Conty 2017; E, E_avg tabulated, F_avg the lobe's hemispherical Fresnel average), which
depends on the view direction only, as in Cycles (so it is not reciprocal). Lobes with
α² ≤ 2e-10 are mirrors: eval gives them nothing (as Cycles' lights), sample returns the mirror
direction with pdf = inf.

Lobe selection in ``sample``: the diffuse lobe with probability avg(diffuse weight) / (that +
avg(GGX albedo estimate at μo)), otherwise GGX visible normals (Heitz 2018); the pdf of eval is
the same mixture, so f·cos/pdf is an unbiased weight. Reflections that a visible normal sends
below the surface are lost (pdf 0), as in Cycles. (Cycles picks lobes by its own sample weights:
a different choice of the same expected value.)

Not modelled (Cycles' defaults assumed): Oren-Nayar (Diffuse roughness > 0), sheen, coat,
transmission, subsurface, anisotropy, thin film, and Cycles' raising of shading normals that
would reflect below the surface (never needed for exact spheres, whose shading normal is the
geometric one).
"""

from __future__ import annotations

import numpy as np

from .. import lights as lt
from ..materials import DIFFUSE, DISTRIBUTIONS, GLOSSY, PRINCIPLED, Materials
from .microfacet import (
    COS_FLOOR,
    SINGULAR_ALPHA_SQ,
    f0_from_ior,
    f82_average,
    f82_tint_b,
    fresnel_f82,
    ggx_d,
    ggx_g2,
    ior_from_f0,
    reflect_pdf,
    sample_visible_normals,
    schlick_ior_average_blend,
    schlick_ior_blend,
)
from .microfacet_tables import ggx_albedo, ggx_average_albedo, schlick_ior_albedo_blend

MULTI_GGX = DISTRIBUTIONS.index("MULTI_GGX")


def _dot(a, b) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


class SurfaceBsdf:
    """The BSDFs of N shading points (see the module docstring). materials: the scene's table;
    rows (N,) its row per point; base_color (N, 3) linear; normals (N, 3) unit, facing the
    viewer; wo (N, 3) unit directions towards the viewer (may be None where every row is a
    Diffuse BSDF)."""

    def __init__(self, materials: Materials, rows, base_color, normals, wo):
        self.n = np.asarray(normals, np.float64)
        self.rows = np.asarray(rows, np.int64)
        self._materials = materials
        self.wo = None if wo is None else np.asarray(wo, np.float64)
        kind = np.take(materials.kind, self.rows)
        self.lambert = bool(np.all(kind == DIFFUSE))
        if self.lambert:  # the albedo as given: no copies on the renderer's fast path
            self.albedo = np.asarray(base_color, np.float64)
            return
        base = np.maximum(np.asarray(base_color, np.float64), 0.0)
        self.albedo = np.where((kind == DIFFUSE)[:, None], base, 0.0)
        self._layers(materials, kind, base)

    @property
    def emission(self) -> np.ndarray:
        """(N, 3) radiance each point emits towards the viewer, W/(m²·sr)."""
        return np.take(self._materials.emission, self.rows, axis=0)

    def _layers(self, materials: Materials, kind, base) -> None:
        """The GGX lobe's Fresnel weights and the diffuse weight of non-Lambert points. What
        depends on the material alone is computed per row of the table, then gathered; lobes
        that no point has are skipped (None)."""
        rows = self.rows
        principled = kind == PRINCIPLED
        rough = np.take(materials.roughness, rows)
        self.alpha = rough * rough
        self.singular = self.alpha * self.alpha <= SINGULAR_ALPHA_SQ
        self.cos_o = np.clip(_dot(self.n, self.wo), COS_FLOOR, 1.0)
        multi = np.take(materials.distribution, rows) == MULTI_GGX
        # Cycles' compensation 1 + F_ms (1 - E)/E (1 on GGX rows, where `missing` is 0); the
        # closure weight it leaves for albedo estimates is the compensation times E
        e = np.ones(len(rows))
        if multi.any():
            e = np.where(multi, ggx_albedo(rough, self.cos_o), 1.0)
        missing = ((1.0 - e) / e)[:, None]
        e_avg = np.take(ggx_average_albedo(materials.roughness), rows)[:, None]

        def compensated(f_avg):
            if not multi.any():
                return np.ones_like(f_avg)
            return 1.0 + f_avg * e_avg / (1.0 - f_avg * (1.0 - e_avg)) * missing

        metallic = np.where(principled, np.take(materials.metallic, rows), 0.0)
        self.metal_weight = None
        if np.any(metallic > 0):
            tint = np.minimum(np.take(materials.specular_tint, rows, axis=0), 1.0)
            self.metal_f0 = np.minimum(base, 1.0)
            self.metal_b = f82_tint_b(self.metal_f0, tint)
            metal_energy = compensated(f82_average(self.metal_f0, self.metal_b))
            self.metal_weight = metallic[:, None] * metal_energy

        # dielectric specular, per material row: Specular IOR Level rescales F0 (0.5: as is)
        ior, level = materials.ior, materials.specular_ior_level
        f0 = f0_from_ior(ior)
        rescaled = level != 0.5
        f0 = np.where(rescaled, f0 * 2.0 * level, f0)
        eta = np.where(rescaled, ior_from_f0(f0), ior)
        eta = np.where(rescaled & (ior < 1.0), 1.0 / eta, eta)
        row_spec = (materials.kind == PRINCIPLED) & (eta != 1.0) & (materials.metallic < 1.0)
        has_spec = np.take(row_spec, rows)
        self.spec_weight = None
        layer = np.ones(len(rows))
        if has_spec.any():
            eta = np.where(row_spec, eta, 1.5)  # any IOR where unused
            self.spec_eta = np.take(eta, rows)
            row_f0 = np.clip(f0[:, None] * materials.specular_tint, 0.0, 1.0)
            row_f_avg = row_f0 + (1.0 - row_f0) * schlick_ior_average_blend(eta)[:, None]
            self.spec_f0 = np.take(row_f0, rows, axis=0)
            spec_energy = compensated(np.take(row_f_avg, rows, axis=0))
            self.spec_weight = np.where(has_spec, 1.0 - metallic, 0.0)[:, None] * spec_energy
            s = schlick_ior_albedo_blend(rough, self.cos_o, self.spec_eta)
            spec_reflectance = self.spec_f0 + (1.0 - self.spec_f0) * s[:, None]
            spec_albedo = spec_energy * e[:, None] * spec_reflectance
            layer = np.where(has_spec, np.clip(1.0 - spec_albedo.max(axis=1), 0.0, 1.0), 1.0)

        glossy = kind == GLOSSY
        self.glossy_weight = None
        if glossy.any():
            self.glossy_weight = np.where(glossy[:, None], base * compensated(base), 0.0)
        self.albedo = np.where(
            principled[:, None], base * ((1.0 - metallic) * layer)[:, None], self.albedo
        )
        ggx_estimate = np.zeros(len(rows))  # for the lobe choice: estimates at μo
        if self.metal_weight is not None:
            f82 = fresnel_f82(self.cos_o, self.metal_f0, self.metal_b)
            ggx_estimate += (self.metal_weight * f82).mean(axis=1)
        if self.spec_weight is not None:
            ggx_estimate += (self.spec_weight * spec_reflectance).mean(axis=1)
        if self.glossy_weight is not None:
            ggx_estimate += self.glossy_weight.mean(axis=1)
        diffuse = self.albedo.mean(axis=1)
        total = diffuse + ggx_estimate
        self.p_diffuse = np.where(total > 0, diffuse / np.where(total > 0, total, 1.0), 1.0)

    def __len__(self) -> int:
        return len(self.n)

    def fresnel(self, cos_hi) -> np.ndarray:
        """(N, 3) the weighted Fresnel colours of the GGX lobe at h·ωi = ``cos_hi`` (N,): metal
        F82, dielectric IOR-Schlick and Glossy's 1, each times its weight."""
        out = np.zeros((len(self.n), 3))
        if self.metal_weight is not None:
            out += self.metal_weight * fresnel_f82(cos_hi, self.metal_f0, self.metal_b)
        if self.spec_weight is not None:
            s = schlick_ior_blend(cos_hi, self.spec_eta)[:, None]
            out += self.spec_weight * (self.spec_f0 + (1.0 - self.spec_f0) * s)
        if self.glossy_weight is not None:
            out += self.glossy_weight
        return out

    def _evaluate(self, wi):
        """(f (N, 3) in 1/sr, cos θi (N,), pdf (N,)) at unit directions wi (N, 3)."""
        cos_i = _dot(self.n, wi)
        up = cos_i > 0
        if self.lambert:
            f = np.where(up[:, None], self.albedo / np.pi, 0.0)
            return f, cos_i, np.where(up, cos_i / np.pi, 0.0)
        ci = np.where(up, cos_i, 1.0)
        h = wi + self.wo
        h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-300)
        cos_nh = _dot(self.n, h)
        cos_hi = np.clip(_dot(h, wi), 0.0, 1.0)
        alpha2 = np.where(self.singular, 1.0, self.alpha * self.alpha)
        d = ggx_d(alpha2, cos_nh)
        g2 = ggx_g2(alpha2, self.cos_o, ci)
        lobe = np.where(up & ~self.singular & (cos_nh > 0), d * g2 / (4.0 * self.cos_o * ci), 0.0)
        f = self.albedo / np.pi + self.fresnel(cos_hi) * lobe[:, None]
        f = np.where(up[:, None], f, 0.0)
        pdf_ggx = np.where(
            up & ~self.singular & (cos_nh > 0), reflect_pdf(alpha2, self.cos_o, cos_nh), 0.0
        )
        pdf = self.p_diffuse * np.where(up, cos_i / np.pi, 0.0) + (1.0 - self.p_diffuse) * pdf_ggx
        return f, cos_i, pdf

    def reflectance(self, wi) -> np.ndarray:
        """(N, 3) the BSDF f (1/sr) at unit directions wi (N, 3); zero below the surface."""
        return self._evaluate(wi)[0]

    def eval(self, wi):
        """(f·cos θi (N, 3), pdf (N,)) at unit directions wi (N, 3); zero below the surface."""
        f, cos_i, pdf = self._evaluate(wi)
        return f * np.maximum(cos_i, 0.0)[:, None], pdf

    def sample(self, u):
        """(wi (N, 3), pdf (N,)): directions from uniforms u (N, 3): cosine-weighted for the
        diffuse lobe, GGX visible normals reflected for the GGX lobe (u[:, 2] picks); pdf 0
        where a reflection went below the surface, inf for a mirror's reflection."""
        u = np.asarray(u, np.float64)
        basis = lt.orthonormal_basis(self.n)
        diffuse = lt.cosine_hemisphere(self.n, u[:, :2], basis)
        if self.lambert:
            return diffuse, np.maximum(_dot(self.n, diffuse), 0.0) / np.pi
        e1, e2 = basis
        local = np.stack([_dot(self.wo, e1), _dot(self.wo, e2), self.cos_o], axis=1)
        h = sample_visible_normals(local, np.maximum(self.alpha, 1e-12), u[:, :2])
        h = e1 * h[:, :1] + e2 * h[:, 1:2] + self.n * h[:, 2:]
        h = np.where(self.singular[:, None], self.n, h)
        glossy = 2.0 * _dot(self.wo, h)[:, None] * h - self.wo
        pick_diffuse = u[:, 2] < self.p_diffuse
        wi = np.where(pick_diffuse[:, None], diffuse, glossy)
        _, cos_i, pdf = self._evaluate(wi)
        pdf = np.where(cos_i > 0, pdf, 0.0)
        return wi, np.where(~pick_diffuse & self.singular & (cos_i > 0), np.inf, pdf)
