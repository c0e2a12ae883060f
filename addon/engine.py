"""The render engine ANALYTIC_SPHERES: F12 stills and animations, passes, viewport "Rendered".

Passes under Blender's own names (so the compositor and multilayer EXR output work): Combined,
Depth, Normal and the object index (``IndexOB`` in Blender 4.x, ``Object Index`` in 5.x), each
registered in ``update_render_passes`` when the view layer enables it. ``gpu`` is imported lazily
in ``view_draw`` only (headless Blender has no GPU context).
"""

import bpy
import numpy as np

from .border import border_region
from .core.frame import BLENDER_PASSES
from .extract import ExtractionError, camera_from_projection, extract
from .hybrid import scene_backend
from .render_job import TileJob, settings_from_scene

INDEX_PASS = "Object Index" if bpy.app.version >= (5, 0, 0) else "IndexOB"
# Blender pass name -> (channels, channel ids, type, the view layer's switch, Frame pass).
PASSES = {
    "Depth": (1, "Z", "VALUE", "use_pass_z", "depth"),
    "Normal": (3, "XYZ", "VECTOR", "use_pass_normal", "normal"),
    INDEX_PASS: (1, "X", "VALUE", "use_pass_object_index", "index_ob"),
}


def enabled_passes(view_layer) -> list[str]:
    """Blender names of the data passes the view layer asks for."""
    return [name for name, spec in PASSES.items() if getattr(view_layer, spec[3])]


