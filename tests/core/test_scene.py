"""core.scene: plain data validated on construction, errors naming the offending item."""

import numpy as np
import pytest

from core.scene import (
    AreaLight,
    Camera,
    Ellipsoids,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SpotLight,
    SunLight,
    World,
)


def test_spheres_defaults_and_copies():
    centers = np.zeros((3, 3))
    s = Spheres(centers, [1, 2, 3])
    centers[0, 0] = 99  # the scene keeps its own copy
    assert s.centers[0, 0] == 0
    assert s.colors.shape == (3, 3) and np.allclose(s.colors, 0.8)
    assert s.pass_index.tolist() == [0, 0, 0] and s.object_id.tolist() == [0, 1, 2]
    assert len(s) == 3 and len(Spheres.empty()) == 0


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Spheres([[0, 0, 0], [1, 1, 1]], [1, -2]), r"spheres.radii\[1\] = -2.0"),
        (lambda: Spheres([[0, 0, 0], [1, np.inf, 1]], [1, 2]), r"spheres.centers\[1, 1\]"),
        (lambda: Spheres([[0, 0]], [1]), r"spheres.centers: expected shape"),
        (lambda: Spheres([[0, 0, 0]], [1, 2]), r"spheres.radii: expected shape \(1,\)"),
        (lambda: Spheres([[0, 0, 0]], [1], colors=[[0, -1, 0]]), r"spheres.colors\[1\]"),
        (lambda: Spheres([[0, 0, 0]], [1], pass_index=[0.5]), r"spheres.pass_index"),
        (lambda: Ellipsoids(np.zeros((1, 3, 4))), r"ellipsoids.matrices\[0\].*singular"),
        (lambda: Ellipsoids([np.diag([1, 1, 1, 2.0])]), r"ellipsoids.matrices\[0\].*last row"),
        (lambda: Camera(type="PANO"), r"camera.type = 'PANO'"),
        (lambda: Camera(lens=0), r"camera.lens = 0.0"),
        (lambda: Camera(resolution_x=0), r"camera.resolution_x = 0"),
        (lambda: Camera(clip_start=5, clip_end=1), r"camera.clip_end = 1.0"),
        (lambda: Camera(matrix_world=np.zeros((4, 4))), r"camera.matrix_world"),
        (lambda: PointLight(energy=-1), r"point_light.energy = -1.0"),
        (lambda: SunLight(angle=4), r"sun_light.angle = 4.0"),
        (lambda: SpotLight(spot_blend=2), r"spot_light.spot_blend = 2.0"),
        (lambda: AreaLight(shape="STAR"), r"area_light.shape = 'STAR'"),
        (lambda: World(color=(1, 1)), r"world.color"),
        (lambda: Scene(Camera(), lights=[Camera()]), r"scene.lights\[0\]: not a light"),
        (lambda: Scene("camera"), r"scene.camera: expected a Camera"),
        (lambda: RenderSettings(samples=0), r"settings.samples = 0"),
        (lambda: RenderSettings(shading="WIRE"), r"settings.shading = 'WIRE'"),
        (lambda: RenderSettings(filter_type="MITCHELL"), r"settings.filter_type = 'MITCHELL'"),
        (lambda: RenderSettings(passes=("depth",)), r"settings.passes"),
    ],
)
def test_bad_input_names_the_item(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_ellipsoids_accept_3x4():
    m = np.array([[[2.0, 0, 0, 1], [0, 1, 0, 2], [0, 0, 3, 3]]])
    e = Ellipsoids(m)
    assert e.matrices.shape == (1, 4, 4) and np.allclose(e.matrices[0, 3], [0, 0, 0, 1])


def test_camera_resolution_percentage_and_light_helpers():
    c = Camera(resolution_x=1921, resolution_y=1081, resolution_percentage=50)
    assert (c.width, c.height) == (960, 540)  # Blender's integer rounding
    m = np.eye(4)
    m[:3, 3] = (1, 2, 3)
    light = SunLight(matrix_world=m, energy=2, exposure=1)
    assert light.power == 4.0
    assert np.allclose(light.position, (1, 2, 3)) and np.allclose(light.direction, (0, 0, -1))
