"""core.render.RenderJob steps: tiles cut into pieces sized by their work, steps that return
while pieces run, progress within a piece and a cancel that stops running pieces."""

import time

import numpy as np
import pytest

from core.backends.analytic import AnalyticBackend
from core.render import RenderJob, render
from core.render.pieces import MIN_PIECE_PIXELS, SLACK, PieceSizer, cut_tile
from core.render.schedule import STEP_SECONDS
from core.render.tile import Tile
from core.scene import Camera, PointLight, RenderSettings, Scene, Spheres


def at(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def soft_scene(width=96, height=64):
    """Spheres under a point light with a size (soft shadows: light_samples rays a sample)."""
    rng = np.random.default_rng(3)
    spheres = Spheres(rng.uniform(-2, 2, (40, 3)), rng.uniform(0.2, 0.5, 40), rng.random((40, 3)))
    camera = Camera(at([0.0, 0.0, 8.0]), resolution_x=width, resolution_y=height)
    return Scene(camera, spheres, lights=[PointLight(at([2.0, 3.0, 5.0]), energy=500, radius=0.5)])


@pytest.mark.parametrize("pixels", [1, 7, 16, 100, 384 * 8, 384 * 20, 384 * 384])
def test_cut_tile_covers_the_tile_with_a_first_piece_within_the_budget(pixels):
    tile = Tile(384, 768, 384, 300)
    first, *rest = cut_tile(tile, pixels)
    assert 1 <= first.width * first.height <= max(pixels, 1)
    covered = np.zeros((1200, 1200), int)
    for piece in (first, *rest):
        covered[piece.y0 : piece.y0 + piece.height, piece.x0 : piece.x0 + piece.width] += 1
    assert covered[768:1068, 384:768].min() == 1 and covered.sum() == 384 * 300
    if pixels >= 8 * 384 and pixels < 384 * 300:
        assert first.height % 8 == 0 and first.width == 384  # bands of the camera grid's blocks


def test_many_samples_on_a_small_frame_step_in_bounded_pieces_with_the_same_pixels():
    """A 160x96 frame (one tile) at 32 samples and 16 light samples is several steps in the
    caller's thread, each one piece within the sizer's budget, and gives the pixels of the
    same frame in small tiles."""
    scene = soft_scene(160, 96)
    settings = RenderSettings(samples=32, light_samples=16)
    job = RenderJob(scene, settings, workers=1)
    sizes = []
    job.step()  # builds what the tiles share, renders nothing
    assert job.finished == 0
    while not job.done:
        budget = job.sizer.pixels
        before = job.finished_pixels
        job.step()
        sizes.append(job.finished_pixels - before)
        assert sizes[-1] <= SLACK * max(budget, MIN_PIECE_PIXELS)
    assert len(sizes) > 1 and sum(sizes) == 160 * 96 and job.fraction == 1.0
    reference = render(scene, RenderSettings(samples=32, light_samples=16, tile_size=16), workers=1)
    for name in ("combined", "depth", "normal", "index_ob", "sphere_id"):
        np.testing.assert_array_equal(getattr(job.frame, name), getattr(reference, name))


def test_a_slow_piece_shrinks_the_next_ones_and_a_cheap_tile_stays_whole():
    scene = soft_scene()
    sizer = PieceSizer(scene, RenderSettings(samples=4, light_samples=16), whole=True)
    first = sizer.pixels
    sizer.timed(first, 10.0)  # far slower than guessed
    assert sizer.pixels == MIN_PIECE_PIXELS < first
    cheap = PieceSizer(scene, RenderSettings(samples=1, shadows=False, shading="NORMAL"), False)
    assert cheap.cut(Tile(0, 0, 384, 384)) == [Tile(0, 0, 384, 384)]


class SlowBackend(AnalyticBackend):
    """The analytic backend, a set time slower on every camera grid (each sample's rays)."""

    delay = 0.05

    def nearest_grid(self, *args, **kwargs):
        time.sleep(self.delay)
        return super().nearest_grid(*args, **kwargs)

    def restricted(self, spheres):
        view = super().restricted(spheres)
        view.__class__ = SlowBackend
        return view


def test_threaded_steps_return_while_pieces_run_and_cancel_stops_them():
    """On threads a step returns after STEP_SECONDS even when no piece finished, the fraction
    counts the samples of running pieces, and cancel returns after the running pieces' current
    sample, not their end (64 samples of 0.05 s: at least 3.2 s each)."""
    scene = soft_scene(64, 32)
    backend = SlowBackend.from_scene(scene)
    job = RenderJob(scene, RenderSettings(samples=64), workers=2, backend=backend)
    job.step()
    fractions = []
    for _ in range(4):
        start = time.perf_counter()
        assert job.step()
        assert time.perf_counter() - start < STEP_SECONDS + 1.0
        fractions.append(job.fraction)
    assert job.finished == 0 and 0 < fractions[-1] < 1 and fractions == sorted(fractions)
    start = time.perf_counter()
    job.cancel()
    assert time.perf_counter() - start < 1.0
    assert job.done and job._pool is None and job.finished == 0
