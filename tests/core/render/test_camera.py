"""core.render.camera: Blender's camera model (the bpy comparison lives in tests/cycles)."""

import numpy as np
import pytest

from core.render.camera import normalized_view, project, ray_grid, view
from core.scene import Camera


def rotation(rx, ry, rz):
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return z @ y @ x


def matrix(r=(0.3, -0.2, 1.1), t=(1.0, -2.0, 0.5), scale=1.0):
    m = np.eye(4)
    m[:3, :3] = rotation(*r) * scale
    m[:3, 3] = t
    return m


def local_point(camera, x, y, z):
    """World point at camera-local (x, y, -z)."""
    r = camera.matrix_world[:3, :3] / np.linalg.norm(camera.matrix_world[:3, :3], axis=0)
    return camera.matrix_world[:3, 3] + r @ np.array([x, y, -z])


def test_horizontal_field_of_view_from_sensor_and_lens():
    cam = Camera(matrix(), lens=50, sensor_width=36, resolution_x=64, resolution_y=48)
    half = 18 / 50  # tan(fov/2) = (sensor/2)/lens
    right = project(cam, [local_point(cam, 3 * half, 0, 3)])[0]
    top = project(cam, [local_point(cam, 0, 3 * half * 48 / 64, 3)])[0]
    assert right[0] == pytest.approx(64) and right[1] == pytest.approx(24) and right[2] == 3
    assert top[0] == pytest.approx(32) and top[1] == pytest.approx(0, abs=1e-12)


def test_auto_fit_uses_sensor_width_on_the_longer_side_and_vertical_fit_sensor_height():
    portrait = Camera(matrix(), lens=35, sensor_width=36, resolution_x=30, resolution_y=60)
    p = project(portrait, [local_point(portrait, 0, 18 / 35, 1)])[0]
    assert p[1] == pytest.approx(0, abs=1e-9)  # the height spans the sensor width
    vertical = Camera(
        matrix(), lens=35, sensor_height=24, sensor_fit="VERTICAL", resolution_x=80, resolution_y=40
    )
    p = project(vertical, [local_point(vertical, 0, -12 / 35, 1)])[0]
    assert p[1] == pytest.approx(40)


def test_shift_moves_the_frame_by_the_fitted_dimension():
    base = dict(matrix_world=matrix(), resolution_x=64, resolution_y=48)
    cam = Camera(**base, shift_x=0.5, shift_y=0.25)
    half = 18 / 50
    # a point at the unshifted right edge is now at the centre column; shift_y moves by
    # 0.25 × the (horizontal, fitted) width
    p = project(cam, [local_point(cam, 2 * half, 0.25 * 2 * 2 * half, 2)])[0]
    assert p[0] == pytest.approx(32) and p[1] == pytest.approx(24)


def test_ortho_scale_pixel_aspect_and_percentage():
    cam = Camera(
        matrix(),
        type="ORTHO",
        ortho_scale=4,
        resolution_x=100,
        resolution_y=50,
        resolution_percentage=50,
        pixel_aspect_x=2,
        pixel_aspect_y=1,
    )
    v = view(cam)
    assert (v.width, v.height) == (50, 25)
    # x ratio 100 > y ratio 25: width spans ortho_scale, height ortho_scale × 25/100
    assert v.right - v.left == pytest.approx(4) and v.top - v.bottom == pytest.approx(1)
    p = project(cam, [local_point(cam, 2, 0.5, 7)])[0]
    assert p == pytest.approx([50, 0, 7])


def test_camera_scale_is_ignored():
    a = Camera(matrix(scale=1.0), resolution_x=20, resolution_y=10)
    b = Camera(matrix(scale=3.0), resolution_x=20, resolution_y=10)
    pts = np.random.default_rng(0).normal(size=(10, 3)) + [0, 0, -5]
    assert np.allclose(project(a, pts), project(b, pts))


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_rays_go_through_projected_points(kind):
    cam = Camera(
        matrix(),
        type=kind,
        lens=28,
        shift_x=0.1,
        shift_y=-0.3,
        resolution_x=40,
        resolution_y=30,
        pixel_aspect_x=1,
        pixel_aspect_y=1.5,
    )
    rng = np.random.default_rng(3)
    pts = np.array(
        [local_point(cam, *rng.uniform(-0.5, 0.5, 2) * z, z) for z in rng.uniform(1, 9, 40)]
    )
    q = project(cam, pts)
    for (x, y, depth), p in zip(q, pts, strict=True):
        ix, iy = int(np.floor(x)), int(np.floor(y))
        grid = ray_grid(cam, ix, iy, 1, 1, offset=(x - ix, y - iy))
        o, d = grid.rays()
        # t along camera rays is the depth along the view axis
        assert o[0] + depth * d[0] == pytest.approx(p, abs=1e-9)


def test_pixel_centres_and_grid_layout():
    cam = Camera(matrix(), resolution_x=4, resolution_y=2)
    full = ray_grid(cam)
    o, d = full.rays()
    tile = ray_grid(cam, 2, 1, 2, 1)  # the bottom-right 2×1 block
    to, td = tile.rays()
    assert np.allclose(td, d.reshape(2, 4, 3)[1, 2:])
    # pixel centres: symmetric about the view axis for the centred camera
    mean = d.mean(axis=0)
    assert np.allclose(mean / np.linalg.norm(mean), view(cam).forward)
    assert np.allclose(normalized_view(cam, [o[0] + d[0] * 5])[0, :2], [1 / 8, 3 / 4])
