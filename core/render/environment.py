"""The world's radiance along directions: a uniform colour or an equirectangular environment map,
its lookup as Cycles' Environment Texture does it, and its importance sampling.

Cycles' convention (kernel/camera/projection.h, ``direction_to_equirectangular``): a unit texture
direction t = (x, y, z) maps to
    u = 0.5 − atan2(y, x) / (2π),   v = 1 − acos(z) / π,
so u runs from −X (u = 0) through +Y (u = 0.25), +X (0.5) and −Y (0.75), and v = 1 is the
zenith (+Z). Texel (column i, row j counted from the bottom) covers u ∈ [i/W, (i+1)/W],
v ∈ [j/H, (j+1)/H]; core.scene.World keeps rows from the top, so that is row H − 1 − j there.
Lookup is Cycles' default Linear interpolation (kernel/device/cpu/image.h ``interp_linear``:
x = u·W − 0.5, the four texels around it) with extension REPEAT on both axes, as Cycles'
EnvironmentTextureNode sets it (so the half-rows at the poles blend the top and bottom rows).
World direction d reaches the texture as t = M·d / |M·d|, M = World.texture_matrix.

Importance sampling (``EnvironmentMap.sample`` / ``pdf``): a piecewise-constant distribution over
the texels, each texel's weight its luminance (the largest of its 3 × 3 neighbourhood, so every
direction the bilinear lookup lights has a non-zero pdf) times its solid angle, drawn by a
marginal CDF over rows and a conditional CDF within the row; inside a texel directions are
uniform in solid angle (φ uniform, cos θ uniform). The pdf per solid angle in texture space is
then luminance / Σ(luminance × solid angle), and in world space times the Jacobian of
d ↦ M·d/|M·d|, |det M| / |M·d|³. Maps are built once per texture and matrix and cached.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..scene import World
from ..trace.products import transform

#: Rec. 709 luminance of linear RGB (Blender's default scene-linear space).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def texture_uv(t) -> tuple[np.ndarray, np.ndarray]:
    """(u (N,), v (N,)) in [0, 1] of unit texture directions t (N, 3), as Cycles'
    ``direction_to_equirectangular``."""
    t = np.asarray(t, np.float64)
    u = 0.5 - np.arctan2(t[:, 1], t[:, 0]) / (2 * np.pi)
    v = 1.0 - np.arccos(np.clip(t[:, 2], -1.0, 1.0)) / np.pi
    return u, v


def uv_directions(u, v) -> np.ndarray:
    """(N, 3) unit texture directions of equirectangular coordinates u, v (N,), the inverse of
    ``texture_uv`` (Cycles' ``equirectangular_to_direction``)."""
    phi = np.pi - 2 * np.pi * np.asarray(u, np.float64)
    theta = np.pi - np.pi * np.asarray(v, np.float64)
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=1)


def bilinear(texture: np.ndarray, u, v) -> np.ndarray:
    """(N, 3) Cycles' Linear, REPEAT lookup of texture (H, W, 3), rows from the top, at u, v
    (N,)."""
    h, w = texture.shape[:2]
    x = np.asarray(u, np.float64) * w - 0.5
    y = np.asarray(v, np.float64) * h - 0.5  # rows from the bottom, as Cycles counts them
    ix, iy = np.floor(x), np.floor(y)
    tx, ty = (x - ix)[:, None], (y - iy)[:, None]
    x0 = ix.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = iy.astype(np.int64) % h
    y1 = (y0 + 1) % h
    r0, r1 = h - 1 - y0, h - 1 - y1  # rows from the top
    flat = texture.reshape(-1, 3)
    return (1 - ty) * (
        (1 - tx) * np.take(flat, r0 * w + x0, axis=0) + tx * np.take(flat, r0 * w + x1, axis=0)
    ) + ty * (
        (1 - tx) * np.take(flat, r1 * w + x0, axis=0) + tx * np.take(flat, r1 * w + x1, axis=0)
    )


def texel_weights(texture: np.ndarray) -> np.ndarray:
    """(H, W) sampling weight per texel before solid angle: the largest luminance in its 3 × 3
    neighbourhood, wrapping as REPEAT does."""
    out = np.einsum("hwc,c->hw", texture.astype(np.float64), LUMINANCE)
    for axis in (0, 1):
        out = np.maximum(out, np.maximum(np.roll(out, 1, axis), np.roll(out, -1, axis)))
    return out


