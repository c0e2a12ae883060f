"""The rendered frame: Blender's standard passes, and the ONE place that defines row order.

Frame arrays are numpy images with row 0 at the TOP (as matplotlib / imageio expect). Blender's
Render Result and Image pixels start at the BOTTOM row; ``to_blender`` / ``from_blender`` are the
only conversions, used by the add-on (pass.rect.foreach_set, image.pixels.foreach_set) and tests.

Passes (float32 unless noted), as Cycles writes them:
* combined (H, W, 4): linear scene-referred RGBA, alpha = coverage (film transparent: background
  alpha 0); averaged over the pixel's samples (pixel-filter importance sampled).
* depth (H, W): Blender's Z pass, distance along the camera's view axis; background 1e10.
* normal (H, W, 3): world-space unit normal, averaged over samples; background 0.
* index_ob (H, W): the object's pass index (IndexOB); background 0.
* sphere_id (H, W) int32: our instance / sphere id; background -1.
Depth, IndexOB and sphere id come from the pixel's first sample, as Cycles takes them from its
first sample (not anti-aliased).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BACKGROUND_DEPTH = 1e10  # what Cycles writes into the Z pass where nothing is hit

# Blender pass name -> (Frame attribute, channels). Blender 4.2 names the object index pass
# "IndexOB"; 5.0's multilayer EXR calls it "Object Index".
BLENDER_PASSES = {
    "Combined": ("combined", 4),
    "Depth": ("depth", 1),
    "Normal": ("normal", 3),
    "IndexOB": ("index_ob", 1),
    "Object Index": ("index_ob", 1),
}


@dataclass
class Frame:
    """A rendered image with its passes (see module docstring); passes not rendered are None."""

    width: int
    height: int
    combined: np.ndarray
    depth: np.ndarray | None = None
    normal: np.ndarray | None = None
    index_ob: np.ndarray | None = None
    sphere_id: np.ndarray | None = None

    @classmethod
    def allocate(cls, width: int, height: int, passes, filled: bool = True) -> Frame:
        """A frame with the named passes, holding background values (filled=False: undefined,
        for a caller that writes every pixel)."""

        def make(name, shape, fill, dtype=np.float32):
            if name not in passes:
                return None
            return np.full(shape, fill, dtype=dtype) if filled else np.empty(shape, dtype)

        return cls(
            width=width,
            height=height,
            combined=(np.zeros if filled else np.empty)((height, width, 4), np.float32),
            depth=make("depth", (height, width), BACKGROUND_DEPTH),
            normal=make("normal", (height, width, 3), 0.0),
            index_ob=make("index_ob", (height, width), 0.0),
            sphere_id=make("sphere_id", (height, width), -1, np.int32),
        )

    def blender_pass(self, name: str) -> np.ndarray:
        """Pass ``name`` (a Blender pass name, see BLENDER_PASSES) as Blender's flat float32
        buffer: bottom row first, channels interleaved, length width·height·channels."""
        if name not in BLENDER_PASSES:
            raise ValueError(f"unknown pass {name!r}; known: {sorted(BLENDER_PASSES)}")
        attr, _ = BLENDER_PASSES[name]
        image = getattr(self, attr)
        if image is None:
            raise ValueError(f"pass {name!r} was not rendered (settings.passes)")
        return to_blender(image)


def to_blender(image: np.ndarray) -> np.ndarray:
    """(H, W) or (H, W, C) top-first image → flat float32 buffer, bottom row first."""
    return np.ascontiguousarray(image[::-1], dtype=np.float32).reshape(-1)


def from_blender(buffer, width: int, height: int, channels: int) -> np.ndarray:
    """Blender's flat buffer (bottom row first) → (H, W, C) float32 image, top row first
    ((H, W) when channels = 1)."""
    a = np.asarray(buffer, dtype=np.float32)
    if a.size != width * height * channels:
        raise ValueError(
            f"buffer has {a.size} values; expected {width}x{height}x{channels} = "
            f"{width * height * channels}"
        )
    a = a.reshape(height, width, channels)[::-1]
    return np.ascontiguousarray(a[..., 0] if channels == 1 else a)
