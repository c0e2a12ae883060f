"""Numba kernel functions: core.render.sampling's per-key hash and rotation in scalar form.

Imported only by core.kernels.loader (it imports numba). ``splitmix64`` and ``hash_pair``
compute what core.render.sampling.splitmix64 and hash_uniform compute for one key, bit for bit
(wrapping uint64 arithmetic, the top 53 bits to [0, 1)), and ``rotated`` one sample of
core.render.sampling.rotated, so kernels can draw a point's samples where they use them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .camera_kernel import JIT

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
M1 = np.uint64(0xBF58476D1CE4E5B9)
M2 = np.uint64(0x94D049BB133111EB)
TO_UNIT = 1.0 / (1 << 53)


@numba.njit(**JIT)
def splitmix64(x):
    """The splitmix64 finaliser of the uint64 x."""
    z = x + GOLDEN
    z = (z ^ (z >> np.uint64(30))) * M1
    z = (z ^ (z >> np.uint64(27))) * M2
    return z ^ (z >> np.uint64(31))


@numba.njit(**JIT)
def hash_pair(key, stream_hash):
    """(u, v) in [0, 1): core.render.sampling.hash_uniform of the uint64 ``key``, its stream
    given as splitmix64(stream) (``stream_hash``, uint64)."""
    a = splitmix64(key ^ stream_hash)
    b = splitmix64(a + np.uint64(1))
    return float(a >> np.uint64(11)) * TO_UNIT, float(b >> np.uint64(11)) * TO_UNIT


@numba.njit(**JIT)
def rotated(b0, b1, s0, s1):
    """The sample (b0, b1) Cranley-Patterson rotated by (s0, s1): (b + s) - floor(b + s)."""
    u0 = b0 + s0
    u1 = b1 + s1
    return u0 - math.floor(u0), u1 - math.floor(u1)