@dataclass(frozen=True)
class EnvironmentMap:
    """An equirectangular map, its world → texture matrix and its sampling tables.

    texture (H, W, 3) float32, rows from the top; matrix (3, 3) world → texture, inverse its
    inverse, det |det matrix|; density (H, W): texture-space pdf per solid angle of each texel
    (0 for a black map); row_cdf (H + 1,) marginal CDF over rows (top first); col_cdf (H, W + 1)
    conditional CDFs within each row; cos_edges (H + 1,) cos θ at the row boundaries (1 → −1).
    """

    texture: np.ndarray
    matrix: np.ndarray
    inverse: np.ndarray
    det: float
    density: np.ndarray
    row_cdf: np.ndarray
    col_cdf: np.ndarray
    cos_edges: np.ndarray

    @classmethod
    def build(cls, texture, matrix) -> EnvironmentMap:
        """The map and its tables for texture (H, W, 3) and world → texture matrix (3, 3)."""
        texture = np.asarray(texture, np.float32)
        matrix = np.asarray(matrix, np.float64)
        h, w = texture.shape[:2]
        cos_edges = np.cos(np.pi * np.arange(h + 1) / h)
        cos_edges[0], cos_edges[-1] = 1.0, -1.0
        solid = (cos_edges[:-1] - cos_edges[1:]) * (2 * np.pi / w)  # (H,) per texel of a row
        lum = texel_weights(texture)
        weights = lum * solid[:, None]
        total = weights.sum()
        density = lum / total if total > 0 else np.zeros_like(lum)
        row = weights.sum(axis=1)
        row_cdf = np.concatenate([[0.0], np.cumsum(row)]) / (total if total > 0 else 1.0)
        row_cdf[-1] = 1.0
        cum = np.concatenate([np.zeros((h, 1)), np.cumsum(weights, axis=1)], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            col_cdf = np.where(row[:, None] > 0, cum / row[:, None], np.arange(w + 1)[None, :] / w)
        col_cdf[:, -1] = 1.0
        return cls(
            texture,
            matrix,
            np.linalg.inv(matrix),
            float(abs(np.linalg.det(matrix))),
            density,
            row_cdf,
            col_cdf,
            cos_edges,
        )

    @property
    def lights(self) -> bool:
        """Whether any texel is bright."""
        return bool(np.any(self.density > 0))

    def texture_directions(self, directions) -> tuple[np.ndarray, np.ndarray]:
        """(unit texture directions (N, 3), |M·d| (N,)) of world directions (N, 3)."""
        t = transform(np.asarray(directions, np.float64), self.matrix.T)
        length = np.linalg.norm(t, axis=1)
        return t / np.maximum(length, 1e-300)[:, None], length

    def radiance(self, directions) -> np.ndarray:
        """(N, 3) texture values along world directions (N, 3) (any length > 0)."""
        t, _ = self.texture_directions(directions)
        return bilinear(self.texture, *texture_uv(t))

    def pdf(self, directions) -> np.ndarray:
        """(N,) world-space pdf per solid angle with which ``sample`` draws unit directions
        (N, 3)."""
        t, length = self.texture_directions(directions)
        h, w = self.density.shape
        u, v = texture_uv(t)
        col = np.floor(u * w).astype(np.int64) % w
        row = np.clip(np.floor((1.0 - v) * h).astype(np.int64), 0, h - 1)
        return np.take(self.density.reshape(-1), row * w + col) * (self.det / length**3)

    def sample(self, u) -> tuple[np.ndarray, np.ndarray]:
        """(unit world directions (N, 3), pdf (N,)) from uniforms u (N, 2) in [0, 1): u[:, 1]
        picks the row, u[:, 0] the texel within it; pdf 0 (and any direction) for a black map."""
        u = np.asarray(u, np.float64)
        h, w = self.density.shape
        row = np.clip(np.searchsorted(self.row_cdf, u[:, 1], side="right") - 1, 0, h - 1)
        lo, hi = self.row_cdf[row], self.row_cdf[row + 1]
        a = np.clip((u[:, 1] - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        stacked = (self.col_cdf + 2.0 * np.arange(h)[:, None]).reshape(-1)  # rows kept apart
        col = np.searchsorted(stacked, u[:, 0] + 2.0 * row, side="right") - 1 - row * (w + 1)
        col = np.clip(col, 0, w - 1)
        lo, hi = self.col_cdf[row, col], self.col_cdf[row, col + 1]
        b = np.clip((u[:, 0] - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        cos_t = self.cos_edges[row] + a * (self.cos_edges[row + 1] - self.cos_edges[row])
        phi = np.pi - 2 * np.pi * (col + b) / w
        sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
        t = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)
        d = transform(t, self.inverse.T)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        length = np.linalg.norm(transform(d, self.matrix.T), axis=1)
        pdf = np.take(self.density.reshape(-1), row * w + col) * (self.det / length**3)
        return d, pdf


_CACHE: dict = {}
_CACHE_SIZE = 4
_LOCK = threading.Lock()


def environment_map(world: World) -> EnvironmentMap | None:
    """The world's EnvironmentMap (built once per texture array and matrix, then cached), None
    for a uniform world."""
    texture = world.texture
    if texture is None:
        return None
    key = (id(texture), world.texture_matrix.tobytes())
    with _LOCK:
        held = _CACHE.get(key)
    if held is not None and held[0] is texture:
        return held[1]
    built = EnvironmentMap.build(texture, world.texture_matrix)
    with _LOCK:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = (texture, built)  # holding the array keeps its id from being reused
    return built


def uniform_radiance(world: World) -> np.ndarray:
    """(3,) the radiance of a uniform world: colour × strength."""
    return np.asarray(world.color, np.float64) * world.strength


def world_radiance(world: World, directions) -> np.ndarray:
    """(N, 3) radiance W/(m²·sr) the world sends along world directions (N, 3) (towards the
    viewer from there): texture × strength, or the uniform colour × strength."""
    d = np.asarray(directions, np.float64)
    env = environment_map(world)
    if env is None:
        return np.broadcast_to(uniform_radiance(world), (len(d), 3)).copy()
    return env.radiance(d) * world.strength


def world_is_bright(world: World) -> bool:
    """Whether the world sends any light at all."""
    if world.strength <= 0:
        return False
    env = environment_map(world)
    return bool(np.any(world.color > 0)) if env is None else env.lights


def missed_background(world: World, hits, grid=None, directions=None):
    """(rows (M,), radiance (M, 3)) of the camera rays that hit nothing: the world along their
    directions. hits: the rays' core.backends.hits.Hits; the directions are those of ``grid``
    (a core.trace.raygrid.RayGrid, rays row-major) or ``directions`` (N, 3)."""
    rows = np.flatnonzero(hits.primitive < 0)
    if directions is not None:
        d = np.take(directions, rows, axis=0)
    else:
        y, x = np.divmod(rows, grid.width)
        d = grid.direction + x[:, None] * grid.direction_dx + y[:, None] * grid.direction_dy
    return rows, world_radiance(world, d)
