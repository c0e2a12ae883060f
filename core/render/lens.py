"""Depth of field: camera rays from points on the lens, as Cycles samples them.

Follows Cycles (intern/cycles/kernel/camera/camera.h, ``camera_sample_perspective`` /
``camera_sample_orthographic`` / ``camera_sample_aperture``; kernel/sample/mapping.h):
* a 2-D sample u in [0, 1)² becomes a point of the unit aperture: the concentric disk
  (``sample_uniform_disk``) or, with >= 3 blades, a regular polygon (``regular_polygon_sample``,
  corners on the unit circle, turned by the rotation); its x is divided by the aperture ratio;
* the point, times the aperture radius, lies on the lens plane (camera x right, y up); the ray
  leaves it towards the pixel's pinhole ray at the plane of focus (depth = focus distance), or,
  orthographic, towards the pixel's point on that plane;
* clipping as Cycles: perspective rays run over the distances the pinhole ray of the pixel
  would (clip_start..clip_end along the view axis, divided by its cosine), orthographic ones
  start on the near plane and run clip_end - clip_start.

Rays come with a direction whose view-axis component is 1, from the lens plane, so t is the
depth along the view axis (what Cycles writes to the Z pass). Lens samples are stratified over
a pixel's samples and turned per pixel (Cranley-Patterson), keyed by the global pixel index:
they never depend on the tile or thread; the set is permuted so that sample s's lens stratum is
independent of its pixel-filter stratum (Cycles draws them from separate dimensions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.lens_rays import lens_rays_compiled
from ..scene import Camera
from .camera import View
from .sampling import hash_uniform, stratified

LENS_STREAM = 0x4C454E53  # seeds the lens samples apart from the light and AO samples


@dataclass(frozen=True)
class Lens:
    """A camera's depth of field: radius (units) of the aperture, focus_distance along the view
    axis, blades (0: a disk, >= 3: a polygon), rotation (radians), ratio (x is divided by it)."""

    radius: float
    focus_distance: float
    blades: int
    rotation: float
    ratio: float


def camera_lens(camera: Camera) -> Lens | None:
    """The Lens of a camera, or None for a pinhole (DOF off, or a zero aperture), as Cycles'
    blender/camera.cpp: radius lens·1e-3 / (2·fstop) (perspective), 1 / (2·fstop) (ortho),
    f-stop clamped to 1e-5; fewer than 3 blades are a disk."""
    if not camera.use_dof:
        return None
    fstop = max(camera.aperture_fstop, 1e-5)
    radius = 1.0 / (2.0 * fstop) if camera.type == "ORTHO" else camera.lens * 1e-3 / (2.0 * fstop)
    if not radius > 0.0:
        return None
    blades = camera.aperture_blades if camera.aperture_blades >= 3 else 0
    return Lens(
        radius, camera.focus_distance, blades, camera.aperture_rotation, camera.aperture_ratio
    )


def lens_reach(lens: Lens) -> float:
    """How far (units) from the camera's position a perspective lens ray may start."""
    return lens.radius * max(1.0, 1.0 / lens.ratio)


def concentric_disk(u: np.ndarray) -> np.ndarray:
    """(N, 2) in [0, 1)² → (N, 2) points of the unit disk, Shirley-Chiu's concentric map."""
    a = 2.0 * u[:, 0] - 1.0
    b = 2.0 * u[:, 1] - 1.0
    wide = a * a > b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(wide, a, b)
        phi = np.where(wide, (np.pi / 4) * (b / a), np.pi / 2 - (np.pi / 4) * (a / b))
    phi = np.where((a == 0) & (b == 0), 0.0, phi)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def regular_polygon(u: np.ndarray, corners: int, rotation: float) -> np.ndarray:
    """(N, 2) in [0, 1)² → (N, 2) points of the regular polygon with ``corners`` corners on the
    unit circle at angles ``rotation`` + (2k + 1)·π/corners: the triangle (centre, two
    neighbouring corners) chosen by u[:, 0], sampled uniformly."""
    x = u[:, 0] * corners
    corner = np.floor(x)
    s = np.sqrt(x - corner)
    t = u[:, 1] * s
    s = 1.0 - s
    angle = np.pi / corners
    px, py = (s + t) * np.cos(angle), (s - t) * np.sin(angle)
    turn = rotation + corner * 2.0 * angle
    c, n = np.cos(turn), np.sin(turn)
    return np.stack([c * px - n * py, n * px + c * py], axis=1)


def aperture_points(u: np.ndarray, lens: Lens) -> np.ndarray:
    """(N, 2) in [0, 1)² → (N, 2) points on the lens plane (units; camera x, y)."""
    if lens.blades:
        p = regular_polygon(u, lens.blades, lens.rotation)
    else:
        p = concentric_disk(u)
    p[:, 0] *= lens.radius / lens.ratio
    p[:, 1] *= lens.radius
    return p


