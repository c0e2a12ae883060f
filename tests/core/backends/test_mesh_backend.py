"""The embreex mesh backend (real embreex) against the theory of the inscribed UV sphere mesh."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from core.compare.uvsphere import (
    depth_error_bound,
    inscribed_ratio,
    ray_normal_angle_bound,
    unit_uv_sphere,
    uv_sphere_counts,
    uv_spheres,
)
from core.trace.intersect import intersect_spheres

pytestmark = pytest.mark.embreex

mesh = pytest.importorskip("core.backends.mesh")
pytest.importorskip("embreex")
MeshBackend = mesh.MeshBackend

CENTER = np.array([0.7, -1.3, 2.1])
RADIUS = 1.7


def rays_around_sphere(n, center, radius, seed, spread=1.3):
    """Rays from random points 4-8 radii away towards random points within spread*radius."""
    rng = np.random.default_rng(seed)
    start = rng.normal(size=(n, 3))
    start *= (radius * rng.uniform(4, 8, n) / np.linalg.norm(start, axis=1))[:, None]
    target = rng.uniform(-1, 1, (n, 3)) * spread * radius
    return center + start, (target - start) * rng.uniform(0.2, 3.0, n)[:, None]


def closest_distance(o, d, c):
    """(N,) closest distance of each ray line to the point c."""
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    f = o - c
    return np.linalg.norm(f - np.einsum("ij,ij->i", f, u)[:, None] * u, axis=1)


@pytest.mark.parametrize(("segments", "rings"), [(8, 4), (32, 16), (13, 9)])
def test_mesh_hits_obey_the_inscribed_sphere_theory(segments, rings):
    v, t, _ = uv_spheres(CENTER[None], np.array([RADIUS]), segments, rings)
    backend = MeshBackend(v, t)
    o, d = rays_around_sphere(6000, CENTER, RADIUS, seed=segments)
    hits = backend.nearest(o, d, 0.0, np.inf)
    h_min = RADIUS * inscribed_ratio(segments, rings)
    b = closest_distance(o, d, CENTER)
    tol = 1e-5 * RADIUS  # float32 geometry inside embree, refined in float64

    # Every hit lies between Ball(h_min) and Ball(r), on the plane of the triangle it reports.
    radial = np.linalg.norm(hits.position[hits.hit] - CENTER, axis=1)
    assert radial.min() >= h_min - tol and radial.max() <= RADIUS + tol
    prim = hits.primitive[hits.hit]
    a, bb, c = (v[t[prim, k]] for k in range(3))
    n = np.cross(bb - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, hits.position[hits.hit] - a), 0, atol=tol)
    np.testing.assert_allclose(hits.normal[hits.hit], n, atol=1e-12)  # flat, outward

    # Watertight: rays through Ball(h_min) always hit; rays missing Ball(r) never do.
    inner, outer = b < h_min - tol, b > RADIUS + tol
    assert inner.sum() > 1000 and outer.sum() > 500
    assert hits.hit[inner].all()
    assert not hits.hit[outer].any()

    # Depth error against the exact sphere: 0 <= t_mesh - t_sphere <= bound(b).
    t_sphere, _ = intersect_spheres(o, d, CENTER[None], np.array([RADIUS]))
    length = np.linalg.norm(d, axis=1)
    both = hits.hit & np.isfinite(t_sphere)
    err = (hits.t[both] - t_sphere[both]) * length[both]
    bound = depth_error_bound(b[both], RADIUS, segments, rings)
    assert err.min() >= -tol
    assert (err <= bound + tol).all()
    assert err.max() > 0.3 * np.nanmax(bound[b[both] < h_min])  # the bound is nearly reached

    # Flat normal vs the exact normal of the same ray, for rays through Ball(h_min).
    exact = (o + t_sphere[:, None] * d - CENTER) / RADIUS
    cos = np.einsum("ij,ij->i", hits.normal, exact)[inner]
    assert np.arccos(np.clip(cos, -1, 1)).max() <= ray_normal_angle_bound(segments, rings)


def test_objects_primitives_and_the_nearest_of_two_meshes():
    centers = np.array([[0.0, 0, 0], [0, 0, 3]])
    v, t, sphere = uv_spheres(centers, np.array([1.0, 1.0]), 16, 8)
    backend = MeshBackend(v, t, objects=sphere + 10)
    o = np.array([[0.0, 0.1, -5], [0, 0.1, 8], [0.05, 0, 1.5], [5, 5, 5]])
    d = np.array([[0.0, 0, 1], [0, 0, -1], [0, 0, 1], [1, 0, 0]])
    hits = backend.nearest(o, d)
    assert hits.object.tolist() == [10, 11, 11, -1]
    nt = uv_sphere_counts(16, 8)[1]
    assert hits.primitive[0] < nt <= hits.primitive[1] and hits.primitive[3] == -1
    assert hits.t[3] == np.inf and (hits.position[3] == 0).all()
    assert hits.position[0, 2] == pytest.approx(-1, abs=0.02)
    assert hits.position[1, 2] == pytest.approx(4, abs=0.02)
    assert hits.normal[0, 2] < -0.9 and hits.normal[1, 2] > 0.9
    # Origin between the spheres, t in units of the direction: reaches the second sphere's base.
    assert hits.t[2] == pytest.approx(0.5, abs=0.01)


def test_interval_direction_scaling_and_dtypes():
    v, t, _ = uv_spheres(np.zeros((1, 3)), np.ones(1), 32, 16)
    backend = MeshBackend(v, t)
    o = np.array([[0.01, 0.02, -5.0]] * 4)
    d = np.array([[0.0, 0, 1]] * 4) * np.array([1, 2, 1, 1])[:, None]
    hits = backend.nearest(o, d, t_min=np.array([0, 0, 4.5, 0]), t_max=np.array([9, 9, 9, 3.9]))
    near = hits.t[0]
    assert near == pytest.approx(4.0, abs=1e-2)
    assert hits.t[1] == pytest.approx(near / 2, rel=1e-12)  # scaling d by 2 halves t
    assert hits.t[2] == pytest.approx(6.0, abs=1e-2)  # t_min past the near side: the far side
    assert hits.normal[2, 2] > 0.99  # outward normal of the far side, not flipped to the ray
    assert not hits.hit[3]  # t_max before the surface
    blocked = backend.occluded(o, d, t_min=np.array([0, 0, 4.5, 0]), t_max=np.array([9, 9, 9, 3.9]))
    assert blocked.tolist() == [True, True, True, False]
    h32 = backend.nearest(o.astype(np.float32), d.astype(np.float32))
    assert h32.t.dtype == np.float32 and h32.position.dtype == np.float32
    assert h32.t[0] == pytest.approx(near, rel=1e-6)


def test_occluded_agrees_with_nearest_and_workers_do_not_change_results():
    v, t, _ = uv_spheres(np.array([[0.0, 0, 0], [2, 0, 0]]), np.array([1.0, 0.6]), 24, 12)
    backend = MeshBackend(v, t)
    o, d = rays_around_sphere(40000, np.array([1.0, 0, 0]), 1.5, seed=3)
    t_max = np.random.default_rng(4).uniform(0.1, 1.2, len(o))
    one = backend.nearest(o, d, 0.0, t_max, workers=1)
    two = backend.nearest(o, d, 0.0, t_max, workers=2)
    for name in ("t", "primitive", "object", "position", "normal"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    assert 5000 < one.hit.sum() < 35000
    assert (one.t[one.hit] < t_max[one.hit]).all()
    np.testing.assert_array_equal(backend.occluded(o, d, 0.0, t_max, workers=2), one.hit)


def test_shadow_rays_neither_self_shadow_nor_leak():
    """Lit points of a convex mesh see a point light; points facing away are blocked."""
    for scale in (1e-3, 1.0, 1e4):
        center = np.array([3.0, -2.0, 1.0]) * scale
        v, t, _ = uv_spheres(center[None], np.array([scale]), 32, 16)
        backend = MeshBackend(v, t)
        o, d = rays_around_sphere(4000, center, scale, seed=5)
        hits = backend.nearest(o, d)
        p, n = hits.position[hits.hit], hits.normal[hits.hit]
        light = center + np.array([0.3, 4.0, 2.0]) * scale
        to_light = light - p
        facing = np.einsum("ij,ij->i", n, to_light) / np.linalg.norm(to_light, axis=1)
        origins = mesh.offset_origins(p, n, to_light, scale=scale)
        blocked = backend.occluded(origins, to_light, 0.0, 1.0)
        assert not blocked[facing > 0].any()  # no acne, even at grazing angles
        assert blocked[facing < -1e-3].all()  # no light leaking through the mesh
        # Without the normal offset, the t_min floor alone keeps non-grazing rays clean.
        plain = backend.occluded(p, to_light, 0.0, 1.0)
        assert not plain[facing > 0.05].any()


def test_smooth_shading_interpolates_corner_normals_with_barycentrics():
    v, t = unit_uv_sphere(8, 4)
    corners = np.broadcast_to(np.eye(3), (len(t), 3, 3))  # normal = (b0, b1, b2) normalised
    backend = MeshBackend(v, t, corner_normals=corners)
    o, d = rays_around_sphere(3000, np.zeros(3), 1.0, seed=6, spread=0.6)
    hits = backend.nearest(o, d)
    w = hits.normal[hits.hit] / hits.normal[hits.hit].sum(axis=1, keepdims=True)
    rebuilt = np.einsum("ik,ikj->ij", w, v[t[hits.primitive[hits.hit]]])
    np.testing.assert_allclose(rebuilt, hits.position[hits.hit], atol=1e-6)
    # Radial corner normals (a smooth sphere) come much closer to the exact normal than flat.
    smooth = MeshBackend(v, t, corner_normals=v[t])
    flat = MeshBackend(v, t)
    exact = hits.position[hits.hit] / np.linalg.norm(hits.position[hits.hit], axis=1)[:, None]
    err_s = np.einsum("ij,ij->i", smooth.nearest(o, d).normal[hits.hit], exact)
    err_f = np.einsum("ij,ij->i", flat.nearest(o, d).normal[hits.hit], exact)
    assert np.arccos(np.clip(err_s, -1, 1)).mean() < 0.5 * np.arccos(np.clip(err_f, -1, 1)).mean()


def test_bad_inputs_raise_clear_errors_and_bad_rays_miss():
    v, t = unit_uv_sphere(8, 4)
    with pytest.raises(ValueError, match="triangle 2 has vertex indices"):
        bad = t.copy()
        bad[2, 1] = len(v)
        MeshBackend(v, bad)
    with pytest.raises(ValueError, match=r"triangles must have shape \(T, 3\)"):
        MeshBackend(v, t[:, :2])
    with pytest.raises(ValueError, match="integer"):
        MeshBackend(v, t.astype(float))
    with pytest.raises(ValueError, match="vertex 3 is not finite"):
        bad_v = v.copy()
        bad_v[3, 0] = np.nan
        MeshBackend(bad_v, t)
    with pytest.raises(ValueError, match="objects"):
        MeshBackend(v, t, objects=np.zeros(3, int))
    with pytest.raises(ValueError, match="corner_normals"):
        MeshBackend(v, t, corner_normals=np.zeros((len(t), 3)))
    backend = MeshBackend(v, t)
    with pytest.raises(ValueError, match="directions"):
        backend.nearest(np.zeros((2, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="t_max"):
        backend.occluded(np.zeros((2, 3)), np.ones((2, 3)), 0.0, np.ones(3))
    o = np.array([[0, 0, -5.0], [0, 0, -5], [np.nan, 0, -5], [0, 0, -5]])
    d = np.array([[0, 0, 0.0], [np.inf, 0, 1], [0, 0, 1], [0, 0, 1]])
    hits = backend.nearest(o, d)
    assert hits.hit.tolist() == [False, False, False, True]
    assert backend.occluded(o, d).tolist() == [False, False, False, True]
    empty = MeshBackend(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert not empty.nearest(o, d).hit.any() and not empty.occluded(o, d).any()
    assert len(backend.nearest(np.zeros((0, 3)), np.zeros((0, 3))).t) == 0


def test_from_meshes_numbers_objects_in_order():
    a = unit_uv_sphere(8, 4)
    b = (unit_uv_sphere(8, 4)[0] + [0, 0, 3], unit_uv_sphere(8, 4)[1])
    backend = mesh.MeshBackend.from_meshes([a, b])
    hits = backend.nearest(
        np.array([[0.0, 0.1, 10], [0, 0.1, -10]]), np.array([[0, 0, -1.0], [0, 0, 1]])
    )
    assert hits.object.tolist() == [1, 0]


def test_without_embreex_import_works_and_the_backend_says_what_to_install():
    code = textwrap.dedent(
        """
        import sys
        sys.modules["embreex"] = None  # as if embreex were not installed
        import numpy as np
        import core.backends.mesh as m
        from core.trace.intersect import intersect_spheres
        t, i = intersect_spheres(np.array([[0, 0, -5.0]]), np.array([[0, 0, 1.0]]),
                                 np.zeros((1, 3)), np.ones(1))
        assert i[0] == 0 and abs(t[0] - 4) < 1e-12
        assert not m.embreex_available()
        try:
            m.MeshBackend(np.zeros((3, 3)), np.array([[0, 1, 2]]))
        except m.EmbreexMissingError as exc:
            print(exc)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="."
    )
    message = out.stdout.strip()
    assert message.count("\n") == 0 and message.count(". ") == 0
    assert "pip install embreex==4.4.0.post1" in message
    assert out.stderr == ""


