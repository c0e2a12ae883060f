"""Queries through a frame's kept cube maps run on the workers their caller asked for.

A tile rendered on one of the job's threads passes workers=1 down: its lens rays (nearest)
and a light's shadow rays (occlusion), traced through the compiled cube-map query, must not
start threads of their own (a pool per query, and more threads than cores).
"""

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the numpy path is the only one")

import core.kernels.cubemap_query as query  # noqa: E402
from core.backends.analytic import POINT_MAP_SPHERES, AnalyticBackend  # noqa: E402
from core.scene import Spheres  # noqa: E402


@pytest.mark.parametrize("workers", [1, 2])
def test_queries_near_a_kept_map_take_the_callers_workers(monkeypatch, workers):
    rng = np.random.default_rng(1)
    n = 2 * POINT_MAP_SPHERES
    b = AnalyticBackend(Spheres(rng.uniform(-5, 5, (n, 3)), rng.uniform(0.1, 0.4, n)))
    eye = np.array([0.0, 0.0, 20.0])
    b.prepare_frame(eye, False, [(eye, 0.05)], workers=1)
    o = eye + rng.uniform(-0.02, 0.02, (50_000, 3))  # within the map's reach
    d = np.array([0.0, 0.0, -1.0]) + rng.uniform(-0.3, 0.3, (50_000, 3))
    asked = []
    real = query.run_chunks

    def recording(fn, chunks, count=None):
        asked.append(count)
        return real(fn, chunks, count)

    monkeypatch.setattr(query, "run_chunks", recording)
    hits = b.nearest(o, d, 0.0, np.inf, workers=workers, near=(eye, 0.05))
    blocked = b.occluded(o, d, 0.0, np.inf, workers=workers, near=(eye, 0.05))
    assert hits.hit.any() and blocked.any()
    assert asked == [workers, workers]  # both through the compiled query, on those workers
