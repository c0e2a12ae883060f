"""Deterministic sampling: stratified seeded sample sets, per-point hashing, pixel filters.

* ``stratified(n, seed)``: n points in [0, 1)², one per cell of a near-square jittered grid.
* ``hash_uniform(keys, stream)``: per-key pseudo-random (N, 2) in [0, 1), a pure function of the
  key (e.g. the global pixel index), so results never depend on tiling or thread count.
* ``rotated(base, shift)``: Cranley-Patterson rotation: each point gets its own stratified set.
* ``filter_offsets(n, filter_type, width, seed)``: the camera's sub-pixel sample offsets, drawn by
  importance sampling the pixel filter as Cycles does (separable 1-D filter table; every sample
  weighs the same). n = 1 is the pixel centre.
* ``cycles_seed(seed, animated, frame, subframe)``: the seed Cycles renders a frame with
  (``hash_uint2``: Cycles' integer hash).

The pixel filters are Cycles' (intern/cycles/scene/film.cpp, ``filter_table``): for the user's
filter width w (``scene.cycles.filter_width``) Cycles builds its table over a span of k·w, k = 1
for Box, 3 for Gaussian and 2 for Blackman-Harris, evaluates ``filter_func_*(x, k·w)`` there and
offsets the samples by up to k·w/2 from the pixel centre (``filter_support``). So Blackman-Harris
at w = 1.5 reaches 1.5 px either side, and Gaussian is exp(-8 x²/w²) (σ = w/4) out to 1.5·w.
"""

from __future__ import annotations

import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser, elementwise on uint64 (wrapping arithmetic)."""
    x = np.asarray(x, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def to_unit(bits: np.ndarray) -> np.ndarray:
    """uint64 → float64 in [0, 1) from the top 53 bits."""
    return (bits >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def hash_uniform(keys, stream: int) -> np.ndarray:
    """(N,) integer keys → (N, 2) uniform numbers in [0, 1), independent per ``stream``."""
    k = np.asarray(keys).astype(np.uint64)
    with np.errstate(over="ignore"):
        s = splitmix64(np.uint64(stream & 0xFFFFFFFFFFFFFFFF))
        a = splitmix64(k ^ s)
        b = splitmix64(a + np.uint64(1))
    return np.stack([to_unit(a), to_unit(b)], axis=1)


def grid_shape(n: int) -> tuple[int, int]:
    """(nx, ny) with nx·ny = n, as square as possible."""
    ny = int(np.floor(np.sqrt(n)))
    while n % ny:
        ny -= 1
    return n // ny, ny


def stratified(n: int, seed: int) -> np.ndarray:
    """(n, 2) jittered-grid samples in [0, 1)²: one per cell of an nx × ny grid (nx·ny = n)."""
    if n < 1:
        raise ValueError(f"number of samples must be >= 1; got {n}")
    nx, ny = grid_shape(n)
    j = hash_uniform(np.arange(n), seed * 7919 + 17)
    i = np.arange(n)
    x = (i % nx + j[:, 0]) / nx
    y = (i // nx + j[:, 1]) / ny
    return np.stack([x, y], axis=1)


def rotated(base: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Cranley-Patterson rotation: base (S, 2), shift (N, 2) → (N, S, 2) in [0, 1)."""
    u = base[None, :, :] + shift[:, None, :]
    return u - np.floor(u)


#: Cycles' filter table spans this many filter widths (film.cpp ``filter_table``).
# --- the seed of a frame, as Cycles derives it ------------------------------------------------

_MASK32 = 0xFFFFFFFF
_INT_MAX = np.float32(2147483647)  # (float)INT_MAX, as Cycles multiplies it


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _MASK32


def hash_uint2(kx: int, ky: int) -> int:
    """Cycles' ``hash_uint2`` (util/hash.h: Bob Jenkins' lookup3 ``final``) on uint32."""
    a = b = c = (0xDEADBEEF + (2 << 2) + 13) & _MASK32
    b = (b + ky) & _MASK32
    a = (a + kx) & _MASK32
    c ^= b
    c = (c - _rot(b, 14)) & _MASK32
    a ^= c
    a = (a - _rot(c, 11)) & _MASK32
    b ^= a
    b = (b - _rot(a, 25)) & _MASK32
    c ^= b
    c = (c - _rot(b, 16)) & _MASK32
    a ^= c
    a = (a - _rot(c, 4)) & _MASK32
    b ^= a
    b = (b - _rot(a, 14)) & _MASK32
    c ^= b
    c = (c - _rot(b, 24)) & _MASK32
    return c


