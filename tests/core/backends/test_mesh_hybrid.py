"""Hybrid scenes: analytic spheres and embreex meshes in one image, shadows both ways."""

import numpy as np
import pytest

pytest.importorskip("embreex")

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.backends.combined import CombinedBackend  # noqa: E402
from core.backends.mesh import MeshBackend  # noqa: E402
from core.render import render  # noqa: E402
from core.render.camera import project  # noqa: E402
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres  # noqa: E402

pytestmark = pytest.mark.embreex

LIGHT = np.array([5.0, 0.0, 6.0])
EYE = np.array([0.5, -9.0, 5.0])
SPHERES = Spheres(np.array([[0.0, 0, 1.2], [-2.5, -2.0, 0.5]]), np.array([1.0, 0.5]))


def look_at(eye, target):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(back, right), back, eye
    return m


def plane():
    v = np.array([[-6.0, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def cube(center, half):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return center + half * corners, np.array(tris)


def occluder_point():
    """A point of sphere 1 facing the light and the camera, and a cube halfway between it and
    the light."""
    c, r = SPHERES.centers[1], SPHERES.radii[1]
    to_light = (LIGHT - c) / np.linalg.norm(LIGHT - c)
    to_eye = (EYE - c) / np.linalg.norm(EYE - c)
    n = (to_light + to_eye) / np.linalg.norm(to_light + to_eye)
    top = c + r * n
    return top, cube((top + LIGHT) / 2, 0.3)


def meshes(with_cube):
    parts = [plane()]
    if with_cube:
        parts.append(occluder_point()[1])
    v = np.concatenate([p[0] for p in parts])
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])[:-1]
    t = np.concatenate([p[1] + o for p, o in zip(parts, offsets, strict=True)])
    objects = np.concatenate([np.full(len(p[1]), 10 + i) for i, p in enumerate(parts)])
    return MeshBackend(v, t, objects=objects)


def scene():
    light = np.eye(4)
    light[:3, 3] = LIGHT
    return Scene(
        camera=Camera(matrix_world=look_at(EYE, (0, 0.5, 0.5)), resolution_x=80,
                      resolution_y=60, lens=35),
        spheres=SPHERES,
        lights=[PointLight(matrix_world=light, energy=2000.0)],
    )  # fmt: skip


def test_combined_nearest_and_occluded_are_the_min_and_the_any():
    analytic, mesh = AnalyticBackend(SPHERES), meshes(True)
    both = CombinedBackend(analytic, mesh)
    rng = np.random.default_rng(2)
    o = rng.uniform(-8, 8, (4000, 3)) + [0, 0, 4]
    d = rng.uniform([-3, -3, 0], [3, 3, 3], (4000, 3)) - o  # towards the spheres
    a = analytic.nearest(o, d, 0.0, np.inf)
    m = mesh.nearest(o, d, 0.0, np.inf)
    h = both.nearest(o, d, 0.0, np.inf)
    np.testing.assert_array_equal(h.t, np.minimum(a.t, m.t))
    from_mesh = m.t < a.t
    assert 100 < from_mesh.sum() and 100 < (a.hit & ~from_mesh).sum()
    np.testing.assert_array_equal(h.primitive[from_mesh], m.primitive[from_mesh] + len(analytic))
    np.testing.assert_array_equal(h.object, np.where(from_mesh, m.object, a.object))
    blocked = both.occluded(o, d, 0.0, 1.0)
    np.testing.assert_array_equal(
        blocked, analytic.occluded(o, d, 0.0, 1.0) | mesh.occluded(o, d, 0.0, 1.0)
    )
    surf = both.surface(h)
    assert set(np.unique(surf.object_id[h.hit])) == {0, 1, 10, 11}
    with pytest.raises(ValueError, match="at least one"):
        CombinedBackend()


def test_spheres_shadow_the_mesh_and_the_mesh_shadows_a_sphere():
    sc, settings = scene(), RenderSettings(samples=1, world_samples=0)  # the lamp's shadows
    spheres_on_plane = render(sc, settings, backend=CombinedBackend(AnalyticBackend(SPHERES),
                                                                    meshes(False)))  # fmt: skip
    with_cube = render(
        sc, settings, backend=CombinedBackend(AnalyticBackend(SPHERES), meshes(True))
    )
    plane_only = render(sc, settings, backend=meshes(False))

    def pixel(point):
        x, y, _ = project(sc.camera, point[None])[0]
        return int(y), int(x)

    def brightness(frame, point):
        return frame.combined[pixel(point)][:3].sum()

    # The sphere's shadow on the (mesh) plane: the light's ray through sphere 0's centre.
    c = SPHERES.centers[0]
    s = LIGHT[2] / (LIGHT[2] - c[2])
    shadow = LIGHT + s * (c - LIGHT)
    assert spheres_on_plane.sphere_id[pixel(shadow)] == 10  # the plane is seen there
    assert brightness(plane_only, shadow) > 0.05
    assert brightness(spheres_on_plane, shadow) < 0.01 * brightness(plane_only, shadow)

    # The (mesh) cube's shadow on sphere 1: its point facing the light.
    top, _ = occluder_point()
    assert with_cube.sphere_id[pixel(top)] == 1
    assert brightness(spheres_on_plane, top) > 0.05
    assert brightness(with_cube, top) < 0.01 * brightness(spheres_on_plane, top)
    # The rest of the image is unchanged where the cube's shadow does not fall.
    same = np.abs(with_cube.combined - spheres_on_plane.combined).sum(axis=-1) < 1e-6
    assert same.mean() > 0.9
