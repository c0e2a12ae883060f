"""A render as a sequence of tile steps: the ONE step function the modal operator, the blocking
operator and the render engine all call, so headless tests cover the interactive code."""

from __future__ import annotations

import time
from collections import deque

from .core.analytic import AnalyticBackend
from .core.camera import view
from .core.frame import Frame
from .core.parallel import default_workers
from .core.render import Tile, place, render_tile, tiles
from .core.scene import RenderSettings


def settings_from_props(props, tile_size: int = 64, passes=None) -> RenderSettings:
    """core RenderSettings from the scene's AnalyticSpheresSettings."""
    extra = {} if passes is None else {"passes": tuple(passes)}
    return RenderSettings(
        samples=props.samples,
        shading=props.shading,
        shadows=props.shadows,
        tile_size=tile_size,
        **extra,
    )


class TileJob:
    """Render ``scene`` (core.scene.Scene) tile by tile into ``frame``. Pixels are identical to
    ``core.render.render(scene, settings)`` (every sample is seeded by its global pixel)."""

    def __init__(self, scene, settings: RenderSettings, backend=None, workers=None, region=None):
        """region: (x0, y0, width, height) in px, rows from the top: render only that part of
        the frame (Blender's render border); the rest of ``frame`` stays background."""
        self.scene = scene
        self.settings = settings
        self.backend = AnalyticBackend.from_scene(scene) if backend is None else backend
        self.workers = default_workers() if workers is None else workers
        v = view(scene.camera)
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
        self.pending = deque(
            Tile(x0 + t.x0, y0 + t.y0, t.width, t.height)
            for t in tiles(width, height, settings.tile_size)
        )
        self.total = len(self.pending)
        self.seconds = 0.0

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
        """Render the next tile into the frame; True while tiles remain."""
        if self.pending:
            start = time.perf_counter()
            tile = self.pending.popleft()
            place(self.frame, render_tile(self.scene, self.settings, tile, self.backend,
                                          self.workers))  # fmt: skip
            self.seconds += time.perf_counter() - start
        return bool(self.pending)
