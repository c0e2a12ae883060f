"""SurfaceBsdf: energy, reciprocity, pdfs against sampling, Fresnel limits, mixed batches."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.materials import DIFFUSE, EMISSION, GLOSSY, PRINCIPLED, Materials
from core.render import microfacet as mf
from core.render.bsdf import SurfaceBsdf

UP = np.array([0.0, 0, 1])


def batch(materials, rows, base, mu, count):
    """count points with normal +z, seen from the x-z plane at cos θo = mu."""
    wo = np.array([np.sqrt(1 - mu * mu), 0, mu])
    return SurfaceBsdf(
        materials,
        np.full(count, rows),
        np.tile(base, (count, 1)),
        np.tile(UP, (count, 1)),
        np.tile(wo, (count, 1)),
    )


def stratified_uniforms(side, copies=4):
    """(side²·copies, 3) uniforms: ``copies`` side × side grids of cell centres in u[:, :2], and
    u[:, 2] stratified over all of them in a fixed shuffled order (the lobe choice)."""
    g = (np.arange(side) + 0.5) / side
    u1, u2 = np.meshgrid(g, g, indexing="ij")
    uv = np.tile(np.stack([u1.ravel(), u2.ravel()], axis=1), (copies, 1))
    u3 = (np.random.default_rng(7).permutation(len(uv)) + 0.5) / len(uv)
    return np.column_stack([uv, u3])


def albedo(materials, base, mu, side=300):
    """∫ f·cos dωi estimated as the mean of f·cos/pdf over stratified BSDF samples."""
    u = stratified_uniforms(side)
    b = batch(materials, 1, base, mu, len(u))
    wi, pdf = b.sample(u)
    f, pdf_eval = b.eval(wi)
    ok = pdf > 0
    np.testing.assert_allclose(pdf[ok], pdf_eval[ok], rtol=1e-12)
    return (f[ok] / pdf[ok, None]).sum(axis=0) / len(u)


def table(kind, **row):
    """Two rows: the default diffuse and the material under test."""
    cols = {k: [dict(metallic=0.0, roughness=0.5, distribution=1)[k], v] for k, v in row.items()}
    return Materials(kind=[DIFFUSE, kind], **cols)


def hemisphere_quadrature(order=160):
    """(directions (Q, 3), weights (Q,)) of a Gauss-Legendre rule in (cos θ, φ) over the upper
    hemisphere (weights in steradians)."""
    x, w = np.polynomial.legendre.leggauss(order)
    c, wc = 0.5 * (x + 1), 0.5 * w
    phi, wp = np.pi * (x + 1), np.pi * w
    cc, pp = np.meshgrid(c, phi, indexing="ij")
    s = np.sqrt(1 - cc * cc)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), cc], axis=-1).reshape(-1, 3)
    return d, np.outer(wc, wp).ravel()


def test_lambert_is_exactly_albedo_over_pi():
    rho = np.array([0.2, 0.5, 0.9])
    d, w = hemisphere_quadrature(40)
    b = batch(Materials.default(), 0, rho, 0.4, len(d))
    f, pdf = b.eval(d)
    np.testing.assert_allclose(f, rho * d[:, 2:] / np.pi, rtol=1e-15)
    np.testing.assert_allclose(w @ f, rho, rtol=1e-12)
    assert b.lambert and abs(w @ pdf - 1) < 1e-12


@pytest.mark.parametrize("rough", [0.3, 0.6, 1.0])
@pytest.mark.parametrize("mu", [0.2, 0.6, 1.0])
def test_white_furnace_multiscatter_metal_reflects_everything(rough, mu):
    m = table(PRINCIPLED, metallic=1.0, roughness=rough)
    assert np.all(np.abs(albedo(m, [1.0, 1, 1], mu) - 1) < 3e-3)


@pytest.mark.parametrize("rough", [0.3, 0.7])
def test_single_scatter_ggx_loses_what_the_tables_say(rough):
    """GGX (no compensation) with F = 1 reflects E(r, μ) of the albedo table."""
    from core.render.microfacet_tables import directional_albedo

    m = table(GLOSSY, roughness=rough, distribution=0)
    e = directional_albedo(np.array([rough]), np.array([0.5]))[0]
    assert abs(albedo(m, [1.0, 1, 1], 0.5)[0] - e) < 2e-3


def test_white_principled_dielectric_is_nearly_energy_conserving():
    """A white base under the default specular layer reflects ≈ 1 (the layering weight)."""
    m = table(PRINCIPLED, roughness=0.5)
    assert np.all(np.abs(albedo(m, [1.0, 1, 1], 0.5) - 1) < 0.01)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
    st.floats(0, 2 * np.pi),
    st.sampled_from(["glossy", "metal", "diffuse"]),
)
def test_single_scatter_lobes_are_reciprocal(rough, mu_o, mu_i, phi, which):
    rows = {
        "glossy": table(GLOSSY, roughness=rough, distribution=0),
        "metal": table(PRINCIPLED, metallic=1.0, roughness=rough, distribution=0),
        "diffuse": table(DIFFUSE),
    }
    m = rows[which]
    wo = np.array([[np.sqrt(1 - mu_o**2), 0, mu_o]])
    s = np.sqrt(1 - mu_i**2)
    wi = np.array([[s * np.cos(phi), s * np.sin(phi), mu_i]])
    base = np.array([[0.9, 0.6, 0.3]])
    up = UP[None]
    f1 = SurfaceBsdf(m, [1], base, up, wo).reflectance(wi)
    f2 = SurfaceBsdf(m, [1], base, up, wi).reflectance(wo)
    np.testing.assert_allclose(f1, f2, rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize(
    "material",
    [
        table(PRINCIPLED, metallic=1.0, roughness=0.4),
        table(PRINCIPLED, roughness=0.3),
        table(GLOSSY, roughness=0.6),
        table(DIFFUSE),
    ],
)
def test_pdf_integrates_to_the_kept_samples_and_matches_the_histogram(material):
    mu = 0.5
    d, w = hemisphere_quadrature(200)
    b = batch(material, 1, [0.7, 0.5, 0.3], mu, len(d))
    _, pdf = b.eval(d)
    u = stratified_uniforms(200)
    s = batch(material, 1, [0.7, 0.5, 0.3], mu, len(u))
    wi, spdf = s.sample(u)
    kept = spdf > 0
    assert abs(w @ pdf - kept.mean()) < 2e-3
    # histogram over 8 × 8 cells in (cos θ, φ): sample counts against the pdf's integral
    edges = np.linspace(0, 1, 9), np.linspace(-np.pi, np.pi, 9)
    cell = lambda v: (  # noqa: E731
        np.clip(np.digitize(v[:, 2], edges[0]) - 1, 0, 7) * 8
        + np.clip(np.digitize(np.arctan2(v[:, 1], v[:, 0]), edges[1]) - 1, 0, 7)
    )
    expected = np.bincount(cell(d), weights=w * pdf, minlength=64)
    counts = np.bincount(cell(wi[kept]), minlength=64) / len(u)
    big = expected > 0.01
    np.testing.assert_allclose(counts[big], expected[big], rtol=0.05)


def test_sampled_pdf_is_evals_pdf_and_emission_reflects_nothing():
    m = Materials(
        kind=[DIFFUSE, PRINCIPLED, GLOSSY, EMISSION],
        metallic=[0, 0.5, 0, 0],
        roughness=[0.5, 0.35, 0.25, 0.5],
        emission=[(0, 0, 0), (0, 0, 0), (0, 0, 0), (2, 1, 0.5)],
    )
    rng = np.random.default_rng(3)
    n = 4000
    rows = rng.integers(0, 4, n)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    wo = rng.normal(size=(n, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wo *= np.sign(np.einsum("ij,ij->i", wo, normals))[:, None]
    base = rng.random((n, 3))
    b = SurfaceBsdf(m, rows, base, normals, wo)
    wi, pdf = b.sample(rng.random((n, 3)))
    f, pdf_eval = b.eval(wi)
    np.testing.assert_allclose(pdf, pdf_eval, rtol=1e-12)
    assert np.all(f[rows == EMISSION] == 0)
    np.testing.assert_array_equal(b.emission[rows == EMISSION], [[2, 1, 0.5]] * (rows == 3).sum())
    # one mixed batch evaluates each point as a batch of its own kind would
    for k in range(4):
        one = SurfaceBsdf(m, rows[rows == k], base[rows == k], normals[rows == k], wo[rows == k])
        np.testing.assert_allclose(one.eval(wi[rows == k])[0], f[rows == k], rtol=1e-12)


def test_fresnel_limits():
    f0 = np.array([[1.0, 0.766, 0.336], [0.04, 0.5, 0.95]])
    tint = np.array([[0.8, 0.9, 1.0], [0.6, 1.0, 0.5]])  # curves that stay within [0, 1]
    b = mf.f82_tint_b(f0, tint)
    np.testing.assert_allclose(mf.fresnel_f82(np.ones(2), f0, b), f0)  # normal incidence
    np.testing.assert_allclose(mf.fresnel_f82(np.zeros(2), f0, b), 1.0)  # grazing
    schlick = f0 + (1 - f0) * (6 / 7) ** 5
    np.testing.assert_allclose(mf.fresnel_f82(np.full(2, 1 / 7), f0, b), schlick * tint)
    assert np.all(mf.f82_tint_b(f0, np.ones((2, 3))) == 0)
    eta = np.array([1.33, 1.5, 2.4])
    np.testing.assert_allclose(mf.fresnel_dielectric(np.ones(3), eta), mf.f0_from_ior(eta))
    np.testing.assert_allclose(mf.fresnel_dielectric(np.zeros(3), eta), 1.0)
    np.testing.assert_allclose(mf.ior_from_f0(mf.f0_from_ior(eta)), eta)
    assert np.all(mf.schlick_ior_blend(np.ones(3), eta) < 1e-12)
    # Cycles' fit of the hemispherical average (what its compensation uses) against quadrature
    x, w = np.polynomial.legendre.leggauss(200)
    c, w = 0.5 * (x + 1), 0.5 * w
    for e in eta:
        exact = (2 * c * mf.fresnel_dielectric(c, np.full_like(c, e))) @ w
        assert abs(mf.dielectric_average(e) - exact) < 7e-3
    # F82's average: exact for the unclamped curve
    for k in range(2):
        curve = mf.fresnel_f82(c, np.tile(f0[k], (len(c), 1)), np.tile(b[k], (len(c), 1)))
        np.testing.assert_allclose((2 * c * w) @ curve, mf.f82_average(f0[k], b[k]), atol=1e-9)


@pytest.mark.parametrize("rough, mu", [(0.5, 0.3), (0.8, 0.9), (1.0, 0.5)])
def test_ggx_lobe_against_brute_force_quadrature(rough, mu):
    """The single-scatter GGX Glossy lobe's albedo: a Gauss-Legendre sum of f·cos over the
    hemisphere (no sampling involved) against the visible-normal sampling estimate."""
    m = table(GLOSSY, roughness=rough, distribution=0)
    d, w = hemisphere_quadrature(300)
    f, _ = batch(m, 1, [1.0, 1, 1], mu, len(d)).eval(d)
    assert abs(w @ f[:, 0] - albedo(m, [1.0, 1, 1], mu)[0]) < 2e-3


def test_mirror_lobes_reflect_no_light_and_sample_the_mirror():
    m = table(PRINCIPLED, metallic=1.0, roughness=0.0)
    b = batch(m, 1, [1.0, 1, 1], 0.6, 5)
    wi, pdf = b.sample(stratified_uniforms(1, 5))
    np.testing.assert_allclose(wi, np.tile([-0.8, 0, 0.6], (5, 1)), atol=1e-12)
    assert np.all(np.isinf(pdf)) and np.all(b.eval(wi)[0] == 0)
