"""Settings on the scene (``scene.analytic_spheres``) and the per-object analytic override."""

import functools

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .extract import OVERRIDE_ITEMS, OVERRIDE_PROPERTY


@functools.cache
def embreex_available() -> bool:
    """Whether the mesh backend can run (embreex importable: bundled wheel or installed).
    Tried once and cached (the panel asks on every redraw); register() tries again."""
    from .core.backends.mesh import embreex_available as available

    return available()


TRACE_MESHES_DEFAULT = embreex_available()  # on when embreex imports at registration


class AnalyticSpheresSettings(bpy.types.PropertyGroup):
    """What the sidebar's Render button and the render engine use."""

    resolution_mode: EnumProperty(
        name="Resolution",
        items=(
            ("SCENE", "Scene", "The scene's resolution and percentage"),
            ("PERCENTAGE", "Percentage", "The scene's resolution at this add-on's percentage"),
        ),
        default="SCENE",
    )
    resolution_percentage: IntProperty(
        name="Percentage", default=50, min=1, max=1000, soft_max=100, subtype="PERCENTAGE"
    )
    # 16 anti-aliasing samples: smooth edges through the pixel filter (as Cycles' renders with
    # 16 samples look), at 16x the one-sample time; there is no path-tracing noise to average
    # out (the only noise is soft shadows and world occlusion), so far fewer samples than
    # Cycles' defaults (1024 viewport, 4096 render, denoised) give a clean image.
    samples: IntProperty(
        name="Samples",
        description="Anti-aliasing samples per pixel, spread by the pixel filter (Cycles' "
        "Filter Type and Width); the depth of field and soft shadows are sampled with them",
        default=16,
        min=1,
        max=4096,
        soft_max=64,
    )
    # 4 shadow rays per sample and soft light: 64 per pixel at 16 samples, a clean penumbra.
    light_samples: IntProperty(
        name="Light Samples",
        description="Shadow rays per sample towards each light with a size (point, spot and "
        "area lights with a radius or size, the sun with an angle): soft shadows",
        default=4,
        min=1,
        max=1024,
        soft_max=64,
    )
    shading: EnumProperty(
        name="Shading",
        items=(
            ("SHADED", "Shaded", "Lambert surfaces lit by the scene's lights"),
            ("NORMAL", "Normal", "World-space normals as colours"),
            ("DEPTH", "Depth", "Distance along the view axis, near = bright"),
            ("INDEX", "Object Index", "A colour per object instance"),
        ),
        default="SHADED",
    )
    shadows: bpy.props.BoolProperty(name="Shadows", default=True)
    world_samples: IntProperty(
        name="World Samples",
        description="Rays per sample gathering the World's light on surfaces, with its "
        "occlusion (0: the World lights nothing; a black World never does). One per sample is "
        "what Cycles takes; more cost a general-path ray each",
        default=1,
        min=0,
        max=1024,
        soft_max=64,
    )
    backend: EnumProperty(
        name="Backend",
        items=(
            ("ANALYTIC", "Analytic", "Exact spheres and ellipsoids"),
            ("MESH", "Mesh (embreex)", "The objects' real triangles through Intel Embree"),
            ("COMPARE", "Compare", "Both, and a per-pixel difference report"),
        ),
        default="ANALYTIC",
    )
    trace_meshes: BoolProperty(
        name="Trace Other Meshes (needs embreex)",
        description="Render the mesh objects that are not spheres (ground, cubes, ...) as "
        "triangles through embreex, in the same image as the analytic spheres",
        default=TRACE_MESHES_DEFAULT,
    )
    tolerance: FloatProperty(
        name="Detection Tolerance",
        description="How far vertices may lie off the fitted sphere, relative to its radius",
        default=1e-4,
        min=1e-7,
        max=0.1,
        precision=6,
    )
    # The last render, shown below the button.
    last_spheres: IntProperty(name="Spheres Found", default=-1)
    last_skipped: IntProperty(name="Objects Skipped", default=0)
    last_skipped_names: StringProperty(name="Skipped")
    last_seconds: FloatProperty(name="Time", default=0.0)
    last_rays_per_second: FloatProperty(name="Rays/s", default=0.0)
    last_meshes_traced: IntProperty(name="Meshes Traced", default=0)
    last_left_out: StringProperty(name="Left Out", description="What the last render left out")
    last_warning: StringProperty(
        name="Warning", description="The last render's warning: no spheres, spheres skipped"
    )
    # The last Compare run (last_compare_spheres < 0: none).
    last_compare_spheres: IntProperty(name="Spheres Compared", default=-1)
    last_compare_note: StringProperty(name="Compare Note")
    last_iou: FloatProperty(name="Silhouette IoU", default=0.0)
    last_analytic_only: IntProperty(name="Analytic-only Pixels", default=0)
    last_mesh_only: IntProperty(name="Mesh-only Pixels", default=0)
    last_depth_p95: FloatProperty(name="Depth Error p95 / r", default=0.0)
    last_depth_max: FloatProperty(name="Depth Error max / r", default=0.0)
    last_normal_p95: FloatProperty(name="Normal Error p95 (deg)", default=0.0)
    last_speed_ratio: FloatProperty(name="Total Time Ratio Mesh / Analytic", default=0.0)


CLASSES = (AnalyticSpheresSettings,)


def register():
    embreex_available.cache_clear()  # e.g. embreex installed since the last registration
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.analytic_spheres = PointerProperty(type=AnalyticSpheresSettings)
    setattr(
        bpy.types.Object,
        OVERRIDE_PROPERTY,
        EnumProperty(
            name="Analytic Sphere",
            description="Whether this object renders as an analytic sphere",
            items=OVERRIDE_ITEMS,
            default="AUTO",
        ),
    )


def unregister():
    delattr(bpy.types.Object, OVERRIDE_PROPERTY)
    del bpy.types.Scene.analytic_spheres
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