def cycles_seed(seed: int, animated: bool = False, frame: int = 0, subframe: float = 0.0) -> int:
    """The seed Cycles renders a frame with (intern/cycles/blender/sync.cpp, sync_integrator):
    ``scene.cycles.seed``, or with ``use_animated_seed`` hash_uint2(frame_current, seed), plus
    hash_uint2((int)(subframe * INT_MAX), seed) on a subframe; as an unsigned 32-bit value."""
    if not animated:
        return int(seed)
    value = hash_uint2(frame, seed)
    if subframe != 0.0:
        sub = int(np.float32(subframe) * _INT_MAX)
        value = (value + hash_uint2(sub, seed)) & _MASK32
    return value


FILTER_SPAN = {"BLACKMAN_HARRIS": 2.0, "GAUSSIAN": 3.0, "BOX": 1.0}


def _span(filter_type: str, width: float) -> float:
    if filter_type not in FILTER_SPAN:
        names = ", ".join(repr(name) for name in FILTER_SPAN)
        raise ValueError(f"filter_type must be one of {names}; got {filter_type!r}")
    return FILTER_SPAN[filter_type] * width


def filter_support(filter_type: str, width: float) -> float:
    """The largest |offset| (px, from the pixel centre) a sample of the pixel filter of width
    ``width`` (Cycles' filter_width) can get: width/2 (Box), width (Blackman-Harris), 1.5·width
    (Gaussian)."""
    return _span(filter_type, width) / 2


def blackman_harris(x: np.ndarray, width: float) -> np.ndarray:
    """Cycles' Blackman-Harris pixel filter of filter width ``width`` (px) at offset x (px) from
    the pixel centre: ``filter_func_blackman_harris(x, 2·width)``, one window over |x| <= width
    (0 outside)."""
    x = np.asarray(x, dtype=np.float64)
    span = _span("BLACKMAN_HARRIS", width)
    v = 2.0 * np.pi * (x / span + 0.5)
    f = 0.35875 - 0.48829 * np.cos(v) + 0.14128 * np.cos(2 * v) - 0.01168 * np.cos(3 * v)
    return np.where(np.abs(x) <= span / 2, f, 0.0)


def gaussian(x: np.ndarray, width: float) -> np.ndarray:
    """Cycles' Gaussian pixel filter of filter width ``width`` (px) at offset x (px) from the
    pixel centre: ``filter_func_gaussian(x, 3·width)`` = exp(-2 (6x / (3·width))²) =
    exp(-8 x² / width²), a Gaussian of σ = width/4 cut at |x| <= 1.5·width (6σ; 0 outside)."""
    x = np.asarray(x, dtype=np.float64)
    span = _span("GAUSSIAN", width)
    v = x * (6.0 / span)
    return np.where(np.abs(x) <= span / 2, np.exp(-2.0 * v * v), 0.0)


_FILTER_FUNCTIONS = {"BLACKMAN_HARRIS": blackman_harris, "GAUSSIAN": gaussian}


def filter_inverse_cdf(u: np.ndarray, filter_type: str, width: float) -> np.ndarray:
    """Offsets (px, from the pixel centre) distributed as the 1-D filter, for u in [0, 1)."""
    u = np.asarray(u, dtype=np.float64)
    half = filter_support(filter_type, width)  # also validates filter_type
    if filter_type == "BOX":
        return (u - 0.5) * width
    x = np.linspace(-half, half, 4097)
    f = _FILTER_FUNCTIONS[filter_type](x, width)
    cdf = np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2)])
    cdf /= cdf[-1]
    return np.interp(u, cdf, x)


def filter_offsets(n: int, filter_type: str, width: float, seed: int) -> np.ndarray:
    """(n, 2) sub-pixel offsets (ox, oy) in px from the pixel's left/top edges, stratified and
    distributed as the pixel filter; n = 1 → the pixel centre (0.5, 0.5)."""
    if n == 1:
        return np.array([[0.5, 0.5]])
    u = stratified(n, seed)
    return 0.5 + filter_inverse_cdf(u, filter_type, width)
