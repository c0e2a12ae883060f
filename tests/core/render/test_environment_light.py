"""An environment-mapped world as a light and as the background (core.render.world_light,
core.render.environment, core.render.tile): the closed-form irradiance of a sky-and-ground map,
MIS against brute-force quadrature for a BSDF that samples badly and one that is peaked, and the
background of missed camera rays."""

import dataclasses

import numpy as np

from core import lights as lt
from core.backends.analytic import AnalyticBackend
from core.materials import Materials
from core.render import render
from core.render.bsdf import SurfaceBsdf
from core.render.camera import ray_grid, view
from core.render.environment import uv_directions, world_radiance
from core.render.sampling import filter_offsets
from core.render.world_light import lights_surfaces, world_lighting
from core.scene import Camera, RenderSettings, Scene, Spheres, World

SKY = np.array([2.0, 1.0, 0.5])
GROUND = np.array([0.1, 0.2, 0.3])


def sky_and_ground(h=64, w=128):
    texture = np.empty((h, w, 3), np.float32)
    texture[: h // 2] = SKY  # rows from the top: the upper half is the sky
    texture[h // 2 :] = GROUND
    return texture


def empty_backend():
    m = np.eye(4)
    m[:3, 3] = (0, 0, 10)
    return AnalyticBackend.from_scene(Scene(Camera(m), Spheres.empty()))


def lambert_points(normal, n, albedo=(0.8, 0.6, 0.4)):
    normals = np.tile(np.asarray(normal, np.float64) / np.linalg.norm(normal), (n, 1))
    albedo = np.tile(albedo, (n, 1))
    return SurfaceBsdf(Materials.default(), np.zeros(n, np.int64), albedo, normals, normals)


class UniformHemisphere:
    """Lambert's f·cos, sampled uniformly over the hemisphere: a BSDF whose sampling is poor."""

    lambert = False

    def __init__(self, albedo, normals):
        self.albedo, self.n = np.asarray(albedo, float), np.asarray(normals, float)

    def eval(self, wi):
        cos = np.maximum(np.einsum("ij,ij->i", self.n, wi), 0.0)
        return self.albedo * (cos / np.pi)[:, None], np.where(cos > 0, 1 / (2 * np.pi), 0.0)

    def sample(self, u):
        z = u[:, 0]
        r = np.sqrt(np.maximum(0, 1 - z * z))
        phi = 2 * np.pi * u[:, 1]
        e1, e2 = lt.orthonormal_basis(self.n)
        wi = e1 * (r * np.cos(phi))[:, None] + e2 * (r * np.sin(phi))[:, None] + self.n * z[:, None]
        return wi, np.full(len(u), 1 / (2 * np.pi))


class PhongLobe:
    """A peaked glossy BSDF: f·cos = ρ (e+2)/(2π) (r·wi)^e cos θi around the mirror direction r
    of wo, sampled from (e+1)/(2π) (r·wi)^e (directions below the surface carry f = 0)."""

    lambert = False

    def __init__(self, albedo, normals, wo, exponent):
        self.albedo, self.n = np.asarray(albedo, float), np.asarray(normals, float)
        wo = np.asarray(wo, float)
        self.r = 2 * np.einsum("ij,ij->i", self.n, wo)[:, None] * self.n - wo
        self.e = exponent

    def eval(self, wi):
        c = np.maximum(np.einsum("ij,ij->i", self.r, wi), 0.0) ** self.e
        cos = np.maximum(np.einsum("ij,ij->i", self.n, wi), 0.0)
        f = self.albedo * ((self.e + 2) / (2 * np.pi) * c * cos)[:, None]
        return f, (self.e + 1) / (2 * np.pi) * c

    def sample(self, u):
        z = u[:, 0] ** (1 / (self.e + 1))
        r = np.sqrt(np.maximum(0, 1 - z * z))
        phi = 2 * np.pi * u[:, 1]
        e1, e2 = lt.orthonormal_basis(self.r)
        wi = e1 * (r * np.cos(phi))[:, None] + e2 * (r * np.sin(phi))[:, None] + self.r * z[:, None]
        return wi, (self.e + 1) / (2 * np.pi) * z**self.e


def sphere_quadrature(n_phi=1200, n_z=600):
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    z = -1 + (np.arange(n_z) + 0.5) * 2 / n_z
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - zz**2)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), zz], axis=-1).reshape(-1, 3)
    return d, 4 * np.pi / (n_phi * n_z)


