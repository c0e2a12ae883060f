"""Blender's render settings → core RenderSettings: the ONE function every place that renders
a Blender scene (the panel, F12, the viewport, the scripts) builds its settings with."""

from __future__ import annotations

from .core.render.sampling import cycles_seed
from .core.scene import RenderSettings

#: What a scene without Cycles' settings (``scene.cycles``) renders with: Cycles' defaults.
DEFAULT_FILTER_TYPE = "BLACKMAN_HARRIS"
DEFAULT_FILTER_WIDTH = 1.5
DEFAULT_SEED = 0


def settings_from_scene(scene, tile_size=None, passes=None, props=None) -> RenderSettings:
    """core RenderSettings for a Blender scene: the add-on's settings (``props``, by default
    ``scene.analytic_spheres``; without them the core defaults) for samples, light samples,
    shading, shadows and world samples, the World's AO distance
    (``world.light_settings.distance``) for the AO pass, and Cycles' anti-aliasing from
    ``scene.cycles`` when Cycles is there: the pixel filter (pixel_filter_type, filter_width)
    and the seed of the scene's current frame (seed, use_animated_seed); without
    ``scene.cycles``, Cycles' defaults. Every place that renders a Blender scene (operators,
    the engine, the scripts) builds its settings here. tile_size None: the core's default."""
    if props is None:
        props = getattr(scene, "analytic_spheres", None)
    values = {} if tile_size is None else {"tile_size": tile_size}  # None: core's default
    if passes is not None:
        values["passes"] = tuple(passes)
    if props is not None:
        values.update(
            samples=props.samples,
            light_samples=props.light_samples,
            shading=props.shading,
            shadows=props.shadows,
            world_samples=props.world_samples,
        )
    world = getattr(scene, "world", None) if scene is not None else None
    if world is not None:
        values["ao_distance"] = float(world.light_settings.distance)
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
