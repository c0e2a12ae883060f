"""Rendered frames and images saved through Blender's own image output.

``.png`` / ``.jpg`` get the scene's view transform like an F12 render, ``.exr`` stays linear;
with extra passes a ``.exr`` becomes a multilayer EXR holding Combined and the passes under
Blender's pass names, written by ``render.render(write_still=True)`` from a minimal engine that
copies the frame into its Render Result. A render border is applied as Blender does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blender_scripts import cli
from blender_scripts.outputs import IMAGE_FORMATS, atomic_output


def frame_passes(frame, specs) -> dict[str, np.ndarray]:
    """The passes ``specs`` (core.passes) of a core Frame that it has: {key: (H, W, C) float32,
    rows top-first}."""
    out = {}
    for spec in specs:
        image = frame.passes.get(spec.key)
        if image is not None:
            image = np.asarray(image, np.float32)
            out[spec.key] = image[..., None] if image.ndim == 2 else image
    return out


def _set_format(scene, path: Path, multilayer: bool) -> None:
    settings = scene.render.image_settings
    fmt = IMAGE_FORMATS[path.suffix.lower()]
    if multilayer:
        if hasattr(settings, "media_type"):  # Blender 5.0
            settings.media_type = "MULTI_LAYER_IMAGE"
        settings.file_format = "OPEN_EXR_MULTILAYER"
    else:
        if hasattr(settings, "media_type"):
            settings.media_type = "IMAGE"
        settings.file_format = fmt
    if fmt == "OPEN_EXR":
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
        settings.color_mode = "RGBA"
    elif fmt == "PNG":
        settings.color_depth = "8"
        settings.color_mode = "RGBA"
    else:
        settings.color_mode = "RGB"


def save_rgba(project, rgba, path: Path, scene) -> None:
    """Save a linear RGBA (H, W, 4) float image (rows top-first) with Blender's render output.

    Image.save_render applies the scene's view transform for PNG / JPEG (as an F12 render saved
    from Blender) and keeps EXR linear. Atomic: a temporary file, then os.replace.
    """
    import bpy

    rgba = np.asarray(rgba, dtype=np.float32)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new(
        f"Analytic Spheres {path.stem}", w, h, alpha=True, float_buffer=True
    )
    try:
        image.pixels.foreach_set(project.core.frame.to_blender(rgba))
        _set_format(scene, path, multilayer=False)
        with atomic_output(path) as temp:
            image.save_render(str(temp), scene=scene)
    finally:
        bpy.data.images.remove(image)


def save_display_rgba(project, rgba, path: Path) -> None:
    """Save an RGBA (H, W, 4) image whose values are already display (sRGB) values in [0, 1]
    (heatmaps, legends) as an 8-bit PNG through Blender's image saving, unchanged."""
    import bpy

    rgba = np.clip(np.asarray(rgba, dtype=np.float32), 0.0, 1.0)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new(f"Analytic Spheres {path.stem}", w, h, alpha=True)
    try:
        image.pixels.foreach_set(project.core.frame.to_blender(rgba))
        image.file_format = "PNG"
        with atomic_output(path) as temp:
            image.filepath_raw = str(temp)
            image.save()
    finally:
        bpy.data.images.remove(image)


#: What the writer engine copies into its Render Result: "passes" {key: (h, w, C) top-first},
#: "specs" (their core.passes specs), "to_blender" (core.frame's row flip); it leaves "error"
#: when Blender's result differs.
_pending: dict = {}


