"""The rays of a camera's pixel grid, affine in the pixel coordinates, and per-pixel bounds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RayGrid:
    """The rays of a pixel grid, affine in the pixel coordinates.

    Ray (x, y), x in [0, width), y in [0, height) (row y = 0 first):
        origin    = origin    + x·origin_dx    + y·origin_dy
        direction = direction + x·direction_dx + y·direction_dy
    A pinhole camera has origin_dx = origin_dy = 0; an orthographic one direction_dx =
    direction_dy = 0. Sub-pixel offsets are folded into ``origin`` / ``direction``. All vectors
    (3,) float64; t is in units of the direction.
    """

    origin: np.ndarray
    origin_dx: np.ndarray
    origin_dy: np.ndarray
    direction: np.ndarray
    direction_dx: np.ndarray
    direction_dy: np.ndarray
    width: int
    height: int

    @property
    def pinhole(self) -> bool:
        return not (np.any(self.origin_dx) or np.any(self.origin_dy))

    def vectors(self) -> np.ndarray:
        """(6, 3) float64: origin, origin_dx, origin_dy, direction, direction_dx, direction_dy
        (what compiled kernels take in place of the record)."""
        return np.array(
            [
                self.origin,
                self.origin_dx,
                self.origin_dy,
                self.direction,
                self.direction_dx,
                self.direction_dy,
            ],
            dtype=np.float64,
        )

    def rays(self, rows: slice = slice(None)):
        """Materialised (origins (K, 3), directions (K, 3)) of the given rows, row-major."""
        ys = np.arange(self.height, dtype=np.float64)[rows]
        xs = np.arange(self.width, dtype=np.float64)
        y, x = np.meshgrid(ys, xs, indexing="ij")
        x = x.reshape(-1, 1)
        y = y.reshape(-1, 1)
        o = self.origin + x * self.origin_dx + y * self.origin_dy
        d = self.direction + x * self.direction_dx + y * self.direction_dy
        return o, d


def pixel_table(values, height: int, width: int, dtype) -> np.ndarray | None:
    """A scalar or per-pixel (H·W,) / (H, W) bound as an (H, W) array (None for a scalar)."""
    arr = np.asarray(values, dtype=dtype)
    if arr.ndim == 0:
        return None
    if arr.size != height * width:
        raise ValueError(f"t_min/t_max must be scalars or have {height * width} values")
    return arr.reshape(height, width)