def brute_force(world, bsdf_of_one):
    """∫ f·cos · L dω of one point's BSDF by quadrature over the sphere."""
    d, dw = sphere_quadrature()
    f_cos, _ = bsdf_of_one(len(d)).eval(d)
    return (f_cos * world_radiance(world, d)).sum(axis=0) * dw


def estimate(world, bsdf, samples):
    n = len(bsdf.n)
    settings = RenderSettings(world_samples=samples)
    points = np.zeros((n, 3))
    out = world_lighting(
        empty_backend(), world, settings, points, bsdf, np.zeros(n), np.arange(n), workers=1
    )
    return out.mean(axis=0), out.std(axis=0) / np.sqrt(n)


def test_lambert_under_sky_and_ground_converges_to_the_closed_form():
    """A Lambert normal at angle α from the zenith sees the sky over (1 + cos α)/2 of its
    cosine-weighted hemisphere: L = ρ (L_sky (1 + cos α)/2 + L_ground (1 − cos α)/2)."""
    world = World((0, 0, 0), strength=1.5, texture=sky_and_ground())
    for alpha in (0.0, 1.0, 2.0):
        normal = (np.sin(alpha), 0.0, np.cos(alpha))
        bsdf = lambert_points(normal, 3000)
        got, _ = estimate(world, bsdf, 8)
        c = np.cos(alpha)
        expected = bsdf.albedo[0] * 1.5 * (SKY * (1 + c) / 2 + GROUND * (1 - c) / 2)
        np.testing.assert_allclose(got, expected, rtol=0.01, err_msg=f"alpha {alpha}")


def patch_world():
    texture = np.full((32, 64, 3), 0.05, np.float32)
    texture[8:11, 20:24] = (50.0, 30.0, 10.0)
    c, s = np.cos(0.6), np.sin(0.6)
    turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return World((0, 0, 0), strength=2.0, texture=texture, texture_matrix=turn)


def test_mis_is_unbiased_for_a_badly_sampled_bsdf():
    world = patch_world()
    normal = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    albedo = np.array([0.8, 0.6, 0.4])

    def bsdf(n):
        return UniformHemisphere(np.tile(albedo, (n, 1)), np.tile(normal, (n, 1)))

    expected = brute_force(world, bsdf)
    got, err = estimate(world, bsdf(4000), 4)
    assert np.all(np.abs(got - expected) < 4 * err + 1e-3 * expected), (got, expected, err)
    np.testing.assert_allclose(got, expected, rtol=0.02)


def test_mis_is_unbiased_for_a_peaked_glossy_bsdf():
    world = patch_world()
    normal = np.array([0.0, 0.0, 1.0])
    patch = uv_directions(np.array([22 / 64]), np.array([1 - 9.5 / 32]))[0]
    mirror = world.texture_matrix.T @ patch  # the lobe points at the bright patch
    wo = 2 * mirror[2] * normal - mirror
    albedo = np.array([0.9, 0.9, 0.9])

    def bsdf(n):
        return PhongLobe(np.tile(albedo, (n, 1)), np.tile(normal, (n, 1)), np.tile(wo, (n, 1)), 20)

    expected = brute_force(world, bsdf)
    got, err = estimate(world, bsdf(4000), 4)
    assert np.all(np.abs(got - expected) < 4 * err + 1e-3 * expected), (got, expected, err)
    np.testing.assert_allclose(got, expected, rtol=0.03)


def test_a_uniform_world_on_a_non_lambert_bsdf_uses_its_sampling():
    world = World((0.3, 0.4, 0.5), strength=2.0)
    normal = np.array([0.0, 0.6, 0.8])
    bsdf = UniformHemisphere(np.tile([0.5, 0.5, 0.5], (2000, 1)), np.tile(normal, (2000, 1)))
    got, _ = estimate(world, bsdf, 4)
    np.testing.assert_allclose(got, 0.5 * world.color * 2.0, rtol=0.02)