def lens_sample_set(samples: int, seed: int) -> np.ndarray:
    """(samples, 2) in [0, 1)²: the stratified lens samples of a pixel before its own turn, in
    an order independent of the pixel-filter samples' strata."""
    base = stratified(samples, seed * 1000003 + LENS_STREAM)
    order = np.argsort(hash_uniform(np.arange(samples), seed * 7 + LENS_STREAM)[:, 0])
    return base[order]


def lens_samples(sample_set: np.ndarray, sample: int, pixels, seed: int) -> np.ndarray:
    """(N, 2) in [0, 1)²: lens sample ``sample`` of the pixels (N,) (global row-major indices),
    ``sample_set`` (lens_sample_set) turned by each pixel's own hash."""
    shift = hash_uniform(np.asarray(pixels, np.uint64), seed * 7 + LENS_STREAM + 1)
    u = sample_set[sample] + shift
    return u - np.floor(u)


def lens_rays(v: View, lens: Lens, x0: int, y0: int, width: int, height: int, offset, u):
    """Camera rays of the pixel block [x0, x0+width) × [y0, y0+height) (rows top-first, flattened
    row-major) through sub-pixel ``offset`` (px from the pixel's left/top edges) from the lens
    points of samples u (N, 2), N = width·height.

    Returns (origins (N, 3), directions (N, 3), t_min (N,), t_max (N,)): origins on the lens
    plane, directions with view-axis component 1 (t is the depth), the clip range as Cycles'.
    """
    px, py = v.pixel_size
    xs = v.left + (x0 + np.arange(width) + offset[0]) * px
    ys = v.top - (y0 + np.arange(height) + offset[1]) * py
    image_x = np.tile(xs, height)  # the pinhole ray's image-plane point, row-major
    image_y = np.repeat(ys, width)
    lens_xy = aperture_points(u, lens)
    f = lens.focus_distance
    if v.ortho:  # from the pixel's point on the camera plane, moved on the lens, to its focus
        start_x, start_y = image_x + lens_xy[:, 0], image_y + lens_xy[:, 1]
        slope_x, slope_y = -lens_xy[:, 0] / f, -lens_xy[:, 1] / f
    else:  # from the lens point to the pinhole ray's point at depth f
        start_x, start_y = lens_xy[:, 0], lens_xy[:, 1]
        slope_x, slope_y = image_x - lens_xy[:, 0] / f, image_y - lens_xy[:, 1] / f
    r = v.rotation
    n = len(image_x)
    origins = np.empty((n, 3))
    directions = np.empty((n, 3))
    for k in range(3):  # column by column: (N, 1) x (3,) broadcasts are numpy's slow case
        origins[:, k] = v.position[k] + start_x * r[k, 0] + start_y * r[k, 1]
        directions[:, k] = slope_x * r[k, 0] + slope_y * r[k, 1] - r[k, 2]
    cosine = 1.0 / np.sqrt(slope_x * slope_x + slope_y * slope_y + 1.0)  # of the lens ray
    if v.ortho:
        t_min = np.full(n, v.clip_start)
        t_max = v.clip_start + (v.clip_end - v.clip_start) * cosine
    else:
        scale = np.sqrt(image_x * image_x + image_y * image_y + 1.0) * cosine
        t_min, t_max = v.clip_start * scale, v.clip_end * scale
    return origins, directions, t_min, t_max


def sample_rays(v: View, lens: Lens, x0, y0, width, height, offset, sample_set, sample, seed):
    """``lens_rays`` of the pixel block through ``offset`` for sample ``sample`` of the lens
    sample set (lens_sample_set), each pixel's point turned by its own hash (lens_samples):
    the compiled kernel's rays where it is loaded (the same bits), else numpy's."""
    stream = seed * 7 + LENS_STREAM + 1  # lens_samples' per-pixel stream
    rays = lens_rays_compiled(v, lens, x0, y0, width, height, offset, sample_set[sample], stream)
    if rays is not None:
        return rays
    rows = np.repeat(np.arange(y0, y0 + height, dtype=np.uint64), width)
    pixels = rows * np.uint64(v.width) + np.tile(np.arange(x0, x0 + width, dtype=np.uint64), height)
    u = lens_samples(sample_set, sample, pixels, seed)
    return lens_rays(v, lens, x0, y0, width, height, offset, u)


def blur_margin(v: View, lens: Lens, centers, radii) -> np.ndarray:
    """(M,) px: how far the lens may carry the image of each sphere (M, 3), (M,) beyond its
    pinhole silhouette (a bound on its circle of confusion over its depth range); spheres that
    reach the camera plane get inf (perspective)."""
    rel = np.asarray(centers, np.float64) - v.position
    depth = rel @ v.forward
    r = np.asarray(radii, np.float64)
    near, far = depth - r, depth + r
    reach = lens_reach(lens)
    f = lens.focus_distance
    with np.errstate(divide="ignore", invalid="ignore"):
        if v.ortho:
            spread = reach * np.maximum(np.abs(1 - near / f), np.abs(1 - far / f))
        else:
            spread = reach * np.maximum(np.abs(1 / near - 1 / f), np.abs(1 / far - 1 / f))
            spread = np.where(near > 0, spread, np.inf)
    return spread / min(v.pixel_size)
