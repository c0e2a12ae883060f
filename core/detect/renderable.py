"""Which instances and spheres can be rendered, and why the others are skipped.

A scene never fails on one bad object: an instance whose world matrix has a non-finite entry or
a singular linear part (scale 0 on any axis), and a sphere whose centre is not finite or whose
radius is not finite and > 0, is skipped with a reason code. Codes index ``REASONS``; ``KEPT``
(-1) marks what is rendered. Large but finite values are kept.
"""

from __future__ import annotations

import numpy as np

KEPT = -1
REASONS = (
    "non-finite transform",  # 0: NaN / inf in the instance's world matrix
    "zero scale",  # 1: the matrix's 3x3 part is singular
    "non-finite position",  # 2: a sphere's local centre is NaN / inf
    "non-finite radius",  # 3
    "zero radius",  # 4
    "negative radius",  # 5
    "out of range",  # 6: finite inputs whose world centre or radius overflow (or underflow to 0)
)
NON_FINITE_TRANSFORM, ZERO_SCALE, NON_FINITE_POSITION = 0, 1, 2
NON_FINITE_RADIUS, ZERO_RADIUS, NEGATIVE_RADIUS, OUT_OF_RANGE = 3, 4, 5, 6
INSTANCE_REASONS = frozenset({NON_FINITE_TRANSFORM, ZERO_SCALE})  # the rest are per sphere
SINGULAR_TOLERANCE = 1e-12  # |det(A / max|A|)| at or below this: singular (as core.scene)


def instance_reasons(matrices: np.ndarray) -> np.ndarray:
    """(N,) int8 reason code per world matrix (N, 4, 4): KEPT, NON_FINITE_TRANSFORM or
    ZERO_SCALE (the 3x3 part singular relative to its largest entry, so any magnitude of a
    regular matrix is kept)."""
    matrices = np.asarray(matrices, np.float64).reshape(-1, 4, 4)
    finite = np.isfinite(matrices).all(axis=(1, 2))
    linear = np.where(finite[:, None, None], matrices[:, :3, :3], 0.0)
    largest = np.abs(linear).max(axis=(1, 2), initial=0.0)
    normalised = linear / np.where(largest > 0, largest, 1.0)[:, None, None]
    singular = np.abs(np.linalg.det(normalised)) <= SINGULAR_TOLERANCE
    codes = np.full(len(matrices), KEPT, np.int8)
    codes[singular] = ZERO_SCALE
    codes[~finite] = NON_FINITE_TRANSFORM
    return codes


def sphere_reasons(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(M,) int8 reason code per sphere (centers (M, 3), radii (M,)): KEPT,
    NON_FINITE_POSITION, NON_FINITE_RADIUS, ZERO_RADIUS or NEGATIVE_RADIUS (first that applies,
    in that order)."""
    centers = np.asarray(centers, np.float64).reshape(-1, 3)
    radii = np.asarray(radii, np.float64).reshape(-1)
    codes = np.full(len(radii), KEPT, np.int8)
    with np.errstate(invalid="ignore"):
        codes[radii < 0] = NEGATIVE_RADIUS
        codes[radii == 0] = ZERO_RADIUS
    codes[~np.isfinite(radii)] = NON_FINITE_RADIUS
    codes[~np.isfinite(centers).all(axis=1)] = NON_FINITE_POSITION
    return codes


def placed_reasons(codes: np.ndarray, centers: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """``codes`` (R,) with OUT_OF_RANGE where a so far kept world primitive has a non-finite
    centre (R, 3) or a ``reach`` (R,) (its largest semi-axis bound, world units) that is not
    finite and > 0."""
    with np.errstate(invalid="ignore"):
        usable = np.isfinite(centers).all(axis=1) & np.isfinite(reach) & (reach > 0)
    return np.where((codes == KEPT) & ~usable, np.int8(OUT_OF_RANGE), codes).astype(np.int8)
