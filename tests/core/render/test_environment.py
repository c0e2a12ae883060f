"""The environment map (core.render.environment): Cycles' equirectangular convention, bilinear
REPEAT lookup, the Mapping matrix, and its importance sampling (normalised, consistent, matching
its histogram)."""

import numpy as np
import pytest

from core.render.environment import (
    EnvironmentMap,
    bilinear,
    environment_map,
    texture_planes,
    texture_uv,
    uv_directions,
    world_radiance,
)
from core.scene import World


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def random_texture(h=8, w=16, seed=1):
    return np.random.default_rng(seed).uniform(0.0, 2.0, (h, w, 3)).astype(np.float32)


def test_known_directions_land_where_cycles_puts_them():
    d = np.array([[-1.0, 0, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    u, v = texture_uv(d)
    np.testing.assert_allclose(u[:4], [0.0, 0.25, 0.5, 0.75], atol=1e-12)
    np.testing.assert_allclose(v, [0.5, 0.5, 0.5, 0.5, 1.0, 0.0], atol=1e-12)
    rng = np.random.default_rng(0)
    t = rng.normal(size=(100, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    np.testing.assert_allclose(uv_directions(*texture_uv(t)), t, atol=1e-12)


def test_texel_centres_return_their_texel_rows_from_the_top():
    texture = random_texture()
    h, w = texture.shape[:2]
    row, col = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    u = (col.ravel() + 0.5) / w
    v = 1.0 - (row.ravel() + 0.5) / h  # row 0 is the top: v near 1
    got = world_radiance(World(texture=texture, strength=2.0), uv_directions(u, v))
    np.testing.assert_allclose(got, 2.0 * texture.reshape(-1, 3), rtol=1e-6)


def test_bilinear_blends_neighbours_and_wraps_around():
    texture = random_texture()
    h, w = texture.shape[:2]
    halfway = bilinear(
        texture_planes(texture), h, w, np.array([2.0 / w]), np.array([1.0 - 3.5 / h])
    )
    np.testing.assert_allclose(halfway[0], (texture[3, 1] + texture[3, 2]) / 2, rtol=1e-6)
    seam = bilinear(
        texture_planes(texture), h, w, np.array([0.0]), np.array([1.0 - 3.5 / h])
    )  # u = 0: both edges
    np.testing.assert_allclose(seam[0], (texture[3, 0] + texture[3, w - 1]) / 2, rtol=1e-6)
    pole = bilinear(
        texture_planes(texture), h, w, np.array([0.5 / w]), np.array([1.0])
    )  # REPEAT: top meets bottom
    np.testing.assert_allclose(pole[0], (texture[0, 0] + texture[h - 1, 0]) / 2, rtol=1e-6)


def test_the_mapping_matrix_turns_world_directions_into_texture_directions():
    texture = random_texture()
    m = rotation_z(0.7) @ rotation_x(0.3)
    rng = np.random.default_rng(2)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    turned = world_radiance(World(texture=texture, texture_matrix=m), d)
    plain = world_radiance(World(texture=texture), d @ m.T)
    np.testing.assert_allclose(turned, plain, rtol=1e-6)


def test_uniform_worlds_have_no_map_and_textured_worlds_share_one():
    assert environment_map(World()) is None
    world = World(texture=random_texture())
    assert environment_map(world) is environment_map(world)
    np.testing.assert_allclose(
        world_radiance(World((1, 2, 3), 2.0), np.ones((2, 3))), [[2, 4, 6]] * 2
    )


def sphere_quadrature(n_phi=800, n_z=400):
    """(directions (K, 3), solid angle per direction (K,)): midpoints of a (φ, z) grid."""
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    z = -1 + (np.arange(n_z) + 0.5) * 2 / n_z
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - zz**2)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), zz], axis=-1).reshape(-1, 3)
    return d, np.full(len(d), 4 * np.pi / (n_phi * n_z))


MATRICES = {
    "identity": np.eye(3),
    "rotated": rotation_z(1.1) @ rotation_x(-0.4),
    "scaled": rotation_x(0.5) @ np.diag([1.0, 2.0, 0.7]),
}


@pytest.mark.parametrize("name", sorted(MATRICES))
def test_pdf_integrates_to_one_over_the_sphere(name):
    env = EnvironmentMap.build(random_texture(16, 32), MATRICES[name])
    d, dw = sphere_quadrature()
    assert abs(np.sum(env.pdf(d) * dw) - 1.0) < 2e-3


@pytest.mark.parametrize("name", sorted(MATRICES))
def test_samples_carry_the_pdf_of_their_direction(name):
    env = EnvironmentMap.build(random_texture(16, 32), MATRICES[name])
    u = np.random.default_rng(4).random((20000, 2))
    d, pdf = env.sample(u)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(env.pdf(d), pdf, rtol=1e-6)
    assert np.all(pdf > 0)


def test_histogram_of_samples_matches_the_pdf():
    texture = random_texture(8, 16, seed=5)
    texture[2, 3] = 40.0  # a bright patch
    env = EnvironmentMap.build(texture, MATRICES["rotated"])
    n = 400000
    d, _ = env.sample(np.random.default_rng(6).random((n, 2)))
    t, _ = env.texture_directions(d)
    u, v = texture_uv(t)
    h, w = texture.shape[:2]
    cell = (
        np.clip(np.floor((1 - v) * h).astype(int), 0, h - 1) * w + np.floor(u * w).astype(int) % w
    )
    counts = np.bincount(cell, minlength=h * w)
    solid = (env.cos_edges[:-1] - env.cos_edges[1:]) * 2 * np.pi / w
    expected = n * (env.density * solid[:, None]).ravel()
    assert abs(expected.sum() - n) < 1e-6 * n
    chi = (counts - expected) / np.sqrt(expected)
    assert np.max(np.abs(chi)) < 5.0


def test_a_black_map_lights_nothing():
    env = EnvironmentMap.build(np.zeros((4, 8, 3), np.float32), np.eye(3))
    assert not env.lights
    _, pdf = env.sample(np.random.default_rng(0).random((10, 2)))
    assert np.all(pdf == 0)


def test_a_frozen_float32_texture_is_kept_so_its_map_stays_cached():
    texture = random_texture()
    texture.setflags(write=False)
    world = World(texture=texture)
    assert world.texture is texture
    again = World(texture=texture, strength=3.0)
    assert environment_map(again) is environment_map(world)
    writable = random_texture()
    copied = World(texture=writable)
    assert copied.texture is not writable and not copied.texture.flags.writeable
    writable[0, 0] = 99.0  # later edits of the caller's array do not leak in
    assert copied.texture[0, 0, 0] != 99.0
