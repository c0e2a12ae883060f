"""Is this mesh a Blender UV sphere, and of how many segments x rings? Counts only, no geometry.

A UV sphere of s segments and r rings has F = s·r faces (2s triangles at the poles, s(r - 2)
quads) and V = s(r - 1) + 2 vertices; its two poles have s edges each, every other vertex 4.
"""

from __future__ import annotations

import numpy as np

from .spherefit import MeshArrays


def uv_tessellation(m: MeshArrays, k: int = 1) -> tuple[int, int] | None:
    """(segments, rings) when mesh ``m`` is k equal UV spheres (Blender's primitive), else None:
    s = (F - V)/k + 2, the face sides and the vertex valences must match exactly (2k poles of
    valence s, every other vertex of valence 4)."""
    v, f = len(m.vertices), len(m.loop_total)
    if k < 1 or v % k or f % k:
        return None
    v, f = v // k, f // k
    s = f - v + 2
    if s < 3 or f % s or f // s < 2:
        return None
    r = f // s
    sides = np.asarray(m.loop_total)
    if np.count_nonzero(sides == 3) != 2 * s * k or np.count_nonzero(sides == 4) != s * (r - 2) * k:
        return None
    valence = np.bincount(np.asarray(m.edges, np.int64).ravel(), minlength=len(m.vertices))
    poles = np.count_nonzero(valence == s)
    others = np.count_nonzero(valence == 4)
    if (s != 4 and (poles != 2 * k or others != (v - 2) * k)) or (s == 4 and others != v * k):
        return None
    return s, r
