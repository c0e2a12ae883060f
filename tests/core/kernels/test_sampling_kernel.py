"""The kernels' sampling functions (core.kernels.sampling_kernel) against core.render.sampling."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip(
    "numba", reason="numba is not installed: the numpy path is the only one"
)

from core.kernels import sampling_kernel  # noqa: E402
from core.render.sampling import hash_uniform, rotated, splitmix64  # noqa: E402


@numba.njit
def hash_all(keys, stream_hash, out):
    for i in range(keys.shape[0]):
        out[i, 0], out[i, 1] = sampling_kernel.hash_pair(keys[i], stream_hash)


@pytest.mark.parametrize("stream", [0, 997, 5 * 7 + 997, -5, 2**63 + 11])
def test_hash_pairs_equal_numpys(stream):
    keys = np.random.default_rng(0).integers(0, 2**63, 20000, dtype=np.uint64)
    keys[:4] = [0, 1, 2**64 - 1, 2**63]  # the wrapping ends
    stream_hash = splitmix64(np.uint64(stream & 0xFFFFFFFFFFFFFFFF))
    out = np.empty((len(keys), 2))
    hash_all(keys, np.uint64(stream_hash), out)
    np.testing.assert_array_equal(out, hash_uniform(keys, stream))
    assert 0 <= out.min() and out.max() < 1


@numba.njit
def rotate_all(base, shift, out):
    for i in range(shift.shape[0]):
        for k in range(base.shape[0]):
            out[i, k, 0], out[i, k, 1] = sampling_kernel.rotated(
                base[k, 0], base[k, 1], shift[i, 0], shift[i, 1]
            )


def test_rotation_equals_numpys():
    rng = np.random.default_rng(2)
    base, shift = rng.random((7, 2)), rng.random((500, 2))
    shift[:3] = [[0.0, 0.0], [1 - 2**-53, 0.5], [0.5, 1 - 2**-53]]  # wrap-around edges
    out = np.empty((500, 7, 2))
    rotate_all(base, shift, out)
    np.testing.assert_array_equal(out, rotated(base, shift))
    assert 0 <= out.min() and out.max() < 1
