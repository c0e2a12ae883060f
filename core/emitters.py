"""Emissive spheres as lights: what lets them light other surfaces, as Cycles' emissive objects do.

A sphere of radius r whose material emits radiance L (W/(m²·sr) per channel, core.materials) is,
seen from any point outside it, exactly Cycles' point light of radius r without soft falloff (a
uniformly emitting sphere, core.lights): its power is P = L · π · 4π r² (W), and a point at
distance d, whose cap of the sphere (half-angle α, sin α = r/d) lies above its horizon, receives
E = π L sin²α cos θ = P cos θ / (4π d²). Each emissive sphere therefore becomes one
``PointLight(position=c, radius=r, soft_falloff=False)``, sampled over its visible cap with
``RenderSettings.light_samples`` soft-shadow samples, as the renderer samples any sphere light.
Its samples lie just off its surface (core.lights.sample_lift), so its shadow rays never meet
the sphere they come from; other spheres between it and a receiver block them, and points on its
own surface receive nothing from it (a sphere does not light itself).

Not lit from here: emissive ellipsoids (non-uniformly scaled spheres). A sphere of the same
volume would poke through the ellipsoid, which would shadow that sphere's own samples; they are
left out with a warning (they still show their emission to the camera).

Cost: one light per emissive sphere, each tracing ``light_samples`` shadow rays per shading
point (and, in the analytic backend, one kept cube map per light), so render time grows linearly
with the number of emitters.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .scene import PointLight, Scene


def emitter_lights(scene: Scene) -> tuple[PointLight, ...]:
    """One sphere light per emissive sphere of ``scene`` (see the module docstring), in sphere
    order: colour L / max(L), energy 4π² r² max(L) (W), radius r, no soft falloff."""
    materials, spheres = scene.materials, scene.spheres
    emissive = materials.emissive()
    if np.any(emissive[scene.ellipsoids.material]):
        count = int(np.count_nonzero(emissive[scene.ellipsoids.material]))
        warnings.warn(
            f"{count} emissive ellipsoids light nothing (only emissive spheres do)", stacklevel=2
        )
    rows = np.flatnonzero(emissive[spheres.material])
    radiance = materials.emission[spheres.material[rows]]  # (K, 3) W/(m²·sr)
    peak = radiance.max(axis=1)
    radii = spheres.radii[rows]
    energy = 4 * np.pi**2 * radii * radii * peak
    lights = []
    for i, row in enumerate(rows):
        matrix = np.eye(4)
        matrix[:3, 3] = spheres.centers[row]
        lights.append(
            PointLight(
                matrix,
                color=radiance[i] / peak[i],
                energy=float(energy[i]),
                radius=float(radii[i]),
                soft_falloff=False,
            )
        )
    return tuple(lights)


def scene_with_emitters(scene: Scene) -> Scene:
    """``scene`` with a light appended for each of its emissive spheres (``emitter_lights``);
    the scene itself when nothing emits."""
    extra = emitter_lights(scene)
    if not extra:
        return scene
    return replace(scene, lights=(*scene.lights, *extra))
