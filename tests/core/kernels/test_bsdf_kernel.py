"""The compiled BSDF (core.kernels.bsdf_kernel) against core.render.bsdf.SurfaceBsdf's
reflectance: random normals, view and light directions and materials (Principled with metallic
0, ½ and 1, Glossy; roughness 0 to 1; GGX and MULTI_GGX; Specular IOR Level and IOR below 1;
grazing views; lights below the surface), within 1e-12 of the numpy values."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip(
    "numba", reason="numba is not installed: the numpy path is the only one"
)

from core.kernels import bsdf_tables, loader  # noqa: E402
from core.materials import DIFFUSE, GLOSSY, PRINCIPLED, Materials  # noqa: E402
from core.render.bsdf import SurfaceBsdf  # noqa: E402


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def random_materials(rng, k):
    """k rows: Principled and Glossy, every parameter spread over its range and its edges."""
    kind = rng.choice([PRINCIPLED, PRINCIPLED, GLOSSY], k)
    metallic = rng.choice([0.0, 0.5, 1.0, rng.uniform()], k)
    rough = rng.choice([0.0, 1e-3, 0.02, 1.0], k)
    rough = np.where(rng.uniform(size=k) < 0.5, rng.uniform(size=k), rough)
    ior = np.where(rng.uniform(size=k) < 0.2, rng.uniform(0.5, 1.0, k), rng.uniform(1.0, 3.0, k))
    ior[:2] = (1.0, 1.5)
    level = np.where(rng.uniform(size=k) < 0.5, 0.5, rng.uniform(0.0, 1.5, k))
    level[2] = 0.0
    tint = np.where(rng.uniform(size=(k, 1)) < 0.5, 1.0, rng.uniform(0.0, 1.3, (k, 3)))
    return Materials(
        kind=np.concatenate([[DIFFUSE], kind]),
        metallic=np.concatenate([[0.0], metallic]),
        roughness=np.concatenate([[0.5], rough]),
        ior=np.concatenate([[1.5], ior]),
        specular_ior_level=np.concatenate([[0.5], level]),
        specular_tint=np.concatenate([[[1.0, 1.0, 1.0]], tint]),
        distribution=rng.integers(0, 2, k + 1),
    )


def points(rng, n, grazing=0.1):
    """n normals, view directions on their side (a share of them grazing) and light directions
    (a quarter below the surface)."""
    normal = unit(rng.normal(size=(n, 3)))
    wo = unit(rng.normal(size=(n, 3)))
    wo *= np.sign(np.sum(normal * wo, axis=1))[:, None]
    edge = rng.uniform(size=n) < grazing  # wo within 1e-6 of the tangent plane (or past it)
    tangent = unit(wo - normal * np.sum(normal * wo, axis=1)[:, None])
    wo[edge] = unit(tangent[edge] + normal[edge] * rng.uniform(-1e-9, 1e-6, (edge.sum(), 1)))
    wi = unit(rng.normal(size=(n, 3)))
    wi *= (
        np.where(rng.uniform(size=n) < 0.25, -1.0, 1.0)[:, None]
        * np.sign(np.sum(normal * wi, axis=1))[:, None]
    )
    mirror = rng.uniform(size=n) < 0.1  # along the mirror direction: the lobe's peak
    reflected = 2 * np.sum(normal * wo, axis=1)[:, None] * normal - wo
    wi[mirror] = unit(reflected[mirror])
    return normal, wo, wi


def kernel_reflectance(materials, rows, colors, normal, wo, wi):
    """(N, 3) the kernel's f: ``setup`` and ``f`` per point."""
    kern = loader.kernels().bsdf
    table = bsdf_tables.row_constants(materials)
    e, s = bsdf_tables.albedo_tables()
    out = np.empty((len(rows), 3))
    surface = np.empty(kern.SETUP_COLUMNS)
    each_point(kern.setup, kern.f, surface, table, rows, colors, normal, wo, wi, e, s, out)
    return out


@numba.njit  # not cached: a cached copy would keep an edited kernel's old code
def each_point(setup, f, surface, table, rows, colors, n, wo, wi, e, s, out):
    for i in range(n.shape[0]):
        setup(
            surface, table[rows[i]], colors[i, 0], colors[i, 1], colors[i, 2], n[i, 0], n[i, 1],
            n[i, 2], wo[i, 0], wo[i, 1], wo[i, 2], e, s,
        )  # fmt: skip
        out[i] = f(surface, n[i, 0], n[i, 1], n[i, 2], wi[i, 0], wi[i, 1], wi[i, 2])


@pytest.mark.parametrize("seed", range(6))
def test_kernel_reflectance_equals_the_numpy_bsdf(seed):
    rng = np.random.default_rng(seed)
    materials = random_materials(rng, 40)
    n = 4000
    rows = rng.integers(1, len(materials), n)
    colors = rng.uniform(0.0, 1.0, (n, 3))
    colors[: n // 10] = rng.uniform(-0.2, 1.4, (n // 10, 3))  # outside [0, 1]: clamped
    normal, wo, wi = points(rng, n)
    expected = SurfaceBsdf(materials, rows, colors, normal, wo).reflectance(wi)
    ours = kernel_reflectance(materials, rows, colors, normal, wo, wi)
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=1e-12)
    assert (expected > 0).mean() > 0.5 and (expected == 0).any()


