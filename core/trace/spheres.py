"""Validation of sphere and ray arrays at the core's public boundary.

Everything past this module may assume: ``centers`` (M, 3) and ``radii`` (M,) are finite, radii > 0,
and rays are (N, 3) arrays of one floating dtype.
"""

from __future__ import annotations

import numpy as np


def float_dtype(*arrays) -> np.dtype:
    """The common floating dtype of the inputs: float32 only if every input is float32.

    Integers, float16 and mixed float32/float64 promote to float64 (numpy's promotion rules, with
    at least float32).
    """
    dtype = np.result_type(*[np.asarray(a).dtype for a in arrays], np.float32)
    if dtype not in (np.float32, np.float64):
        dtype = np.dtype(np.float64)
    return np.dtype(dtype)


def as_points(name: str, value, dtype) -> np.ndarray:
    """``value`` as a contiguous (K, 3) array of ``dtype``, or as the read-only broadcast of
    one point it already is (np.broadcast_to(p, (K, 3)): rows of stride 0, never copied out);
    ValueError naming ``name`` if not."""
    arr = np.asarray(value)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3); got {arr.shape}")
    if arr.strides[0] == 0 and len(arr) > 1 and arr.dtype == dtype:
        return arr
    return np.ascontiguousarray(arr, dtype=dtype)


def as_interval(name: str, value, n: int, dtype) -> np.ndarray:
    """A scalar or (N,) ray-interval bound as (N,) of ``dtype`` (a scalar: a read-only
    broadcast view, no memory)."""
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim == 0:
        return np.broadcast_to(arr, (n,))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},); got {arr.shape}")
    return np.ascontiguousarray(arr)


def validate_spheres(centers, radii, dtype=None) -> tuple[np.ndarray, np.ndarray]:
    """Checked copies of ``centers`` (M, 3) and ``radii`` (M,).

    Raises ValueError for wrong shapes (naming the argument and the shape it got) and for spheres
    with a non-finite centre or radius or a radius <= 0 (naming the first bad index).
    """
    if dtype is None:
        dtype = float_dtype(centers, radii)
    centers = as_points("centers", centers, dtype)
    radii_arr = np.asarray(radii)
    if radii_arr.shape != (centers.shape[0],):
        raise ValueError(
            f"radii must have shape ({centers.shape[0]},) to match centers; got {radii_arr.shape}"
        )
    radii = np.ascontiguousarray(radii_arr, dtype=dtype)
    bad = ~(np.isfinite(centers).all(axis=1) & np.isfinite(radii) & (radii > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"sphere {i} is invalid: center {centers[i].tolist()}, radius {radii[i]!r} "
            "(centres and radii must be finite and radii > 0)"
        )
    return centers, radii


def valid_rays(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(N,) bool: rays with a finite origin and a finite, non-zero direction (others miss)."""
    # Column by column: much faster than .all(axis=1) over rows of three.
    ok = np.isfinite(origins[:, 0]) & np.isfinite(origins[:, 1]) & np.isfinite(origins[:, 2])
    ok &= np.isfinite(directions[:, 0]) & np.isfinite(directions[:, 1])
    ok &= np.isfinite(directions[:, 2])
    ok &= (directions[:, 0] != 0) | (directions[:, 1] != 0) | (directions[:, 2] != 0)
    return ok
