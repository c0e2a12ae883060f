"""Blender's camera, exactly: the image plane, pixel rays, and projection of points.

Follows Cycles' ``blender_camera_viewplane`` / Blender's ``BKE_camera_params_compute_viewplane``:
* sensor fit: AUTO fits ``sensor_width`` to the larger of (resolution × pixel aspect) x / y;
  HORIZONTAL fits ``sensor_width`` to the width, VERTICAL ``sensor_height`` to the height;
* the fitted dimension spans S = sensor/lens at distance 1 in front of a perspective camera, or
  S = ortho_scale units for an orthographic one; the other dimension follows the aspect ratio of
  (resolution × pixel aspect);
* shift_x / shift_y move the image plane by shift × S (both in units of the fitted dimension);
* the camera looks down its local -Z, +Y up; the scale of matrix_world is cleared as Cycles does;
* clipping keeps hits whose distance along the view axis is in (clip_start, clip_end).

Pixel rays are built with a direction whose component along the view axis is 1, so the ray
parameter t *is* the depth (Blender's Z pass). Pixel (x, y): x from the left, y from the top
(rows top-first, as numpy images; core.frame converts to Blender's bottom-first rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.screen_tiles import screen_bounds_compiled
from ..scene import Camera
from ..trace.products import transform
from ..trace.raygrid import RayGrid


@dataclass(frozen=True)
class View:
    """A camera resolved to its image plane.

    position (3,), rotation (3, 3) orthonormal (columns: camera x, y, z in world), ortho: bool;
    left/right/bottom/top: the image plane's extent (at distance 1 for perspective, in units for
    ortho) in camera x / y; width, height in px; clip_start, clip_end along the view axis.
    """

    position: np.ndarray
    rotation: np.ndarray
    ortho: bool
    left: float
    right: float
    bottom: float
    top: float
    width: int
    height: int
    clip_start: float
    clip_end: float

    @property
    def pixel_size(self) -> tuple[float, float]:
        """(dx, dy) image-plane size of one pixel."""
        return (self.right - self.left) / self.width, (self.top - self.bottom) / self.height

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit world view direction (camera -Z)."""
        return -self.rotation[:, 2]


def view(camera: Camera) -> View:
    """Resolve a core.scene.Camera into its image plane (see the module docstring)."""
    w, h = camera.width, camera.height
    xratio = w * camera.pixel_aspect_x
    yratio = h * camera.pixel_aspect_y
    if camera.sensor_fit == "AUTO":
        horizontal, sensor = xratio > yratio, camera.sensor_width
    elif camera.sensor_fit == "HORIZONTAL":
        horizontal, sensor = True, camera.sensor_width
    else:
        horizontal, sensor = False, camera.sensor_height
    ortho = camera.type == "ORTHO"
    extent = camera.ortho_scale if ortho else sensor / camera.lens  # the fitted dimension
    if horizontal:
        full_w, full_h = extent, extent * yratio / xratio
    else:
        full_w, full_h = extent * xratio / yratio, extent
    cx, cy = camera.shift_x * extent, camera.shift_y * extent
    m = camera.matrix_world[:3, :3]
    rotation = m / np.linalg.norm(m, axis=0)  # Cycles: transform_clear_scale
    return View(
        position=camera.matrix_world[:3, 3].copy(),
        rotation=rotation,
        ortho=ortho,
        left=cx - full_w / 2,
        right=cx + full_w / 2,
        bottom=cy - full_h / 2,
        top=cy + full_h / 2,
        width=w,
        height=h,
        clip_start=camera.clip_start,
        clip_end=camera.clip_end,
    )


