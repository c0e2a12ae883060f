"""Scale-out: core.render with a Dask distributed executor gives the local run's pixels exactly."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.bpy

distributed = pytest.importorskip("dask.distributed")

from core.render import render  # noqa: E402
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres, SunLight  # noqa: E402


def small_scene(seed: int = 1) -> Scene:
    """60 random spheres in front of a perspective camera, a point light and a sun."""
    rng = np.random.default_rng(seed)
    centers = np.column_stack(
        [rng.uniform(-3, 3, 60), rng.uniform(-2, 2, 60), rng.uniform(-4, 0, 60)]
    )
    camera_matrix = np.eye(4)
    camera_matrix[:3, 3] = (0.0, 0.0, 8.0)
    light = np.eye(4)
    light[:3, 3] = (2.0, 3.0, 6.0)
    return Scene(
        camera=Camera(matrix_world=camera_matrix, lens=35.0, resolution_x=40, resolution_y=30),
        spheres=Spheres(
            centers,
            rng.uniform(0.2, 0.7, 60),
            colors=rng.uniform(0.1, 0.9, (60, 3)),
            pass_index=rng.integers(0, 5, 60),
        ),
        lights=[PointLight(matrix_world=light, energy=800.0), SunLight(energy=1.0)],
    )


def assert_same_frame(a, b):
    for name in ("combined", "depth", "normal", "index_ob", "sphere_id"):
        x, y = getattr(a, name), getattr(b, name)
        assert x is not None and x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), f"{name} differs"


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_dask_local_cluster_gives_identical_pixels(processes):
    scene = small_scene()
    settings = RenderSettings(samples=4, tile_size=8, seed=3)
    local = render(scene, settings, workers=1)
    assert (local.sphere_id >= 0).mean() > 0.2  # the spheres fill a good part of the view
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=processes, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        seen = []
        frame = render(scene, settings, executor=client.get_executor(), progress=seen.append)
        workers_used = len(client.scheduler_info()["workers"])
    assert workers_used == 2
    assert seen[-1] == pytest.approx(1.0) and len(seen) == 20  # 5 × 4 tiles of 8 px
    assert_same_frame(local, frame)
