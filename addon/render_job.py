"""A render as a sequence of tile steps: the ONE step function the modal operator, the blocking
operator and the render engine all call, so headless tests cover the interactive code."""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .core.analytic import AnalyticBackend
from .core.camera import view
from .core.frame import Frame
from .core.parallel import default_workers
from .core.render import Tile, place, prepare_backend, render_tile, tile_spheres, tiles
from .core.scene import RenderSettings

#: What a scene without Cycles' settings (``scene.cycles``) renders with: Cycles' defaults.
DEFAULT_FILTER_TYPE = "BLACKMAN_HARRIS"
DEFAULT_FILTER_WIDTH = 1.5
DEFAULT_SEED = 0

_MASK32 = 0xFFFFFFFF
_INT_MAX = np.float32(2147483647)  # (float)INT_MAX, as Cycles multiplies it


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _MASK32


def hash_uint2(kx: int, ky: int) -> int:
    """Cycles' ``hash_uint2`` (util/hash.h: Bob Jenkins' lookup3 ``final``) on uint32."""
    a = b = c = (0xDEADBEEF + (2 << 2) + 13) & _MASK32
    b = (b + ky) & _MASK32
    a = (a + kx) & _MASK32
    c ^= b
    c = (c - _rot(b, 14)) & _MASK32
    a ^= c
    a = (a - _rot(c, 11)) & _MASK32
    b ^= a
    b = (b - _rot(a, 25)) & _MASK32
    c ^= b
    c = (c - _rot(b, 16)) & _MASK32
    a ^= c
    a = (a - _rot(c, 4)) & _MASK32
    b ^= a
    b = (b - _rot(a, 14)) & _MASK32
    c ^= b
    c = (c - _rot(b, 24)) & _MASK32
    return c


def cycles_seed(seed: int, animated: bool = False, frame: int = 0, subframe: float = 0.0) -> int:
    """The seed Cycles renders a frame with (intern/cycles/blender/sync.cpp, sync_integrator):
    ``scene.cycles.seed``, or with ``use_animated_seed`` hash_uint2(frame_current, seed), plus
    hash_uint2((int)(subframe * INT_MAX), seed) on a subframe; as an unsigned 32-bit value."""
    if not animated:
        return int(seed)
    value = hash_uint2(frame, seed)
    if subframe != 0.0:
        sub = int(np.float32(subframe) * _INT_MAX)
        value = (value + hash_uint2(sub, seed)) & _MASK32
    return value


def settings_from_scene(scene, tile_size=None, passes=None, props=None) -> RenderSettings:
    """core RenderSettings for a Blender scene: the add-on's settings (``props``, by default
    ``scene.analytic_spheres``; without them the core defaults) for samples, shading and
    shadows, and Cycles' anti-aliasing from ``scene.cycles`` when Cycles is there: the pixel
    filter (pixel_filter_type, filter_width) and the seed of the scene's current frame
    (seed, use_animated_seed); without ``scene.cycles``, Cycles' defaults. Every place that
    renders a Blender scene (operators, the engine, the scripts) builds its settings here.
    tile_size None: the core's default."""
    if props is None:
        props = getattr(scene, "analytic_spheres", None)
    values = {} if tile_size is None else {"tile_size": tile_size}  # None: core's default
    if passes is not None:
        values["passes"] = tuple(passes)
    if props is not None:
        values.update(samples=props.samples, shading=props.shading, shadows=props.shadows)
    cycles = getattr(scene, "cycles", None) if scene is not None else None
    if cycles is None:
        values.update(
            filter_type=DEFAULT_FILTER_TYPE, filter_width=DEFAULT_FILTER_WIDTH, seed=DEFAULT_SEED
        )
    else:
        values.update(
            filter_type=cycles.pixel_filter_type,
            filter_width=float(cycles.filter_width),
            seed=cycles_seed(
                cycles.seed,
                bool(getattr(cycles, "use_animated_seed", False)),
                scene.frame_current,
                float(getattr(scene, "frame_subframe", 0.0)),
            ),
        )
    return RenderSettings(**values)


def settings_from_props(props, tile_size=None, passes=None) -> RenderSettings:
    """core RenderSettings from the scene's AnalyticSpheresSettings: ``settings_from_scene`` of
    the scene that owns them (``props.id_data``), so Cycles' pixel filter and seed apply too."""
    return settings_from_scene(
        getattr(props, "id_data", None), tile_size=tile_size, passes=passes, props=props
    )