def test_a_textured_world_lights_surfaces_whatever_its_colour():
    world = World((0, 0, 0), texture=sky_and_ground(4, 8))
    assert lights_surfaces(world, RenderSettings(world_samples=1))
    assert not lights_surfaces(world, RenderSettings(world_samples=0))
    black = World((0, 0, 0), texture=np.zeros((4, 8, 3)))
    assert not lights_surfaces(black, RenderSettings(world_samples=1))


def camera(width=24, height=16, ortho=False):
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # looking along +Y
    m[:3, 3] = (0.0, -6.0, 0.5)
    kind = "ORTHO" if ortho else "PERSP"
    return Camera(m, type=kind, resolution_x=width, resolution_y=height, ortho_scale=4.0)


def test_missed_camera_rays_show_the_texture_along_their_direction():
    world = patch_world()
    for ortho in (False, True):
        scene = Scene(
            camera(ortho=ortho), Spheres([[0.0, 0, 0]], [1.0], [[0.8, 0.8, 0.8]]), world=world
        )
        v = view(scene.camera)
        for samples in (1, 4):
            frame = render(scene, RenderSettings(samples=samples, world_samples=2), workers=1)
            miss = frame.sphere_id < 0
            assert miss.sum() > 50
            offsets = filter_offsets(samples, "BLACKMAN_HARRIS", 1.5, 0)
            expected = np.zeros((v.height * v.width, 3))
            for offset in offsets:
                _, d = ray_grid(v, offset=offset).rays()
                expected += world_radiance(world, d)
            expected = (expected / len(offsets)).reshape(v.height, v.width, 3)
            # pixels whose samples all missed the sphere show the filtered texture
            far = miss.copy()
            for axis in (0, 1, 0, 1):
                far &= np.roll(far, 1, axis) & np.roll(far, -1, axis)
            np.testing.assert_allclose(
                frame.combined[..., :3][far], expected[far], rtol=1e-5, atol=1e-7
            )
            assert np.all(frame.combined[..., 3] == 1)


def test_a_transparent_film_hides_the_texture_and_tiles_change_nothing():
    world = dataclasses.replace(patch_world(), film_transparent=True)
    spheres = Spheres([[0.0, 0, 0], [1.2, 0.5, 0.2]], [1.0, 0.5], [[0.8, 0.8, 0.8]] * 2)
    scene = Scene(camera(33, 21), spheres, world=world)
    base = RenderSettings(samples=2, world_samples=3)
    one = render(scene, dataclasses.replace(base, tile_size=64), workers=1)
    empty = one.combined[..., 3] == 0
    assert empty.sum() > 100 and np.all(one.combined[empty] == 0)
    opaque = dataclasses.replace(scene, world=patch_world())
    a = render(opaque, dataclasses.replace(base, tile_size=64), workers=1)
    b = render(opaque, dataclasses.replace(base, tile_size=8), workers=2)
    assert np.array_equal(a.combined, b.combined)
    assert np.all(a.combined[..., :3][a.sphere_id >= 0].max(axis=1) > 0)


def test_rays_through_a_lens_see_the_texture_too():
    """With depth of field, missed rays look the texture up along their own directions: a far
    background barely blurs."""
    world = World((0, 0, 0), texture=sky_and_ground(16, 32) * np.linspace(0.5, 1.5, 32)[:, None])
    spheres = Spheres([[0.0, 0, 0]], [1.0], [[0.8, 0.8, 0.8]])
    sharp = Scene(camera(), spheres, world=world)
    lens = dataclasses.replace(sharp.camera, use_dof=True, focus_distance=6.0, aperture_fstop=2.0)
    settings = RenderSettings(samples=4, world_samples=1)
    a = render(sharp, settings, workers=1)
    b = render(dataclasses.replace(sharp, camera=lens), settings, workers=1)
    far = (a.sphere_id < 0) & (b.sphere_id < 0)
    for axis in (0, 1, 0, 1):
        far &= np.roll(far, 1, axis) & np.roll(far, -1, axis)
    assert far.sum() > 50
    relative = np.abs(b.combined[far][:, :3] / a.combined[far][:, :3] - 1)
    assert np.median(relative) < 1e-3 and relative.max() < 0.05  # the horizon's step blurs
    assert np.ptp(b.combined[..., 0][far]) > 0.1  # the texture, not one colour
