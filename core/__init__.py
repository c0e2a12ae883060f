"""Analytic Spheres core: exact ray tracing of spheres with numpy. Never imports bpy.

The public API; everything else is importable from its module (``core.render.render_tile``, ...).
"""

from .analytic import AnalyticBackend
from .frame import Frame
from .hits import Hits
from .intersect import intersect_spheres, occluded_spheres
from .render import RenderCancelled, render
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
