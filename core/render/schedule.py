"""The render of a frame: a core.scene.Scene → a core.frame.Frame, tile by tile.

``render(scene, settings=None, progress=None, cancel=None, workers=None, executor=None,
backend=None, on_tile=None, store=True, region=None) -> Frame | None`` renders a whole frame;
``RenderJob`` is the same render as a sequence of short ``step()`` calls, for callers that keep
their own loop (the add-on's modal operator, F12, the viewport). ``render`` drives a RenderJob,
so every caller renders the same pixels through the one scheduler.

* Tiles of ``settings.tile_size``² pixels are rendered independently by
  ``core.render.tile.render_tile`` and written into the frame by the thread that rendered them
  (an executor's tiles: by the caller's thread, as they finish); at most 2 × workers
  tiles are in flight, so memory is the frame plus O(tiles in flight × tile pixels).
  ``on_tile`` + ``store=False`` drop the frame too: a 16k × 16k render then needs only the tiles
  in flight (the caller writes each tile out).
* ``workers``: threads over tiles (None: all cores, 1: in the caller's thread). ``executor``:
  any ``concurrent.futures.Executor`` instead (e.g.
  ``dask.distributed.Client(...).get_executor()``); each task gets (scene, settings, tile,
  backend) — a backend that cannot be pickled only works with thread executors; backend None is
  rebuilt in the worker from the scene. Every task carries the whole scene.
* ``region`` (x0, y0, width, height), rows from the top: render only that part (Blender's render
  border); the frame's tile grid is cut to it and the rest of the frame stays background.
* ``RenderJob(..., samples=(start, stop))``: only those samples of the ``settings.samples``
  sequence, the frame holding their mean (the viewport accumulates a frame this way, a few
  samples per job; the weighted mean of the jobs' frames is the whole render's).
* Pixels are identical for any worker count, executor or region: every sample is seeded by its
  global pixel index and the settings' seed, never by the tile or thread.
* Rendered on this machine (no ``executor``), a tile whose work would take longer than
  ``core.render.pieces.SAMPLE_SECONDS`` a sample on threads (``PIECE_SECONDS`` in all in the
  caller's thread) is rendered in pieces of whole rows sized by their measured cost
  (core.render.pieces); a threaded ``step()`` waits at most ``STEP_SECONDS``, so progress and
  cancel respond within a fraction of a second at any resolution and sample count; cheap tiles
  stay whole. An executor's tasks are
  whole tiles (each carries the scene). The first step only builds what all tiles share.
* ``progress(fraction)`` is called (in the caller's thread) after each finished piece, fraction
  (of the pixels) in (0, 1]. ``cancel()`` is polled before pieces are handed out and after
  each step; when it returns True, no further piece starts, unstarted ones are dropped and
  ``RenderCancelled`` is raised once running pieces return (a few at most) — no partial frame
  escapes.
* ``backend``: any core.backends.protocol.Backend (``nearest``, ``occluded``, ``surface``, and the
  optional methods its ``capabilities`` declare). None: the analytic spheres + ellipsoids of the
  scene.
* Culling (analytic backend): the spheres are binned once per frame by their conservative screen
  rectangles (``tile_spheres``), so each tile's camera rays meet only its candidates, and each
  tile's shadow rays only the spheres in the capsule towards the light
  (core.backends.shadow_culling); the intersection code itself is core.trace.intersect /
  core.trace.bundle. Culling changes no pixel (tested).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Executor, ThreadPoolExecutor, wait

import numpy as np

from ..backends.analytic import AnalyticBackend
from ..emitters import scene_with_emitters
from ..frame import Frame
from ..kernels.screen_tiles import tile_lists_compiled
from ..lights import sample_ball
from ..scene import RenderSettings, Scene
from ..trace.binning import bin_boxes, cell_range
from ..trace.threads import default_workers
from .camera import View, ray_grid, screen_bounds, view
from .lens import blur_margin, camera_lens, lens_reach
from .pieces import PieceSizer
from .sampling import filter_support
from .tile import Tile, TileResult, place, render_tile

#: The longest a threaded ``RenderJob.step()`` waits for a piece before it returns (the caller
#: then shows progress and can cancel).
STEP_SECONDS = 0.2


class RenderCancelled(Exception):
    """Raised by ``render`` when ``cancel()`` returned True; the frame is discarded."""


def tiles(width: int, height: int, size: int) -> list[Tile]:
    """Row-major tiles of at most size × size covering the frame."""
    return [
        Tile(x, y, min(size, width - x), min(size, height - y))
        for y in range(0, height, size)
        for x in range(0, width, size)
    ]


def region_tiles(width: int, height: int, size: int, region) -> list[Tile]:
    """The frame's tiles (``tiles``) cut to ``region`` (x0, y0, w, h), rows from the top; a cut
    tile keeps its place in the frame's grid (and so its culling). ValueError when the region
    is not inside the frame."""
    x0, y0, w, h = region
    if w < 1 or h < 1 or x0 < 0 or y0 < 0 or x0 + w > width or y0 + h > height:
        raise ValueError(f"region {tuple(region)} is not inside the {width}x{height} frame")
    x1, y1 = x0 + w, y0 + h
    return [
        Tile(max(t.x0, x0), max(t.y0, y0), cw, ch)
        for t in tiles(width, height, size)
        if (cw := min(t.x0 + t.width, x1) - max(t.x0, x0)) > 0
        and (ch := min(t.y0 + t.height, y1) - max(t.y0, y0)) > 0
    ]


class RenderJob:
    """A frame's render as short steps (see the module docstring for the arguments): the first
    ``step()`` builds what the tiles share; each later one keeps up to 2 × workers pieces of
    tiles in flight and returns once one finished or after ``STEP_SECONDS`` (one piece in the
    caller's thread with workers = 1 and no executor), calling ``on_tile`` and ``progress`` for
    each finished piece; ``fraction`` also counts the samples done of running pieces. ``frame``
    holds the finished pieces (None with store=False). ``finished`` counts the pieces done,
    ``total`` the pieces done, running and waiting (it grows as tiles are cut). Call ``close()``
    when abandoning a job (a finished job closes itself); ``cancel()`` drops the pieces not yet
    started and stops the running ones of this machine's threads after their current sample."""

    def __init__(
        self,
        scene: Scene,
        settings: RenderSettings | None = None,
        *,
        workers=None,
        executor: Executor | None = None,
        backend=None,
        on_tile=None,
        progress=None,
        store: bool = True,
        region=None,
        samples=None,
    ):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene: expected a core.scene.Scene; got {type(scene).__name__}")
        settings = RenderSettings() if settings is None else settings
        if not isinstance(settings, RenderSettings):
            raise ValueError(f"settings: expected a RenderSettings; got {type(settings).__name__}")
        if executor is not None and not isinstance(executor, Executor):
            raise ValueError("executor: expected a concurrent.futures.Executor")
        if not store and on_tile is None:
            raise ValueError("store=False needs on_tile (otherwise nothing is kept)")
        self.sample_range = sample_range(samples, settings.samples)
        self.samples = self.sample_range[1] - self.sample_range[0]
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1; got {self.workers}")
        self.scene, self.settings = scene_with_emitters(scene), settings  # emissive spheres light
        v = self.view = view(scene.camera)
        self.region = (0, 0, v.width, v.height) if region is None else tuple(region)
        if region is None:
            todo = tiles(v.width, v.height, settings.tile_size)
        else:
            todo = region_tiles(v.width, v.height, settings.tile_size, self.region)
        # every pixel of a full frame is written by its tile; a region leaves background around
        self.frame = (
            Frame.allocate(v.width, v.height, settings.passes, filled=region is not None)
            if store
            else None
        )
        self.on_tile, self.progress = on_tile, progress
        self._executor = executor
        if backend is None and executor is None:
            backend = AnalyticBackend.from_scene(scene)  # this thread's or the pool's threads'
        self.backend = backend
        # backend None: each task builds the analytic backend, which is restrictable
        restrictable = backend is None or backend.capabilities.restrictable
        culled = tile_spheres(scene, settings, todo) if restrictable else None
        self.pending = deque(zip(todo, culled or [None] * len(todo), strict=True))
        self.pixels = sum(t.width * t.height for t in todo)
        self.finished = 0
        self.finished_pixels = 0
        # pieces are sized by their work where this job times them: not on an executor's workers
        self._local = executor is None and self.workers == 1
        # a piece: all its samples in one step here; on threads, a cancel waits for one sample
        self.sizer = None
        if executor is None:
            self.sizer = PieceSizer(scene, settings, whole=self._local, samples=self.samples)
        self.seconds = 0.0  # time spent inside step()
        self._window = 2 * self.workers if executor is None else max(2 * self.workers, 8)
        self._running: dict = {}  # future → its PieceProgress (None on an executor)
        self._stop = threading.Event()
        self._pool = None
        self._prepared = executor is not None  # tasks elsewhere rebuild their own backend

    @property
    def done(self) -> bool:
        return not self.pending and not self._running

    @property
    def total(self) -> int:
        """Pieces finished, running and waiting (a waiting tile counts once until it is cut)."""
        return self.finished + len(self._running) + len(self.pending)

    @property
    def fraction(self) -> float:
        """The fraction of the region's pixel samples rendered (finished pieces, and the samples
        done of running ones)."""
        if not self.pixels:
            return 1.0
        running = sum(p.pixels * p.done for p in self._running.values() if p is not None)
        done = self.finished_pixels + running / self.samples
        return min(done / self.pixels, 1.0)

    @property
    def camera_rays(self) -> int:
        """Camera rays traced so far (pixels × samples)."""
        pixels = self.region[2] * self.region[3] * self.fraction
        return int(pixels * self.samples)

    def region_pass(self, key: str):
        """Pass ``key`` of the frame cropped to the region, rows from the top (None: not
        rendered)."""
        x0, y0, width, height = self.region
        image = self.frame.passes.get(key)
        return None if image is None else image[y0 : y0 + height, x0 : x0 + width]

    def step(self) -> bool:
        """Render the next tiles (see the class docstring); True while tiles remain. The first
        step also builds what every tile shares (the kept cube maps)."""
        start = time.perf_counter()
        try:
            if not self._prepared:
                workers = 1 if self._local else self.workers
                prepare_backend(self.backend, self.scene, self.settings, self.view, workers)
                self._prepared = True
            elif self._local:
                if self.pending:
                    tile, spheres = self._next_piece()
                    args = (self.scene, self.settings, tile, self.backend, 1, spheres)
                    kwargs = dict(sample_range=self.sample_range, frame=self.frame)
                    self._deliver(*timed_render_tile(*args, **kwargs))
            else:
                self._fill()
                if self._running:
                    finished, _ = wait(
                        self._running, timeout=STEP_SECONDS, return_when=FIRST_COMPLETED
                    )
                    for future in finished:
                        del self._running[future]
                        self._deliver(*future.result())
        except BaseException:
            self.close()
            raise
        finally:
            self.seconds += time.perf_counter() - start
        if self.done:
            self.close()
        return not self.done

    def cancel(self) -> None:
        """Start no further piece; stop the running ones and drop them. Idempotent."""
        self.pending.clear()
        self.close()

    def close(self) -> None:
        """Drop unstarted work, stop the running pieces of this job's threads after their
        current sample and the threads with them. Idempotent."""
        if self._running:
            self._stop.set()  # running pieces raise RenderCancelled before their next sample
        for future in self._running:
            future.cancel()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._running = {}

    def _next_piece(self):
        """(tile, its culled spheres) to render next: the first pending tile, or where that
        is too much work for one step, a piece cut off it (the rest waits first in line)."""
        tile, spheres = self.pending.popleft()
        if self.sizer is not None:
            first, *rest = self.sizer.cut(tile)
            self.pending.extendleft((piece, spheres) for piece in reversed(rest))
            tile = first
        return tile, spheres

    def _fill(self) -> None:
        if self._executor is None and self._pool is None and self.pending:
            self._pool = ThreadPoolExecutor(max_workers=self.workers)
        pool = self._executor or self._pool
        while self.pending and len(self._running) < self._window:
            tile, spheres = self._next_piece()
            args = (self.scene, self.settings, tile, self.backend, 1, spheres)
            kwargs = dict(sample_range=self.sample_range)
            if self._executor is None:  # this job's threads: progress and stop per sample,
                watch = PieceProgress(tile.width * tile.height, self._stop)  # into the frame
                future = pool.submit(
                    timed_render_tile, *args, on_sample=watch, frame=self.frame, **kwargs
                )
                self._running[future] = watch
            else:  # elsewhere: whole tiles, the task as picklable as render_tile
                self._running[pool.submit(timed_render_tile, *args, **kwargs)] = None

    def _deliver(self, result: TileResult, seconds: float) -> None:
        if self.frame is not None and not result.placed:
            place(self.frame, result)
        if self.on_tile is not None:
            self.on_tile(result)
        pixels = result.tile.width * result.tile.height
        if self.sizer is not None:
            self.sizer.timed(pixels, seconds)
        self.finished += 1
        self.finished_pixels += pixels
        if self.progress is not None:
            self.progress(self.fraction)


def sample_range(samples, total: int) -> tuple[int, int]:
    """``RenderJob``'s samples: (start, stop) within the ``total`` samples of the settings (None:
    all of them); ValueError otherwise."""
    if samples is None:
        return 0, total
    try:
        start, stop = (int(x) for x in samples)
    except (TypeError, ValueError):
        raise ValueError(f"samples: expected (start, stop); got {samples!r}") from None
    if not 0 <= start < stop <= total:
        raise ValueError(f"samples {(start, stop)} are not within the {total} samples")
    return start, stop


class PieceProgress:
    """``on_sample`` of a piece rendered on a job's thread: keeps the samples done (read by
    ``RenderJob.fraction``) and raises RenderCancelled once the job's ``stop`` is set."""

    def __init__(self, pixels: int, stop: threading.Event):
        self.pixels, self.done, self._stop = pixels, 0, stop

    def __call__(self, done: int) -> None:
        if self._stop.is_set():
            raise RenderCancelled("render cancelled")
        self.done = done


def timed_render_tile(*args, **kwargs) -> tuple[TileResult, float]:
    """``render_tile(*args, **kwargs)`` and the seconds it took (top-level: executors pickle
    it)."""
    start = time.perf_counter()
    result = render_tile(*args, **kwargs)
    return result, time.perf_counter() - start


def render(
    scene: Scene,
    settings: RenderSettings | None = None,
    progress=None,
    cancel=None,
    workers=None,
    executor: Executor | None = None,
    backend=None,
    on_tile=None,
    store: bool = True,
    region=None,
) -> Frame | None:
    """Render ``scene`` (see the module docstring). Raises RenderCancelled, or ValueError for bad
    arguments. on_tile(TileResult), if given, is called in the caller's thread with every finished
    tile (e.g. to fill a Blender Render Result tile by tile); store=False keeps no frame (returns
    None), so memory is only the tiles in flight, whatever the resolution."""
    job = RenderJob(
        scene,
        settings,
        workers=workers,
        executor=executor,
        backend=backend,
        on_tile=on_tile,
        progress=progress,
        store=store,
        region=region,
    )
    cancelled = (lambda: False) if cancel is None else cancel
    try:
        while not job.done:
            if cancelled():
                job.cancel()
                raise RenderCancelled("render cancelled")
            job.step()
    finally:
        job.close()
    return job.frame


def prepare_backend(backend, scene: Scene, settings: RenderSettings, v: View, workers) -> None:
    """Let a backend that declares ``prepares_frame`` build what every tile will share (the
    analytic backend's kept cube maps: the camera's, and those of the point, spot and area
    lights, whose shadow rays are traced from the light: core.lights.sample_ball; with a
    perspective depth of field, the lens's ball around the camera, where its rays start)."""
    if not backend.capabilities.prepares_frame:
        return
    lights = []
    if settings.shadows and settings.shading == "SHADED":
        lights = [
            ball
            for light in scene.lights
            if light.cast_shadow and (ball := sample_ball(light)) is not None
        ]
    eye = ray_grid(v, 0, 0, 1, 1).origin
    lens = camera_lens(scene.camera)
    if lens is not None and not v.ortho:  # perspective lens rays start within the aperture
        lights.append((v.position, lens_reach(lens)))
    backend.prepare_frame(eye, not v.ortho and lens is None, lights, workers)


def tile_spheres(scene: Scene, settings: RenderSettings, tile_list: list[Tile]):
    """Per tile (as listed by ``tiles``), the sorted indices of the spheres whose silhouette may
    reach the tile's camera rays (conservative screen rectangles, core.render.camera.screen_bounds,
    widened by the pixel filter and, with depth of field, by each sphere's circle of confusion:
    core.render.lens.blur_margin); None when that would not pay (pathologically many pairs)."""
    v = view(scene.camera)
    size = settings.tile_size
    s = scene.spheres
    ntx, nty = -(-v.width // size), -(-v.height // size)
    if len(s) == 0:
        return [np.zeros(0, np.int64)] * len(tile_list)
    x0, x1, y0, y1, everywhere, hidden = screen_bounds(v, s.centers, s.radii)
    lens = camera_lens(scene.camera)
    if lens is not None:  # a defocused sphere's image spreads beyond its silhouette
        blur = blur_margin(v, lens, s.centers, s.radii)
        everywhere = everywhere | (~np.isfinite(blur) & ~hidden)
        blur = np.where(np.isfinite(blur), blur, 0.0)
        x0, x1, y0, y1 = x0 - blur, x1 + blur, y0 - blur, y1 + blur
    # the farthest sub-pixel sample offset of the pixel filter, and then some
    margin = filter_support(settings.filter_type, settings.filter_width) + 1.0
    max_pairs = 8 * len(s) + (1 << 22)
    binned = tile_lists_compiled((x0, x1, y0, y1), everywhere, hidden, margin, v, size, max_pairs)
    if binned is False:  # numpy
        with np.errstate(invalid="ignore"):
            keep = ~hidden & ~everywhere & (x1 >= -margin) & (x0 <= v.width + margin)
            keep &= (y1 >= -margin) & (y0 <= v.height + margin)
        idx = np.flatnonzero(keep)
        tx0, tx1, _ = cell_range(x0[idx] - margin, x1[idx] + margin, 0.0, size, ntx)
        ty0, ty1, _ = cell_range(y0[idx] - margin, y1[idx] + margin, 0.0, size, nty)
        binned = bin_boxes(idx, (tx0, ty0), (tx1, ty1), (ntx, nty), max_pairs=max_pairs)
    if binned is None:
        return None
    members, starts = binned
    always = np.flatnonzero(everywhere)
    result = []
    for t in tile_list:
        k = (t.y0 // size) * ntx + t.x0 // size
        own = members[starts[k] : starts[k + 1]]
        result.append(np.union1d(own, always) if len(always) else own)
    return result