@pytest.mark.parametrize(
    ("center", "light"),
    [((0.0, 0, 0), (3.0, 4, 2)), ((5e3, -2e3, 1e3), (0.0, 0, 0)), ((1e4, 0, 0), (1e4, 1e4, 0))],
)
def test_shadow_rays_traced_from_the_light_do_not_hit_their_own_surface(center, light):
    """As core.render.shading traces point-light shadows: from the light to the lifted point, t in
    (0, 1), lifted by the declared shadow_epsilon x (surface scale + |light|)."""
    center, light = np.array(center), np.array(light)
    v, t, _ = uv_spheres(center[None], np.ones(1), 32, 16)
    backend = MeshBackend(v, t)
    o, d = rays_around_sphere(3000, center, 1.0, seed=8)
    hits = backend.nearest(o, d)
    p, n = hits.position[hits.hit], hits.normal[hits.hit]
    facing = np.einsum("ij,ij->i", n, light - p)
    surf = backend.surface(hits)
    lift = backend.capabilities.shadow_epsilon * (surf.scale[hits.hit] + np.linalg.norm(light))
    end = p + n * lift[:, None]
    blocked = backend.occluded(np.broadcast_to(light, end.shape), end - light, 0.0, 1.0)
    assert (facing > 0).sum() > 500 and (facing < 0).sum() > 500
    assert not blocked[facing > 0].any()
    # No leaks: every segment that passes through Ball(h_min) must be blocked (watertight mesh).
    h_min = inscribed_ratio(32, 16) * (1 - 1e-5)
    _, through = intersect_spheres(
        np.broadcast_to(light, end.shape), end - light, center[None], np.array([h_min]), 0.0, 1.0
    )
    assert (through >= 0).sum() > 300
    assert blocked[through >= 0].all()


