"""Tiles written straight into the frame (core.render.tile.render_tile with ``frame``).

A job's own threads hand each tile the frame: the Lambert kernel then writes the tile's one
sample into the frame's passes (every pixel, misses with their backgrounds), other tiles are
copied in by the thread that rendered them. The frames must equal, bit for bit, those of tiles
rendered on their own and copied in by the caller (an executor's path), and a tile must write
nothing outside itself.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

from core.backends.analytic import AnalyticBackend  # noqa: E402
from core.frame import Frame  # noqa: E402
from core.kernels import lambert_shading as fused  # noqa: E402
from core.render import prepare_backend, render  # noqa: E402
from core.render.camera import view  # noqa: E402
from core.render.tile import Tile, render_tile  # noqa: E402
from core.scene import (  # noqa: E402
    DEFAULT_PASSES,
    Camera,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    World,
)


def at(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def scene(transparent=False, world_color=(0.02, 0.03, 0.04)):
    """200 Lambert spheres (enough for the point light's kept cube map), half the frame empty."""
    rng = np.random.default_rng(3)
    m = 200
    spheres = Spheres(
        rng.uniform(-3, 3, (m, 3)) + (2.5, 0.0, 0.0),
        rng.uniform(0.1, 0.4, m),
        rng.uniform(0.1, 0.9, (m, 3)),
        pass_index=rng.integers(0, 5, m),
        object_id=np.arange(m) * 3 + 1,
    )
    camera = Camera(at(0.0, 0.0, 12.0), lens=30, resolution_x=120, resolution_y=80)
    world = World(world_color, film_transparent=transparent)
    return Scene(camera, spheres, lights=[PointLight(at(4.0, 5.0, 6.0), energy=900.0)], world=world)


def prepared(sc, settings):
    backend = AnalyticBackend.from_scene(sc)
    prepare_backend(backend, sc, settings, view(sc.camera), 1)
    return backend


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("transparent", [False, True])
@pytest.mark.parametrize("passes", [DEFAULT_PASSES, ("combined",)])
def test_frames_equal_the_callers_copies(samples, transparent, passes):
    sc = scene(transparent)
    settings = RenderSettings(samples=samples, passes=passes, tile_size=32)
    assert fused.lambert_shading(sc, settings, prepared(sc, settings)) is not None
    own = render(sc, settings, workers=2)  # the job's threads: into the frame
    with ThreadPoolExecutor(2) as pool:  # an executor: whole tiles, copied in by the caller
        copied = render(sc, settings, executor=pool)
    assert set(own.passes) == set(copied.passes) == set(passes)
    for key in passes:
        assert np.array_equal(own.passes[key], copied.passes[key]), key
    assert (own.combined[..., 3] == 0).any() if transparent else (own.combined[..., 3] == 1).all()


@pytest.mark.parametrize("samples", [1, 4])
def test_a_tile_writes_itself_alone(samples):
    sc = scene()
    settings = RenderSettings(samples=samples, passes=DEFAULT_PASSES)
    backend = prepared(sc, settings)
    v = view(sc.camera)
    frame = Frame.allocate(v.width, v.height, settings.passes, filled=False)
    for image in frame.passes.values():  # what the frame held before: garbage
        image[...] = -7
    tile = Tile(24, 16, 50, 40)  # half on spheres, half on the empty background
    alone = render_tile(sc, settings, tile, backend)
    into = render_tile(sc, settings, tile, backend, frame=frame)
    assert into.placed and not alone.placed
    rows, cols = slice(16, 56), slice(24, 74)
    for key, image in frame.passes.items():
        assert np.array_equal(image[rows, cols], alone.passes[key]), key
        assert np.array_equal(into.passes[key], alone.passes[key]), key
        outside = np.ones(image.shape[:2], bool)
        outside[rows, cols] = False
        assert (image[outside] == -7).all(), key
    hit = alone.sphere_id >= 0
    assert hit.any() and (~hit).any()  # both the kernel's hits and its misses were written
    if samples == 1:  # the kernel's tile: the result's passes are the frame's own pixels
        assert np.shares_memory(into.passes["combined"], frame.passes["combined"])