@pytest.mark.parametrize(
    "material",
    [
        dict(kind=PRINCIPLED),  # Blender's default Principled BSDF
        dict(kind=PRINCIPLED, metallic=1.0, roughness=0.3),
        dict(kind=PRINCIPLED, metallic=0.5, roughness=0.7, distribution=0),
        dict(kind=PRINCIPLED, roughness=0.0),  # a mirror: the diffuse base alone
        dict(kind=PRINCIPLED, roughness=1.0, specular_ior_level=0.9, ior=1.33),
        dict(kind=PRINCIPLED, ior=0.7, specular_tint=(1.0, 0.5, 0.2)),
        dict(kind=GLOSSY, roughness=0.2),
        dict(kind=GLOSSY, roughness=0.0),
        dict(kind=GLOSSY, roughness=0.6, distribution=0),
    ],
)
def test_one_material_at_every_point(material):
    """One material row for all points: the numpy BSDF's tile-wide branches (no metal, no
    specular, mirrors only) as the kernel's per-point ones."""
    rng = np.random.default_rng(11)
    material = dict(material)
    kind = material.pop("kind")
    black = kind == GLOSSY and material["roughness"] == 0  # a mirror alone: nothing evaluates
    materials = Materials(kind=[DIFFUSE, kind], **{
        key: [Materials.__dataclass_fields__[key].default, value]
        if key != "specular_tint" else [(1.0, 1.0, 1.0), value]
        for key, value in material.items()
    })  # fmt: skip
    n = 3000
    rows = np.ones(n, np.int64)
    colors = rng.uniform(0.0, 1.0, (n, 3))
    normal, wo, wi = points(rng, n)
    expected = SurfaceBsdf(materials, rows, colors, normal, wo).reflectance(wi)
    ours = kernel_reflectance(materials, rows, colors, normal, wo, wi)
    np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=1e-12)
    assert (expected > 0).any() != black


def test_row_constants_mark_the_kinds():
    materials = Materials(kind=[DIFFUSE, PRINCIPLED, GLOSSY], roughness=[0.5, 0.0, 0.3])
    table = bsdf_tables.row_constants(materials)
    assert table.shape == (3, bsdf_tables.COLUMNS)
    assert list(table[:, bsdf_tables.KIND]) == [0.0, bsdf_tables.PRINCIPLED_ROW, 2.0]
    assert list(table[:, bsdf_tables.SINGULAR]) == [0.0, 1.0, 0.0]
    assert list(table[:, bsdf_tables.SPEC]) == [0.0, 1.0, 0.0]


@numba.njit
def each_sample(setup, sample, surface, table, rows, colors, n, wo, u, e, s, wi, pdf):
    for i in range(n.shape[0]):
        setup(
            surface, table[rows[i]], colors[i, 0], colors[i, 1], colors[i, 2], n[i, 0], n[i, 1],
            n[i, 2], wo[i, 0], wo[i, 1], wo[i, 2], e, s,
        )  # fmt: skip
        wi[i], pdf[i] = sample(surface, n[i, 0], n[i, 1], n[i, 2], u[i, 0], u[i, 1], u[i, 2])


@pytest.mark.parametrize("seed", range(4))
def test_kernel_samples_equal_the_numpy_bsdf(seed):
    """Directions drawn with the same uniforms (the lobe picked by the third) and their pdf,
    with Diffuse rows among them (the world's light samples every hit of a tile with a BSDF)."""
    rng = np.random.default_rng(100 + seed)
    materials = random_materials(rng, 30)
    n = 4000
    rows = rng.integers(0, len(materials), n)  # row 0: Diffuse
    colors = rng.uniform(0.0, 1.0, (n, 3))
    normal, wo, _ = points(rng, n)
    u = rng.uniform(size=(n, 3))
    expected_wi, expected_pdf = SurfaceBsdf(materials, rows, colors, normal, wo).sample(u)
    kern = loader.kernels().bsdf
    table = bsdf_tables.row_constants(materials)
    e, s = bsdf_tables.albedo_tables()
    wi, pdf = np.empty((n, 3)), np.empty(n)
    surface = np.empty(kern.SETUP_COLUMNS)
    each_sample(kern.setup, kern.sample, surface, table, rows, colors, normal, wo, u, e, s, wi, pdf)
    np.testing.assert_allclose(wi, expected_wi, rtol=0, atol=1e-9)
    mirror = np.isinf(expected_pdf)
    assert mirror.any() and (expected_pdf == 0).any() and (expected_pdf > 0).mean() > 0.5
    np.testing.assert_array_equal(np.isinf(pdf), mirror)
    np.testing.assert_allclose(pdf[~mirror], expected_pdf[~mirror], rtol=1e-9, atol=1e-12)
