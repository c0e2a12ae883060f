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

#: Rec. 709 luminance of linear RGB (Blender's default scene-linear space).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 3) m (3, 3) @ each row of v (N, 3), column by column (no BLAS, no einsum set-up)."""
    out = np.empty_like(v)
    for i in range(3):
        out[:, i] = m[i, 0] * v[:, 0] + m[i, 1] * v[:, 1] + m[i, 2] * v[:, 2]
    return out


def texture_uv(t) -> tuple[np.ndarray, np.ndarray]:
    """(u (N,), v (N,)) in [0, 1] of texture directions t (N, 3) (any length > 0), as Cycles'
    ``direction_to_equirectangular``."""
    t = np.asarray(t, np.float64)
    u = 0.5 - np.arctan2(t[:, 1], t[:, 0]) / (2 * np.pi)
    v = 1.0 - np.arctan2(np.hypot(t[:, 0], t[:, 1]), t[:, 2]) / np.pi  # acos(z/|t|), any |t|
    return u, v


def uv_directions(u, v) -> np.ndarray:
    """(N, 3) unit texture directions of equirectangular coordinates u, v (N,), the inverse of
    ``texture_uv`` (Cycles' ``equirectangular_to_direction``)."""
    phi = np.pi - 2 * np.pi * np.asarray(u, np.float64)
    theta = np.pi - np.pi * np.asarray(v, np.float64)
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=1)


