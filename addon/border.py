"""Blender's render border in pixels: the region a render with ``use_border`` covers."""


def border_region(render, width: int, height: int):
    """(x0, y0, w, h), rows from the top, of the render border (as Blender rounds it), or None
    without one. render: a scene's RenderSettings; width, height: the full frame in pixels."""
    if not render.use_border:
        return None
    x0, x1 = int(render.border_min_x * width), int(render.border_max_x * width)
    y0, y1 = int(render.border_min_y * height), int(render.border_max_y * height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, height - y1, x1 - x0, y1 - y0