def test_instance_mesh_places_copies_and_keeps_normals_outward():
    v, t = unit_uv_sphere(8, 4)
    rot = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    m = np.stack([np.eye(4)] * 3)
    m[1, :3, :3] = rot * 2.0
    m[1, :3, 3] = [5, 0, 0]
    m[2, :3, :3] = np.diag([-1.0, 1.0, 0.5])  # mirrored and squashed
    m[2, :3, 3] = [0, 0, -4]
    wv, wt, inst, wn = mesh.instance_mesh(v, t, m, corner_normals=v[t])
    nv, nt = len(v), len(t)
    assert wv.shape == (3 * nv, 3) and wt.shape == (3 * nt, 3) and wn.shape == (3 * nt, 3, 3)
    np.testing.assert_array_equal(inst, np.repeat([0, 1, 2], nt))
    np.testing.assert_allclose(wv[nv : 2 * nv], 2 * v @ rot.T + [5, 0, 0])
    for k in range(3):
        tri = wt[k * nt : (k + 1) * nt]
        a, b, c = (wv[tri[:, i]] for i in range(3))
        centre = wv[k * nv : (k + 1) * nv].mean(axis=0)
        outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre)
        assert (outward > 0).all(), k
        corner_pos = wv[tri] - centre
        assert (np.einsum("tcj,tcj->tc", wn[k * nt : (k + 1) * nt], corner_pos) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(wn, axis=-1), 1.0)
    # The inverse transpose: on the squashed copy, normals tilt towards the squashed axis.
    squashed = wn[2 * nt :]
    p = wv[wt[2 * nt :]] - [0, 0, -4]
    gradient = p * np.array([1.0, 1.0, 4.0])  # implicit x^2 + y^2 + 4 z^2 = 1
    gradient /= np.linalg.norm(gradient, axis=-1, keepdims=True)
    np.testing.assert_allclose(squashed, gradient, atol=1e-12)
    with pytest.raises(ValueError, match="singular"):
        mesh.instance_mesh(v, t, np.diag([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="matrices"):
        mesh.instance_mesh(v, t, np.eye(3))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
def test_unlifted_shadow_rays_skip_their_own_surface(scale):
    """Shadow rays starting exactly on the surface (no lift), at any angle, both directions."""
    center = np.array([3.0, -2.0, 1.0]) * scale
    v, t, _ = uv_spheres(center[None], np.array([scale]), 32, 16)
    ground = np.array([[-9.0, -9, -1.2], [9, -9, -1.2], [9, 9, -1.2], [-9, 9, -1.2]]) * scale
    ground += center
    backend = MeshBackend(
        np.concatenate([v, ground]), np.concatenate([t, [[0, 1, 2], [0, 2, 3]] + np.int64(len(v))])
    )
    o, d = rays_around_sphere(6000, center, scale, seed=9, spread=4.0)
    hits = backend.nearest(o, d)
    p, n = hits.position[hits.hit], hits.normal[hits.hit]
    light = center + np.array([0.3, 4.0, -1.1]) * scale  # just above the ground: grazing
    to_light = light - p
    facing = np.einsum("ij,ij->i", n, to_light) / np.linalg.norm(to_light, axis=1)
    from_point = backend.occluded(p, to_light, 0.0, 1.0)
    from_light = backend.occluded(np.broadcast_to(light, p.shape), p - light, 0.0, 1.0)
    on_sphere = hits.primitive[hits.hit] < len(t)
    # Lit sphere points see the light; ground points: unless the sphere is in the way.
    blocker = backend.occluded(p + 1e-3 * scale * n, to_light, 0.0, 1.0)  # lifted reference
    assert (facing > 0).sum() > 1000 and (facing[~on_sphere] < 0.1).sum() > 50
    np.testing.assert_array_equal(from_point[facing > 0], blocker[facing > 0])
    np.testing.assert_array_equal(from_light[facing > 0], blocker[facing > 0])
    assert not from_point[(facing > 0) & on_sphere].any()
    # Points facing away are blocked by their own closed surface.
    assert from_point[(facing < -1e-3) & on_sphere].all()


@pytest.mark.parametrize(("scale", "shift"), [(1.0, 0.0), (1.0, 1e3), (1e-3, 5.0)])
def test_grazing_shadow_rays_on_a_tilted_plane_skip_their_own_face(scale, shift):
    """Points on a tilted plane (not representable in float32), rays at elevations 1e-6..0.5 rad.

    Without the own-surface check about a third of these rays re-hit the plane they start on.
    A second, smaller face above the plane must still block the rays that cross it."""
    rng = np.random.default_rng(4)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    plane = np.array([[-9.0, -9, 0], [9, -9, 0], [9, 9, 0], [-9, 9, 0]])
    patch = np.array([[-2.0, -2, 0.05], [2, -2, 0.05], [2, 2, 0.05], [-2, 2, 0.05]])
    world = (np.concatenate([plane, patch]) @ rot.T) * scale + shift
    quads = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    backend = MeshBackend(world, quads)
    n = 20000
    local = np.c_[rng.uniform(-5, 5, (n, 2)), np.zeros(n)]
    elevation = 10 ** rng.uniform(-6, np.log10(0.5), n)
    azimuth = rng.uniform(0, 2 * np.pi, n)
    dl = np.c_[np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation)]
    dl = np.c_[dl, np.sin(elevation)]
    p = (local @ rot.T) * scale + shift
    d = (dl @ rot.T) * scale
    # Where the ray p + s d reaches the patch's height, and whether that is inside the patch.
    s = 0.05 / dl[:, 2]
    at = local[:, :2] + s[:, None] * dl[:, :2]
    inside, clear = (np.abs(at) < 1.95).all(axis=1), ~(np.abs(at) < 2.05).all(axis=1)
    segment_blocked, segment_free = inside & (s < 2.95), clear | (s > 3.05)
    assert segment_blocked.sum() > 500 and segment_free.sum() > 10000
    for blocked in (
        backend.occluded(p, d, 0.0, 3.0),  # from the point to a light
        backend.occluded(p + 3 * d, -d, 0.0, 3.0),  # from the light to the point
    ):
        assert blocked[segment_blocked].all()
        assert not blocked[segment_free].any()
    sun = backend.occluded(p, d, 0.0, np.inf)
    assert sun[inside].all() and not sun[clear].any()
