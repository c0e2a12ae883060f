"""core.lights: sample weights against closed-form irradiance (Cycles' conventions)."""

import numpy as np
import pytest

from core import lights as lt
from core.render.sampling import stratified
from core.scene import AreaLight, PointLight, SpotLight, SunLight

P0 = np.array([[0.0, 0, 0]])
UP = np.array([[0.0, 0, 1]])


def at(position, rotation=None):
    m = np.eye(4)
    if rotation is not None:
        m[:3, :3] = rotation
    m[:3, 3] = position
    return m


def rot_x(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def mean_weight(light, points=P0, normals=UP, n=4096):
    """The irradiance estimate over n stratified samples (per unit color·power)."""
    u = stratified(n, 5)
    k = len(points)
    w = lt.sample(light, np.repeat(points, n, 0), np.repeat(normals, n, 0), np.tile(u, (k, 1)))
    return w.weight.reshape(k, n).mean(axis=1)


def test_point_light_intensity_and_normalize():
    pos = np.array([1.0, 2.0, 3.0])
    d2 = pos @ pos
    cos = 3 / np.sqrt(d2)
    s = lt.sample(PointLight(at(pos)), P0, UP)
    assert s.weight[0] == pytest.approx(cos / (4 * np.pi * d2), rel=1e-12)
    assert np.allclose(s.direction[0], pos / np.sqrt(d2)) and np.allclose(s.position[0], pos)
    raw = lt.sample(PointLight(at(pos), normalize=False), P0, UP)
    assert raw.weight[0] == pytest.approx(4 * s.weight[0])
    below = lt.sample(PointLight(at(-pos)), P0, UP)
    assert below.weight[0] == 0


def test_sphere_light_equals_a_point_light_above_the_horizon():
    pos = np.array([0.5, -0.4, 2.0])
    d2 = pos @ pos
    sphere = PointLight(at(pos), radius=0.6, soft_falloff=False)
    assert mean_weight(sphere)[0] == pytest.approx(2 / np.sqrt(d2) / (4 * np.pi * d2), rel=2e-3)


def test_soft_falloff_disk_on_axis():
    h, r = 2.0, 0.8
    disk = PointLight(at([0, 0, h]), radius=r)
    assert mean_weight(disk)[0] == pytest.approx(1 / (4 * np.pi * (h * h + r * r)), rel=2e-3)


def test_sun_strength_and_angle():
    tilt = 0.7  # the sun's +Z tilted by 0.7 rad from the normal
    for angle in (0.0, 0.4):
        sun = SunLight(at([0, 0, 0], rot_x(tilt)), energy=2.0, angle=angle)
        assert mean_weight(sun)[0] == pytest.approx(np.cos(tilt), rel=2e-3)
    assert lt.radiant_scale(SunLight(energy=2.0, color=(1, 0.5, 0))) == pytest.approx([2, 1, 0])


def test_spot_cone_and_blend():
    spot = SpotLight(at([0, 0, 3], rot_x(0.0)), spot_size=np.radians(60), spot_blend=0.5)
    points = np.array([[0.0, 0, 0], [3 * np.tan(np.radians(25)), 0, 0], [3.0, 0, 0]])
    normals = np.tile([0.0, 0, 1], (3, 1))
    w = lt.sample(spot, points, normals).weight
    point = lt.sample(PointLight(at([0, 0, 3])), points, normals).weight
    cos_half = np.cos(np.radians(30))
    x = (np.cos(np.radians(25)) - cos_half) / ((1 - cos_half) * 0.5)
    assert w[0] == pytest.approx(point[0])  # on the axis: a point light
    assert w[1] == pytest.approx(point[1] * (3 * x * x - 2 * x**3))  # Cycles' smoothstep
    assert w[2] == 0  # 45° is outside the 30° half-cone


def rectangle_irradiance(radiance, a, b, h):
    """Irradiance under the corner of an a × b Lambert rectangle at height h (parallel)."""
    x, y = a / h, b / h
    f = (
        x / np.sqrt(1 + x * x) * np.arctan(y / np.sqrt(1 + x * x))
        + y / np.sqrt(1 + y * y) * np.arctan(x / np.sqrt(1 + y * y))
    ) / (2 * np.pi)
    return np.pi * radiance * f


@pytest.mark.parametrize("shape", ["SQUARE", "RECTANGLE", "DISK", "ELLIPSE"])
def test_area_light_shapes(shape):
    h, size = 1.5, 2.0
    size_y = size if shape == "ELLIPSE" else 1.0  # a round ellipse is the disk
    down = np.eye(3)  # local -Z points down at the shading point
    light = AreaLight(at([0, 0, h], down), shape=shape, size=size, size_y=size_y)
    sy = size_y if shape in ("RECTANGLE", "ELLIPSE") else size
    area = size * sy * (np.pi / 4 if shape in ("DISK", "ELLIPSE") else 1)
    radiance = 1 / (np.pi * area)  # Lambert emitter of unit power (see core.lights)
    if shape in ("SQUARE", "RECTANGLE"):
        expected = 4 * rectangle_irradiance(radiance, size / 2, sy / 2, h)
    else:
        expected = np.pi * radiance * (size / 2) ** 2 / (h * h + (size / 2) ** 2)
    assert mean_weight(light)[0] == pytest.approx(expected, rel=3e-3)
    behind = lt.sample(light, np.array([[0, 0, 2 * h]]), np.array([[0, 0, -1.0]]))
    assert behind.weight[0] == 0  # one-sided


@pytest.mark.parametrize(
    ("shape", "size", "size_y"),
    [("SQUARE", 0.0, 0.25), ("DISK", 0.0, 1.0), ("RECTANGLE", 1.0, 0.0), ("ELLIPSE", 0.0, 1.0)],
)
def test_area_light_of_area_zero_lights_nothing(shape, size, size_y):
    """Cycles leaves such a light out (while one of size 1e-4 lights the scene in full)."""
    light = AreaLight(at([0, 0, 2]), shape=shape, size=size, size_y=size_y)
    assert lt.area_extent(light)[4] == 0 and lt.extent(light) >= 0
    s = lt.sample(light, np.array([[0.0, 0, 0], [1, 1, 0]]), np.array([[0, 0, 1.0], [0, 0, 1]]))
    assert np.all(s.weight == 0) and np.all(np.isfinite(s.direction))
    tiny = AreaLight(at([0, 0, 2]), shape=shape, size=1e-4, size_y=1e-4)
    assert mean_weight(tiny)[0] == pytest.approx(1 / (np.pi * 4), rel=1e-6)  # a Lambert point


def test_area_light_scale_and_spread():
    down = np.eye(3)
    small = AreaLight(at([0, 0, 2], down * 2), size=0.5)  # scaled ×2: a 1 × 1 light
    assert lt.area_extent(small)[4] == pytest.approx(1.0)
    narrow = AreaLight(at([0, 0, 2], down), size=1.0, spread=np.radians(20))
    wide = AreaLight(at([0, 0, 2], down), size=1.0)
    off_axis = np.array([[3.0, 0, 0]])
    assert lt.sample(narrow, off_axis, UP).weight[0] == 0  # outside the soft-box grid
    assert lt.sample(wide, off_axis, UP).weight[0] > 0
