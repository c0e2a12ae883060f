"""Frame -> the "Analytic Spheres" image datablock (bulk foreach_set) and an Image Editor."""

import bpy
import numpy as np

from .core.frame import from_blender, to_blender

IMAGE_NAME = "Analytic Spheres"


def frame_to_image(frame, name: str = IMAGE_NAME, pack: bool = True):
    """Write the frame's Combined pass (linear premultiplied RGBA float; or an (H, W, 4)
    top-first array) into image ``name`` (created or resized as needed); returns the image.
    With ``pack`` the pixels are packed into the .blend (float EXR) and the image has a fake
    user, so it survives save and reload (a generated image would come back blank or not at
    all); partial previews skip the packing."""
    rgba = frame.combined if hasattr(frame, "combined") else np.asarray(frame, np.float32)
    height, width = rgba.shape[:2]
    image = bpy.data.images.get(name)
    if image is not None and (tuple(image.size) != (width, height) or not image.is_float):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    image.alpha_mode = "PREMUL"  # as Blender's renders; packed EXRs are read back premultiplied
    image.pixels.foreach_set(to_blender(rgba))
    image.update()
    if pack:
        image.pack()
        image.use_fake_user = True
    return image


def snapshot_image(name: str):
    """(H, W, 4) top-first copy of image ``name``'s pixels, or None if there is none."""
    image = bpy.data.images.get(name)
    if image is None:
        return None
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return from_blender(pixels, width, height, 4)


def restore_image(name: str, snapshot) -> None:
    """Put back what ``snapshot_image`` saw: the old pixels, or no image at all."""
    if snapshot is None:
        image = bpy.data.images.get(name)
        if image is not None:
            bpy.data.images.remove(image)
    else:
        frame_to_image(snapshot, name)


def show_image(context, image) -> bool:
    """Show ``image`` in an open Image Editor, else in a new window; False when headless."""
    window_manager = context.window_manager
    for window in window_manager.windows:
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = image
                area.tag_redraw()
                return True
    if bpy.app.background or not window_manager.windows:
        return False
    before = set(window_manager.windows[:])
    bpy.ops.wm.window_new()
    for window in window_manager.windows:
        if window not in before:
            area = window.screen.areas[0]
            area.type = "IMAGE_EDITOR"
            area.spaces.active.image = image
            return True
    return False
