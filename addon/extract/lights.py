"""core lights from Blender Light datablocks."""

from __future__ import annotations

import numpy as np

from ..core import scene as core_scene
from .errors import ExtractionError


def light_from_blender(light, matrix_world):
    """core light from a bpy Light datablock and its (4, 4) world matrix."""
    common = dict(
        matrix_world=np.array(matrix_world, dtype=np.float64),
        color=tuple(light.color),
        energy=light.energy,
        exposure=getattr(light, "exposure", 0.0),
        cast_shadow=getattr(light, "use_shadow", True),
        normalize=getattr(light, "normalize", True),  # Blender 4.2 has none: always normalized
    )
    # Blender's use_soft_falloff (4.x, 5.0; default on): a disk facing the point, or a sphere
    soft_falloff = getattr(light, "use_soft_falloff", True)
    if light.type == "POINT":
        return core_scene.PointLight(
            radius=light.shadow_soft_size, soft_falloff=soft_falloff, **common
        )
    if light.type == "SUN":
        return core_scene.SunLight(angle=light.angle, **common)
    if light.type == "SPOT":
        return core_scene.SpotLight(
            radius=light.shadow_soft_size,
            soft_falloff=soft_falloff,
            spot_size=light.spot_size,
            spot_blend=light.spot_blend,
            **common,
        )
    if light.type == "AREA":
        return core_scene.AreaLight(
            shape=light.shape,
            size=light.size,
            size_y=light.size_y,
            spread=light.spread,
            **common,
        )
    raise ExtractionError(f"Light type {light.type} is not supported")