class TileJob:
    """Render ``scene`` (core.scene.Scene) tile by tile into ``frame``, a few tiles per ``step``
    (one per worker thread, so the modal operator's steps stay short). Pixels are identical to
    ``core.render.render(scene, settings)``: the same tiles (the frame's grid of
    ``settings.tile_size``, cut to the region), the same per-tile sphere culling and kept cube
    maps for an analytic backend, and every sample seeded by its global pixel."""

    def __init__(self, scene, settings: RenderSettings, backend=None, workers=None, region=None):
        """region: (x0, y0, width, height) in px, rows from the top: render only that part of
        the frame (Blender's render border); the rest of ``frame`` stays background."""
        self.scene = scene
        self.settings = settings
        self.backend = AnalyticBackend.from_scene(scene) if backend is None else backend
        self.workers = default_workers() if workers is None else workers
        v = view(scene.camera)
        self.view = v
        self.frame = Frame.allocate(v.width, v.height, settings.passes)
        x0, y0, width, height = (0, 0, v.width, v.height) if region is None else region
        if (
            width < 1
            or height < 1
            or x0 < 0
            or y0 < 0
            or x0 + width > v.width
            or (y0 + height > v.height)
        ):
            raise ValueError(f"region {region} is not inside the {v.width}x{v.height} frame")
        self.region = (x0, y0, width, height)
        x1, y1 = x0 + width, y0 + height
        inside = [  # the frame's tiles, cut to the region (a cut tile keeps its tile's culling)
            Tile(max(t.x0, x0), max(t.y0, y0), w, h)
            for t in tiles(v.width, v.height, settings.tile_size)
            if (w := min(t.x0 + t.width, x1) - max(t.x0, x0)) > 0
            and (h := min(t.y0 + t.height, y1) - max(t.y0, y0)) > 0
        ]
        analytic = isinstance(self.backend, AnalyticBackend)
        culled = tile_spheres(scene, settings, inside) if analytic else None
        self.pending = deque(zip(inside, culled or [None] * len(inside), strict=True))
        self.total = len(self.pending)
        self.seconds = 0.0
        self._prepared = False
        self._pool = None

    def region_pass(self, name: str):
        """A Frame pass (e.g. "combined") cropped to the region, rows from the top."""
        x0, y0, width, height = self.region
        image = getattr(self.frame, name)
        return None if image is None else image[y0 : y0 + height, x0 : x0 + width]

    @property
    def done(self) -> bool:
        return not self.pending

    @property
    def fraction(self) -> float:
        return 1.0 - len(self.pending) / self.total

    @property
    def camera_rays(self) -> int:
        """Camera rays traced so far (pixels x samples)."""
        finished = self.total - len(self.pending)
        pixels = self.region[2] * self.region[3] * finished / self.total
        return int(pixels * self.settings.samples)

    def step(self) -> bool:
        """Render the next tiles (one per worker, at once) into the frame; True while tiles
        remain. The first step also builds what every tile shares (the kept cube maps)."""
        if self.pending:
            start = time.perf_counter()
            if not self._prepared:
                prepare_backend(self.backend, self.scene, self.settings, self.view, self.workers)
                self._prepared = True
            batch = [self.pending.popleft() for _ in range(min(self.workers, len(self.pending)))]
            if len(batch) == 1:  # the last tiles, or one worker: its threads work inside it
                ((tile, spheres),) = batch
                results = [
                    render_tile(
                        self.scene, self.settings, tile, self.backend, self.workers, spheres
                    )
                ]
            else:
                if self._pool is None:
                    self._pool = ThreadPoolExecutor(max_workers=self.workers)
                results = list(
                    self._pool.map(
                        lambda job: render_tile(
                            self.scene, self.settings, job[0], self.backend, 1, job[1]
                        ),
                        batch,
                    )
                )
            for result in results:
                place(self.frame, result)
            self.seconds += time.perf_counter() - start
        if not self.pending:
            self.close()
        return bool(self.pending)

    def close(self) -> None:
        """Stop the worker threads (a finished job closes itself; call this when abandoning
        one, e.g. on cancel). Idempotent."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
