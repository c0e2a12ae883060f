"""The materials of a scene: a table of BSDF parameters, one row per distinct material.

Every primitive (sphere, ellipsoid, mesh triangle) carries its own base colour (``colors``:
the most common per-element input, e.g. an *Attribute* node feeding Base Color) and an index
into ``Materials`` for everything else. Row 0 is always what Cycles shows for a surface without a
material: a grey Diffuse BSDF. The add-on resolves each element's shader as Cycles would (slots,
*Set Material*, attribute-driven inputs) and stores one row per distinct parameter set.

Kinds (``kind`` column), as Cycles' shader nodes:
    DIFFUSE    Diffuse BSDF: Lambert, the base colour as albedo (roughness ignored);
    PRINCIPLED Principled BSDF: diffuse base under a dielectric specular layer (IOR, Specular IOR
               Level, Specular Tint), metallic GGX with F82-tint Fresnel, Emission on top;
    GLOSSY     Glossy BSDF: GGX reflection of the base colour, without Fresnel;
    EMISSION   Emission: no reflection, emission only.
Units: emission is radiance, W/(m²·sr) per channel (Emission Color × Strength), as Cycles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

DIFFUSE, PRINCIPLED, GLOSSY, EMISSION = range(4)
KIND_NAMES = ("DIFFUSE", "PRINCIPLED", "GLOSSY", "EMISSION")
DISTRIBUTIONS = ("GGX", "MULTI_GGX")  # Blender's Principled / Glossy distribution names

#: Column defaults: Blender's Principled BSDF defaults (base colour lives on the primitives).
DEFAULTS = {
    "kind": DIFFUSE,
    "metallic": 0.0,
    "roughness": 0.5,
    "ior": 1.5,
    "specular_ior_level": 0.5,
    "specular_tint": (1.0, 1.0, 1.0),
    "emission": (0.0, 0.0, 0.0),
    "distribution": 1,  # index into DISTRIBUTIONS
}


def _column(name: str, value, k: int, width: int | None) -> np.ndarray:
    shape = (k,) if width is None else (k, width)
    try:
        a = np.array(np.broadcast_to(np.asarray(value, np.float64), shape))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"materials.{name}: expected numbers of shape {shape}") from exc
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        raise ValueError(f"materials.{name}[{int(bad[0][0])}]: must be finite")
    return a


@dataclass
class Materials:
    """K materials (structure of arrays). kind (K,) int (DIFFUSE, PRINCIPLED, GLOSSY, EMISSION);
    metallic (K,) in [0, 1]; roughness (K,) in [0, 1] (Blender's, α = roughness²); ior (K,) > 0;
    specular_ior_level (K,) >= 0 (0.5: the IOR as is); specular_tint (K, 3); emission (K, 3)
    radiance W/(m²·sr); distribution (K,) int index into DISTRIBUTIONS; names (K,) the Blender
    material names (for messages; '' for the default). Scalars broadcast to all rows."""

    kind: Any = DIFFUSE
    metallic: Any = DEFAULTS["metallic"]
    roughness: Any = DEFAULTS["roughness"]
    ior: Any = DEFAULTS["ior"]
    specular_ior_level: Any = DEFAULTS["specular_ior_level"]
    specular_tint: Any = DEFAULTS["specular_tint"]
    emission: Any = DEFAULTS["emission"]
    distribution: Any = DEFAULTS["distribution"]
    names: Any = None

    def __post_init__(self):
        kind = np.atleast_1d(np.asarray(self.kind))
        k = len(kind)
        if k == 0:
            raise ValueError("materials: at least one row (row 0: the default diffuse)")
        if not np.issubdtype(kind.dtype, np.integer) or np.any((kind < 0) | (kind > EMISSION)):
            raise ValueError(f"materials.kind: must be ints in 0..{EMISSION}; got {kind!r}")
        self.kind = kind.astype(np.int64)
        self.metallic = np.clip(_column("metallic", self.metallic, k, None), 0.0, 1.0)
        self.roughness = np.clip(_column("roughness", self.roughness, k, None), 0.0, 1.0)
        self.ior = _column("ior", self.ior, k, None)
        if np.any(self.ior <= 0):
            raise ValueError(f"materials.ior[{int(np.argmax(self.ior <= 0))}]: must be > 0")
        self.specular_ior_level = np.maximum(
            _column("specular_ior_level", self.specular_ior_level, k, None), 0.0
        )
        self.specular_tint = np.maximum(_column("specular_tint", self.specular_tint, k, 3), 0.0)
        self.emission = np.maximum(_column("emission", self.emission, k, 3), 0.0)
        dist = np.broadcast_to(np.asarray(self.distribution), (k,)).astype(np.int64)
        if np.any((dist < 0) | (dist >= len(DISTRIBUTIONS))):
            raise ValueError("materials.distribution: must index DISTRIBUTIONS")
        self.distribution = dist
        names = [""] * k if self.names is None else [str(n) for n in self.names]
        if len(names) != k:
            raise ValueError(f"materials.names: expected {k} names; got {len(names)}")
        self.names = tuple(names)

    def __len__(self) -> int:
        return len(self.kind)

    @classmethod
    def default(cls) -> Materials:
        """One row: Cycles' surface without a material (grey Diffuse BSDF)."""
        return cls(kind=[DIFFUSE], names=[""])

    def emissive(self) -> np.ndarray:
        """(K,) bool: rows that emit light."""
        return np.any(self.emission > 0, axis=1)