def ray_grid(
    camera: Camera | View,
    x0: int = 0,
    y0: int = 0,
    width: int | None = None,
    height: int | None = None,
    offset=(0.5, 0.5),
) -> RayGrid:
    """The camera rays of the pixel block [x0, x0+width) × [y0, y0+height) (y from the top).

    offset (ox, oy) in px: where in each pixel the ray goes, from the pixel's left and top edges;
    (0.5, 0.5) is the pixel centre. Ray (i, j) of the grid is pixel (x0 + i, y0 + j). t along these
    rays is the depth along the view axis; trace with t in (clip_start, clip_end).
    """
    v = camera if isinstance(camera, View) else view(camera)
    width = v.width - x0 if width is None else width
    height = v.height - y0 if height is None else height
    px, py = v.pixel_size
    # image-plane coordinates of ray (0, 0); +x right, +y up, rows go down
    u0 = v.left + (x0 + offset[0]) * px
    w0 = v.top - (y0 + offset[1]) * py
    r = v.rotation
    zero = np.zeros(3)
    if v.ortho:
        return RayGrid(
            origin=v.position + r @ np.array([u0, w0, 0.0]),
            origin_dx=r[:, 0] * px,
            origin_dy=-r[:, 1] * py,
            direction=-r[:, 2].copy(),
            direction_dx=zero,
            direction_dy=zero.copy(),
            width=int(width),
            height=int(height),
        )
    return RayGrid(
        origin=v.position.copy(),
        origin_dx=zero,
        origin_dy=zero.copy(),
        direction=r @ np.array([u0, w0, -1.0]),
        direction_dx=r[:, 0] * px,
        direction_dy=-r[:, 1] * py,
        width=int(width),
        height=int(height),
    )


def project(camera: Camera | View, points) -> np.ndarray:
    """World points (N, 3) → (N, 3): (x px from the left edge, y px from the top edge, depth).

    Pixel (i, j) covers x in [i, i+1), y in [j, j+1). depth: distance along the view axis
    (negative behind the camera); for perspective, x and y are meaningless where depth <= 0.
    """
    v = camera if isinstance(camera, View) else view(camera)
    p = transform(np.asarray(points, dtype=np.float64) - v.position, v.rotation)  # camera space
    depth = -p[:, 2]
    if v.ortho:
        u, w = p[:, 0], p[:, 1]
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            u, w = p[:, 0] / depth, p[:, 1] / depth
    px, py = v.pixel_size
    return np.stack([(u - v.left) / px, (v.top - w) / py, depth], axis=1)


def normalized_view(camera: Camera | View, points) -> np.ndarray:
    """As ``bpy_extras.object_utils.world_to_camera_view``: (N, 3) of (x, y, depth) with x, y in
    0..1 over the frame, (0, 0) at the bottom-left."""
    v = camera if isinstance(camera, View) else view(camera)
    q = project(v, points)
    return np.stack([q[:, 0] / v.width, 1.0 - q[:, 1] / v.height, q[:, 2]], axis=1)


def screen_bounds(camera: Camera | View, centers, radii):
    """Conservative pixel rectangles of spheres (M, 3), (M,) on the image (y from the top).

    Returns (x0, x1, y0, y1) (M,) each, and two (M,) bool masks: ``everywhere`` (the sphere
    reaches the camera plane, so it may cover any pixel) and ``hidden`` (entirely outside the
    clip range, never seen). Bounds of the box [c - r, c + r] in camera space, projected: the
    sphere lies inside it, and x/z, y/z are monotone on it, so its corners bound the silhouette.
    """
    v = camera if isinstance(camera, View) else view(camera)
    q = transform(np.asarray(centers, dtype=np.float64) - v.position, v.rotation)
    r = np.asarray(radii, dtype=np.float64)
    compiled = screen_bounds_compiled(q, r, v)  # the same bounds, compiled
    if compiled is not None:
        return compiled
    x, y, z = q[:, 0], q[:, 1], -q[:, 2]  # z: depth along the view axis
    hidden = (z + r <= v.clip_start) | (z - r >= v.clip_end)
    px, py = v.pixel_size
    if v.ortho:
        everywhere = np.zeros(len(r), dtype=bool)
        lo_u, hi_u, lo_w, hi_w = x - r, x + r, y - r, y + r
    else:
        everywhere = (z - r <= 1e-9 * (np.abs(z) + r)) & ~hidden
        near = np.where(everywhere, 1.0, z - r)
        far = z + r
        us = np.stack([(x - r) / near, (x - r) / far, (x + r) / near, (x + r) / far])
        ws = np.stack([(y - r) / near, (y - r) / far, (y + r) / near, (y + r) / far])
        lo_u, hi_u, lo_w, hi_w = us.min(0), us.max(0), ws.min(0), ws.max(0)
    x0, x1 = (lo_u - v.left) / px, (hi_u - v.left) / px
    y0, y1 = (v.top - hi_w) / py, (v.top - lo_w) / py
    return x0, x1, y0, y1, everywhere, hidden