def texture_planes(texture: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three channels of texture (H, W, 3) as contiguous (H·W,) arrays, rows from the top."""
    return tuple(np.ascontiguousarray(texture[..., c]).reshape(-1) for c in range(3))


def bilinear(planes, height: int, width: int, u, v) -> np.ndarray:
    """(N, 3) Cycles' Linear, REPEAT lookup at u, v (N,) of a texture of height × width texels
    given as its ``texture_planes``: one gather per corner and channel (numpy gathers (N, 3)
    rows and broadcasts (N, 1) × (N, 3) slowly)."""
    h, w = height, width
    x = np.asarray(u, np.float64) * w - 0.5
    y = np.asarray(v, np.float64) * h - 0.5  # rows from the bottom, as Cycles counts them
    ix, iy = np.floor(x), np.floor(y)
    tx, ty = x - ix, y - iy
    x0 = ix.astype(np.int64) % w
    x1 = x0 + 1
    x1[x1 == w] = 0
    r0 = (h - 1 - iy.astype(np.int64) % h) * w  # rows from the top
    r1 = r0 - w  # the row above, wrapping to the bottom row
    r1[r1 < 0] += h * w
    i00, i01, i10, i11 = r0 + x0, r0 + x1, r1 + x0, r1 + x1
    w11 = tx * ty
    w10, w01 = ty - w11, tx - w11
    w00 = 1.0 - tx - ty + w11
    out = np.empty((len(x), 3))
    for c, plane in enumerate(planes):
        out[:, c] = w00 * plane[i00] + w01 * plane[i01] + w10 * plane[i10] + w11 * plane[i11]
    return out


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
    conditional CDFs within each row; col_guide (H, W), row_guide (1, H) their guide tables;
    planes: the texture's ``texture_planes``;
    cos_edges (H + 1,) cos θ at the row boundaries (1 → −1).
    """

    texture: np.ndarray
    matrix: np.ndarray
    inverse: np.ndarray
    det: float
    density: np.ndarray
    row_cdf: np.ndarray
    col_cdf: np.ndarray
    cos_edges: np.ndarray
    col_guide: np.ndarray
    row_guide: np.ndarray
    planes: tuple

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
            guide_table(col_cdf),
            guide_table(row_cdf[None]),
            texture_planes(texture),
        )

    @property
    def identity(self) -> bool:
        """Whether world and texture directions are the same."""
        return bool(np.array_equal(self.matrix, np.eye(3)))

    @property
    def lights(self) -> bool:
        """Whether any texel is bright."""
        return bool(np.any(self.density > 0))

    @property
    def rotation(self) -> bool:
        """Whether the matrix is a rotation (directions keep their length and solid angle)."""
        return bool(np.allclose(self.matrix @ self.matrix.T, np.eye(3), atol=1e-12))

    def texture_directions(self, directions) -> tuple[np.ndarray, np.ndarray]:
        """(texture directions (N, 3), |M·d| (N,)) of world directions d (N, 3): unit where the
        matrix is a rotation and d is unit, else normalised."""
        d = np.asarray(directions, np.float64)
        t = d if self.identity else apply(self.matrix, d)
        if self.rotation:
            return t, np.ones(len(t))
        length = np.sqrt(np.einsum("ij,ij->i", t, t))
        return t / np.maximum(length, 1e-300)[:, None], length

    def radiance(self, directions) -> np.ndarray:
        """(N, 3) texture values along world directions (N, 3) (any length > 0)."""
        d = np.asarray(directions, np.float64)
        t = d if self.identity else apply(self.matrix, d)
        return bilinear(self.planes, *self.texture.shape[:2], *texture_uv(t))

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
        row = guided_search(self.row_cdf[None], self.row_guide, np.zeros(len(u), np.int64), u[:, 1])
        lo, hi = self.row_cdf[row], self.row_cdf[row + 1]
        a = np.clip((u[:, 1] - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        col = guided_search(self.col_cdf, self.col_guide, row, u[:, 0])
        lo, hi = self.col_cdf[row, col], self.col_cdf[row, col + 1]
        b = np.clip((u[:, 0] - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        cos_t = self.cos_edges[row] + a * (self.cos_edges[row + 1] - self.cos_edges[row])
        phi = np.pi - 2 * np.pi * (col + b) / w
        sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
        t = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)
        scale = self.det
        if self.identity:
            d = t
        elif self.rotation:
            d = apply(self.inverse, t)
        else:
            d = apply(self.inverse, t)
            d /= np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
            t = apply(self.matrix, d)
            scale = self.det / np.sqrt(np.einsum("ij,ij->i", t, t)) ** 3
        pdf = np.take(self.density.reshape(-1), row * w + col) * scale
        return d, pdf


def guide_table(cdf: np.ndarray) -> np.ndarray:
    """(M, K) per row of CDFs cdf (M, K + 1) (each from 0 to 1): the last bin b with
    cdf[b] <= k/K, so a search for x starts at bin [floor(x·K)] and only steps forward."""
    m, k = cdf.shape[0], cdf.shape[1] - 1
    offset = 2.0 * np.arange(m)[:, None]  # rows kept apart in one sorted array
    stacked = (cdf + offset).reshape(-1)
    starts = (np.arange(k)[None, :] / k + offset).reshape(-1)  # sorted queries: a fast search
    found = np.searchsorted(stacked, starts, side="right").reshape(m, k) - 1
    return np.clip(found - (k + 1) * np.arange(m)[:, None], 0, k - 1)


def guided_search(cdf: np.ndarray, guide: np.ndarray, rows, x) -> np.ndarray:
    """(N,) bins b with cdf[rows, b] <= x < cdf[rows, b + 1] of CDFs cdf (M, K + 1) for x (N,) in
    [0, 1): from the guide table (M, K), stepping forward only where needed (a few steps; a
    vectorised binary search over a large table costs a cache miss per step)."""
    k = guide.shape[1]
    flat = cdf.reshape(-1)
    base = rows * (k + 1)
    bins = np.take(guide.reshape(-1), rows * k + np.minimum((x * k).astype(np.int64), k - 1))
    todo = np.flatnonzero(np.take(flat, base + bins + 1) <= x)
    while len(todo):
        bins[todo] += 1
        ahead = np.minimum(bins[todo] + 1, k)
        todo = todo[(np.take(flat, base[todo] + ahead) <= x[todo]) & (bins[todo] < k - 1)]
    return bins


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
