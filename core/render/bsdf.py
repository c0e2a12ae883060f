"""BSDFs at shading points: what a surface reflects towards the viewer, per light direction.

A ``SurfaceBsdf`` holds N shading points (unit normals n (N, 3) facing the viewer, unit
directions wo (N, 3) towards it) and their material parameters (core.materials) and answers:
    eval(wi)   -> (f·cos θi (N, 3), pdf (N,)): the BSDF times the cosine at unit light
                  directions wi (N, 3), and the solid-angle pdf with which ``sample`` picks them;
    sample(u)  -> (wi (N, 3), pdf (N,)): directions drawn from the BSDF with uniforms u (N, 3)
                  (u[:, 2] picks the lobe of a layered BSDF; pdf is the mixture's, as eval's);
    lambert    -> bool: every point is a Lambert surface (cosine sampling is then exact importance
                  sampling, and f·cos = albedo·cos θ/π);
    emission   -> (N, 3) radiance each point emits towards the viewer, W/(m²·sr).
Radiance from a light of radiance L along wi is then f·cos · L · V.
"""

from __future__ import annotations

import numpy as np

from .. import lights as lt
from ..materials import Materials


class SurfaceBsdf:
    """The BSDFs of N shading points (see the module docstring). Only Lambert surfaces so far:
    the base colour as albedo."""

    def __init__(self, materials: Materials, rows, base_color, normals, wo):
        self.n = np.asarray(normals, np.float64)
        self.wo = np.asarray(wo, np.float64)
        self.albedo = np.asarray(base_color, np.float64)
        self.rows = np.asarray(rows, np.int64)
        self.emission = np.take(materials.emission, self.rows, axis=0)
        self.lambert = True

    def __len__(self) -> int:
        return len(self.n)

    def eval(self, wi):
        """(f·cos θi (N, 3), pdf (N,)) at unit directions wi (N, 3); zero below the surface."""
        cos = np.maximum(np.einsum("ij,ij->i", self.n, wi), 0.0)
        return self.albedo * (cos / np.pi)[:, None], cos / np.pi

    def sample(self, u):
        """(wi (N, 3), pdf (N,)): cosine-weighted directions from uniforms u (N, 3)."""
        wi = lt.cosine_hemisphere(self.n, u[:, :2], lt.orthonormal_basis(self.n))
        cos = np.maximum(np.einsum("ij,ij->i", self.n, wi), 0.0)
        return wi, cos / np.pi
