"""Analytic Spheres core: exact ray tracing of spheres with numpy. Never imports bpy.

The public API; everything else is importable from its module (``core.render.render_tile``, ...).
"""

from .backends.analytic import AnalyticBackend
from .backends.hits import Hits
from .frame import Frame
from .render.schedule import RenderCancelled, render
from .scene import (
    AreaLight,
    Camera,
    Ellipsoids,
    PointLight,
    RenderSettings,
    Scene,
    Spheres,
    SpotLight,
    SunLight,
    World,
)
from .trace.intersect import intersect_spheres, occluded_spheres

__all__ = [
    "AnalyticBackend",
    "AreaLight",
    "Camera",
    "Ellipsoids",
    "Frame",
    "Hits",
    "PointLight",
    "RenderCancelled",
    "RenderSettings",
    "Scene",
    "Spheres",
    "SpotLight",
    "SunLight",
    "World",
    "intersect_spheres",
    "occluded_spheres",
    "render",
]
