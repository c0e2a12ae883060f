"""A frame of a scene: camera and lens rays, sampling, lights × BSDF, one tile, and the
scheduler (``schedule``), whose names are this package's: ``core.render.render(scene,
settings)`` renders a frame, ``core.render.RenderJob`` renders it step by step."""

from .schedule import (
    RenderCancelled,
    RenderJob,
    place,
    prepare_backend,
    region_tiles,
    render,
    tile_spheres,
    tiles,
)

__all__ = [
    "RenderCancelled",
    "RenderJob",
    "place",
    "prepare_backend",
    "region_tiles",
    "render",
    "tile_spheres",
    "tiles",
]
