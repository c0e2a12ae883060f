"""core.backends.ellipsoids: exact ray-ellipsoid hits through the unit-sphere frame."""

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.backends.ellipsoids import intersect_ellipsoids, surface
from core.scene import Ellipsoids, Spheres
from core.trace.intersect import intersect_spheres


def affine(a, b):
    m = np.eye(4)
    m[:3, :3] = a
    m[:3, 3] = b
    return m


def random_rays(rng, n, target=(0, 0, 0), spread=2.0):
    o = rng.normal(size=(n, 3)) * 6
    d = np.asarray(target) + rng.normal(size=(n, 3)) * spread - o
    return o, d * rng.uniform(0.1, 10, (n, 1))  # direction lengths need not be 1


def test_uniform_scale_equals_the_sphere():
    rng = np.random.default_rng(0)
    c, r = np.array([0.3, -0.2, 0.5]), 1.7
    o, d = random_rays(rng, 500)
    t_s, i_s = intersect_spheres(o, d, [c], [r])
    t_e, i_e = intersect_ellipsoids(o, d, affine(np.eye(3) * r, c)[None], 0.0, np.inf)
    assert np.array_equal(i_s, i_e)
    hit = i_s >= 0
    assert 50 < hit.sum() < 500
    assert np.allclose(t_s[hit], t_e[hit], rtol=1e-12)


def test_hits_lie_on_the_surface_with_gradient_normals():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 3)) + np.eye(3) * 2  # scale, shear and rotation
    b = np.array([0.5, 1.0, -0.3])
    m = affine(a, b)[None]
    o, d = random_rays(rng, 400, target=b)
    t, i = intersect_ellipsoids(o, d, m, np.zeros(400), np.full(400, np.inf))
    hit = i >= 0
    assert hit.sum() > 100
    p, n = surface(o, d, t, i, m)
    inv = np.linalg.inv(a)
    local = (p[hit] - b) @ inv.T
    assert np.allclose(np.linalg.norm(local, axis=1), 1, atol=1e-12)
    assert np.allclose(p[hit], o[hit] + t[hit, None] * d[hit], atol=1e-9)
    # the normal is the gradient of |A⁻¹(x - b)|², computed independently by finite differences
    f = lambda x: np.sum(((x - b) @ inv.T) ** 2, axis=1)  # noqa: E731
    h = 1e-6
    grad = np.stack([(f(p[hit] + h * e) - f(p[hit] - h * e)) / (2 * h) for e in np.eye(3)], 1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    assert np.allclose(n[hit], grad, atol=1e-6)
    # rays from outside enter against the normal, rays from inside leave along it
    outside = f(o[hit]) > 1
    assert outside.sum() > 50
    facing = np.einsum("ij,ij->i", n[hit], d[hit])
    assert np.all(facing[outside] < 0) and np.all(facing[~outside] > 0)


def test_inside_interval_and_ties():
    m = np.stack(
        [affine(np.diag([2.0, 1, 0.5]), [0, 0, 0]), affine(np.diag([2.0, 1, 0.5]), [0, 0, 0])]
    )
    o = np.array([[0.0, 0, 0], [-10, 0, 0], [-10, 0, 0], [-10, 5, 0]])
    d = np.array([[1.0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]])
    t, i = intersect_ellipsoids(o, d, m, np.zeros(4), np.array([np.inf, np.inf, 3.0, np.inf]))
    assert t[0] == pytest.approx(2) and i[0] == 0  # from the centre: the far side, index 0 wins
    assert t[1] == pytest.approx(8)
    assert i[2] == -1 and np.isinf(t[2])  # t = 4 is beyond t_max = 3
    assert i[3] == -1


def test_analytic_backend_merges_spheres_and_ellipsoids():
    spheres = Spheres([[0, 0, 0]], [1.0], colors=[[1, 0, 0]], pass_index=[3], object_id=[10])
    ell = Ellipsoids(
        [affine(np.diag([1.0, 1, 3]), [0, 0, 5])],
        colors=[[0, 1, 0]],
        pass_index=[4],
        object_id=[20],
    )
    be = AnalyticBackend(spheres, ell)
    o = np.array([[0, 0, -10.0], [0, 0, 20], [5, 5, 5]])
    d = np.array([[0, 0, 1.0], [0, 0, -1], [0, 0, 1]])
    hits = be.nearest(o, d, np.zeros(3), np.full(3, np.inf))
    assert hits.primitive.tolist() == [0, 1, -1]
    assert hits.object.tolist() == [10, 20, -1]
    assert hits.t[:2] == pytest.approx([9, 12])
    assert np.allclose(hits.normal[:2], [[0, 0, -1], [0, 0, 1]])
    surf = be.surface(hits)
    assert surf.pass_index.tolist() == [3, 4, 0]
    assert np.allclose(surf.color, [[1, 0, 0], [0, 1, 0], [0, 0, 0]])
    blocked = be.occluded(o, d, np.zeros(3), np.array([8.0, 13, np.inf]))
    assert blocked.tolist() == [False, True, False]


def test_bounding_sphere_culling_answers_like_every_pair():
    """Rays meet only the ellipsoids whose bounding spheres their segment reaches; the answers
    are those of testing every ray against every ellipsoid (rays from inside ellipsoids, past
    their tips, with intervals that end inside one, with zero directions, over many steps)."""
    from core.trace.roots import nearest_root

    rng = np.random.default_rng(8)
    k = 12
    mats = []
    for _ in range(k):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a = q @ np.diag(rng.uniform(0.2, 2.5, 3)) @ np.eye(3)
        a[0, 1] += rng.uniform(-0.5, 0.5)  # a shear
        mats.append(affine(a, rng.uniform(-4, 4, 3)))
    mats = np.stack(mats)
    n = 70_000  # more than two steps
    o, d = random_rays(rng, n, spread=4.0)
    o[:2000] = mats[rng.integers(0, k, 2000), :3, 3]  # from the centres: inside
    d[:10] = 0.0
    lo = rng.uniform(0, 0.2, n)
    hi = np.where(rng.random(n) < 0.5, np.inf, rng.uniform(0.3, 2.0, n))
    t, i = intersect_ellipsoids(o, d, mats, lo, hi, workers=2)
    # every pair
    inv = np.linalg.inv(mats[:, :3, :3])
    every = np.full((n, k), np.inf)
    for e in range(k):
        oo = (o - mats[e, :3, 3]) @ inv[e].T
        dd = d @ inv[e].T
        length = np.linalg.norm(dd, axis=1)
        safe = np.where(length > 0, length, 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            every[:, e] = np.where(
                length > 0, nearest_root(oo, dd / safe[:, None], 1.0, safe, lo, hi), np.inf
            )
    j = np.argmin(every, axis=1)
    tj = every[np.arange(n), j]
    expect_i = np.where(np.isfinite(tj), j, -1)
    assert np.array_equal(i, expect_i)
    np.testing.assert_allclose(t[i >= 0], tj[i >= 0], rtol=1e-12)
    assert np.isinf(t[i < 0]).all() and (i[:10] == -1).all()
    assert 0.1 < (i >= 0).mean() < 0.9 and (i[10:2000] >= 0).mean() > 0.2