class AnalyticSpheresRenderEngine(bpy.types.RenderEngine):
    bl_idname = "ANALYTIC_SPHERES"
    bl_label = "Analytic Spheres"
    bl_use_preview = False
    bl_use_postprocess = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._viewport_pixels = None
        self._viewport_size = (0, 0)

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name in enabled_passes(renderlayer):
            channels, ids, kind, _, _ = PASSES[name]
            self.register_pass(scene, renderlayer, name, channels, ids, kind)

    def render(self, depsgraph):
        scene = depsgraph.scene
        props = scene.analytic_spheres
        view_layer = depsgraph.view_layer
        data_passes = enabled_passes(view_layer)
        frame_passes = ["combined"] + [PASSES[name][4] for name in data_passes]
        try:
            extraction = extract(depsgraph, props.tolerance, camera_object=self.camera_override)
            settings = settings_from_scene(scene, passes=frame_passes)
            # F12 renders the analytic spheres, or their meshes with the Mesh backend (Compare
            # is a panel tool: its second image has no place in a Render Result).
            found = scene_backend(
                extraction, "MESH" if props.backend == "MESH" else "ANALYTIC", props.trace_meshes
            )
            backend = found.backend
            camera = extraction.scene.camera
            if (camera.width, camera.height) != (self.resolution_x, self.resolution_y):
                raise ValueError(
                    f"resolution {camera.width}x{camera.height} differs from Blender's "
                    f"{self.resolution_x}x{self.resolution_y}"
                )
            region = border_region(scene.render, camera.width, camera.height)
            job = TileJob(extraction.scene, settings, backend=backend, region=region)
        except (ExtractionError, ValueError, ImportError) as error:
            self.report({"ERROR"}, str(error))
            return
        try:
            while job.step():
                self.update_progress(job.fraction)
                if self.test_break():
                    return
        except (ValueError, MemoryError) as error:
            self.report({"ERROR"}, f"Render failed: {error}")
            return
        finally:
            job.close()
        self.update_progress(1.0)
        # The Render Result covers the border only (Blender's coordinates are relative to it).
        _, _, width, height = job.region
        result = self.begin_result(0, 0, width, height, layer=view_layer.name)
        if (result.resolution_x, result.resolution_y) != (width, height):
            self.end_result(result, cancel=True)
            self.report({"ERROR"}, "The render border does not match Blender's region")
            return
        layer = result.layers[0]
        for render_pass in layer.passes:
            name = render_pass.name
            attribute = "combined" if name == "Combined" else None
            if name in PASSES:
                attribute = PASSES[name][4]
            elif name in BLENDER_PASSES:
                attribute = BLENDER_PASSES[name][0]
            image = job.region_pass(attribute) if attribute else None
            if image is not None:
                flat = np.ascontiguousarray(image[::-1], dtype=np.float32).reshape(-1)
                render_pass.rect.foreach_set(flat)
        self.end_result(result)
        summary = f"{extraction.primitive_count} spheres"
        if found.traced:
            summary += f", {found.traced} other mesh objects traced"
        elif extraction.skipped:
            summary += f"; {extraction.skipped_summary()}"
        if found.left_out:
            self.report({"WARNING"}, f"{summary}; {found.left_out}")
        else:
            self.report({"INFO"}, summary)

    # --- viewport "Rendered" shading ------------------------------------------------------------

    def view_update(self, context, depsgraph):
        """Re-extract and render what the 3D View shows (its own view, or the camera's), at the
        region's size, one sample."""
        region, view3d = context.region, context.region_data
        props = depsgraph.scene.analytic_spheres
        try:
            extraction = extract(depsgraph, props.tolerance, require_spheres=False)
            scene = extraction.scene
            if view3d is not None:
                scene.camera = viewport_camera(
                    view3d.view_matrix, view3d.window_matrix, region.width, region.height
                )
            settings = settings_from_scene(depsgraph.scene, passes=["combined"])
            settings.samples = 1
            backend = scene_backend(extraction, "ANALYTIC", props.trace_meshes).backend
            job = TileJob(scene, settings, backend=backend)
            try:
                while job.step():
                    if self.test_break():
                        return
            finally:
                job.close()
        except (ExtractionError, ValueError) as error:
            self.report({"WARNING"}, str(error))
            self._viewport_pixels = None
            return
        self._viewport_pixels = np.ascontiguousarray(job.frame.combined[::-1]).reshape(-1)
        self._viewport_size = (job.frame.width, job.frame.height)
        self.tag_redraw()

    def view_draw(self, context, depsgraph):
        if self._viewport_pixels is None:
            return
        import gpu
        from gpu_extras.presets import draw_texture_2d

        width, height = self._viewport_size
        buffer = gpu.types.Buffer("FLOAT", width * height * 4, self._viewport_pixels)
        texture = gpu.types.GPUTexture((width, height), format="RGBA16F", data=buffer)
        gpu.state.blend_set("ALPHA_PREMULT")
        self.bind_display_space_shader(depsgraph.scene)
        # The frame has the region's size (viewport_camera); stretch any stale frame to it.
        region = context.region
        draw_texture_2d(texture, (0, 0), region.width, region.height)
        self.unbind_display_space_shader()
        gpu.state.blend_set("NONE")


def viewport_camera(view_matrix, window_matrix, width: int, height: int):
    """core Camera of a 3D View region of width x height px, from the region's own view and
    projection matrices, in every view: free, or camera view (Blender's camera-view projection
    already holds the camera frame's zoom and offset inside the region, with the passepartout
    around it). The image then covers the region exactly, drawn from its corner (0, 0)."""
    if width < 1 or height < 1:
        raise ValueError(f"The 3D View region is {width} x {height} px: nothing to draw")
    return camera_from_projection(view_matrix, window_matrix, int(width), int(height))


def compatible_panels():
    """The properties panels Blender's own engines share (Output, Format, Dimensions, ...)."""
    for panel in bpy.types.Panel.__subclasses__():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is not None and "BLENDER_RENDER" in engines:
            yield panel


def register():
    bpy.utils.register_class(AnalyticSpheresRenderEngine)
    for panel in compatible_panels():
        panel.COMPAT_ENGINES.add(AnalyticSpheresRenderEngine.bl_idname)


def unregister():
    for panel in compatible_panels():
        panel.COMPAT_ENGINES.discard(AnalyticSpheresRenderEngine.bl_idname)
    bpy.utils.unregister_class(AnalyticSpheresRenderEngine)
