"""The kernels' per-key hash (core.kernels.hashing_kernel) against core.render.sampling's."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip(
    "numba", reason="numba is not installed: the numpy path is the only one"
)

from core.kernels import hashing_kernel  # noqa: E402
from core.render.sampling import hash_uniform, splitmix64  # noqa: E402


@numba.njit
def hash_all(keys, stream_hash, out):
    for i in range(keys.shape[0]):
        out[i, 0], out[i, 1] = hashing_kernel.hash_pair(keys[i], stream_hash)


@pytest.mark.parametrize("stream", [0, 997, 5 * 7 + 997, -5, 2**63 + 11])
def test_hash_pairs_equal_numpys(stream):
    keys = np.random.default_rng(0).integers(0, 2**63, 20000, dtype=np.uint64)
    keys[:4] = [0, 1, 2**64 - 1, 2**63]  # the wrapping ends
    stream_hash = splitmix64(np.uint64(stream & 0xFFFFFFFFFFFFFFFF))
    out = np.empty((len(keys), 2))
    hash_all(keys, np.uint64(stream_hash), out)
    np.testing.assert_array_equal(out, hash_uniform(keys, stream))
    assert 0 <= out.min() and out.max() < 1
