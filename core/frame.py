"""The rendered frame: the passes of ``core.passes`` as numpy images, and the ONE place that
defines row order.

Frame arrays are numpy images with row 0 at the TOP (as matplotlib / imageio expect). Blender's
Render Result and Image pixels start at the BOTTOM row; ``to_blender`` / ``from_blender`` are the
only conversions, used by the add-on (pass.rect.foreach_set, image.pixels.foreach_set), the
scripts and the tests.

Passes (``core.passes.PASSES``; float32 unless the spec says otherwise), as Cycles writes them:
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

from dataclasses import dataclass, field

import numpy as np

from . import passes as registry

BACKGROUND_DEPTH = registry.by_key("depth").background  # Cycles' Z where nothing is hit


class PassImages:
    """Reads a pass of ``self.passes`` (key → image) as an attribute: ``frame.depth`` is
    ``frame.passes.get("depth")``, None for a pass not rendered; other names raise
    AttributeError."""

    def __getattr__(self, key: str):
        if key not in registry.KEYS:
            raise AttributeError(f"{type(self).__name__} has no pass or attribute {key!r}")
        return self.__dict__.get("passes", {}).get(key)


@dataclass
class Frame(PassImages):
    """A rendered image: ``passes`` maps a pass key (core.passes) to its (H, W[, C]) array, rows
    from the top. ``frame.depth`` and the like read a pass by key: None for a pass not rendered."""

    width: int
    height: int
    passes: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def allocate(cls, width: int, height: int, keys, filled: bool = True) -> Frame:
        """A frame with the passes ``keys``, holding background values (filled=False: undefined,
        for a caller that writes every pixel)."""
        images = {}
        for key in keys:
            spec = registry.by_key(key)
            shape = spec.shape(height, width)
            images[key] = (
                np.full(shape, spec.background, spec.dtype)
                if filled
                else np.empty(shape, spec.dtype)
            )
        return cls(width=width, height=height, passes=images)

    def blender_pass(self, name: str) -> np.ndarray:
        """Pass ``name`` (a Blender pass name of any version, core.passes) as Blender's flat
        float32 buffer: bottom row first, channels interleaved, length width·height·channels."""
        spec = registry.by_blender_name(name)
        if spec is None:
            known = sorted({n for s in registry.PASSES for _, n in s.blender_names})
            raise ValueError(f"unknown pass {name!r}; known: {known}")
        image = self.passes.get(spec.key)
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