def _writer_engine(registry):
    """A minimal RenderEngine that copies an already rendered Frame into Blender's Render Result,
    so ``render.render(write_still=True)`` writes it as a multilayer EXR with standard passes
    (registry: the project's core.passes, which names them)."""
    import bpy

    def name(spec) -> str:
        return registry.blender_name(spec, bpy.app.version)

    class FrameWriter(bpy.types.RenderEngine):
        bl_idname = "ANALYTIC_SPHERES_SCRIPT_WRITER"
        bl_label = "Analytic Spheres (script output)"

        def update_render_passes(self, scene=None, renderlayer=None):
            for spec in _pending.get("specs", ()):
                self.register_pass(
                    scene, renderlayer, name(spec), spec.channels, spec.channel_ids, spec.kind
                )

        def render(self, depsgraph):
            passes = _pending["passes"]
            h, w = passes["combined"].shape[:2]
            result = self.begin_result(0, 0, w, h, layer=depsgraph.view_layer.name)
            if (result.resolution_x, result.resolution_y) != (w, h):
                self.end_result(result, cancel=True)
                _pending["error"] = (
                    f"Blender's render result is {result.resolution_x}x{result.resolution_y}, "
                    f"the frame {w}x{h}"
                )
                return
            layer = result.layers[0]
            for spec in _pending["specs"]:
                target = layer.passes.find_by_name(name(spec), "")
                if target is not None:
                    target.rect.foreach_set(_pending["to_blender"](passes[spec.key]))
            self.end_result(result)

    return FrameWriter


def save_multilayer(project, passes: dict[str, np.ndarray], path: Path, scene) -> None:
    """Write Combined + the other passes {key: (h, w, C)} into a multilayer EXR via
    render.render(write_still); h x w: the full frame or the render border the passes cover."""
    import bpy

    registry = project.core.passes
    specs = [spec for spec in registry.PASSES if spec.key in passes]
    switches = [spec.view_layer_switch for spec in registry.PASSES if spec.view_layer_switch]
    engine_class = _writer_engine(registry)
    bpy.utils.register_class(engine_class)
    view_layer = scene.view_layers[0] if not bpy.context.view_layer else bpy.context.view_layer
    saved = (scene.render.engine, scene.render.filepath, scene.render.use_file_extension)
    uses = {switch: getattr(view_layer, switch) for switch in switches}
    _pending.clear()
    _pending.update(passes=passes, specs=specs, to_blender=project.core.frame.to_blender)
    try:
        for spec in registry.PASSES:
            if spec.view_layer_switch:
                setattr(view_layer, spec.view_layer_switch, spec.key in passes)
        scene.render.engine = engine_class.bl_idname
        _set_format(scene, path, multilayer=True)
        scene.render.use_file_extension = False
        with atomic_output(path) as temp:
            scene.render.filepath = str(temp)
            bpy.ops.render.render(write_still=True, scene=scene.name)
            if "error" in _pending:
                raise cli.ScriptError(f"cannot write {path}: {_pending['error']}")
    finally:
        scene.render.engine, scene.render.filepath, scene.render.use_file_extension = saved
        for switch, value in uses.items():
            setattr(view_layer, switch, value)
        _pending.clear()
        bpy.utils.unregister_class(engine_class)


def apply_border(project, images: dict[str, np.ndarray], region, crop: bool):
    """Blender's render border on full-frame passes {key: (H, W, C)}: with ``crop`` the border's
    pixels only, without it the full frame with the outside set to each pass's background
    (core.passes; what Blender leaves outside a border: transparent black, Cycles' depth 1e10,
    zero normal and index)."""
    if region is None:
        return images
    x0, y0, w, h = region
    out = {}
    for key, image in images.items():
        inside = image[y0 : y0 + h, x0 : x0 + w]
        if crop:
            out[key] = np.ascontiguousarray(inside)
        else:
            full = np.full_like(image, project.core.passes.by_key(key).background)
            full[y0 : y0 + h, x0 : x0 + w] = inside
            out[key] = full
    return out


def save_frame(project, frame, path: Path, scene, passes, region=None) -> None:
    """Save a rendered Frame: Combined alone, or a multilayer EXR with the requested passes
    (core.passes specs). region: the render border (scene_io.border_region), applied as Blender
    does (see :func:`apply_border`)."""
    import bpy

    images = frame_passes(frame, passes)
    if [spec.key for spec in passes] == ["combined"]:
        crop = scene.render.use_crop_to_border
        save_rgba(project, apply_border(project, images, region, crop)["combined"], path, scene)
        return
    registry = project.core.passes
    missing = [spec for spec in passes if spec.key not in images]
    if missing:
        names = ", ".join(registry.blender_name(spec, bpy.app.version) for spec in missing)
        raise cli.ScriptError(f"the renderer gave no {names} pass")
    # Blender's Render Result covers the border only; Blender itself crops or pads when saving.
    save_multilayer(project, apply_border(project, images, region, crop=True), path, scene)
