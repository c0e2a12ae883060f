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

Many emitters: a light per emissive sphere costs ``light_samples`` shadow rays per shading point
each (measured at 64 × 48 pixels, 1 sample, 4 light samples: 1.8 s for 100 emitters, 48 s for
1000; as sphere sets 0.06 s and 0.07 s). Beyond SEPARATE_EMITTERS emissive spheres, the spheres
of each emissive material (one radiance) become one ``SphereLights`` instead, whose every sample
picks one of them in proportion to its power: the cost is then that of one light per emissive
material, whatever the number of spheres, and the noise grows where a few near emitters outshine
the rest (a light tree would pick by distance too; not done).
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .scene import PointLight, Scene, SphereLights

SEPARATE_EMITTERS = 8  # up to this many emissive spheres, each is a light of its own


def emitter_lights(scene: Scene) -> tuple:
    """The lights of the emissive spheres of ``scene`` (see the module docstring): up to
    SEPARATE_EMITTERS of them, one PointLight each, in sphere order (colour L / max(L), energy
    4π² r² max(L) W, radius r, no soft falloff); more, one SphereLights per emissive material."""
    materials, spheres = scene.materials, scene.spheres
    emissive = materials.emissive()
    note = left_out_note(scene)
    if note:
        warnings.warn(note, stacklevel=2)
    rows = np.flatnonzero(emissive[spheres.material])
    if len(rows) > SEPARATE_EMITTERS:
        return tuple(
            sphere_set(spheres.centers[members], spheres.radii[members], materials.emission[m])
            for m in np.unique(spheres.material[rows])
            for members in [rows[spheres.material[rows] == m]]
        )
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


def left_out_note(scene: Scene) -> str:
    """What of the scene's emission lights nothing: '' or e.g. '2 emissive ellipsoids light
    nothing (only emissive spheres do)'."""
    count = int(np.count_nonzero(scene.materials.emissive()[scene.ellipsoids.material]))
    return f"{count} emissive ellipsoids light nothing (only emissive spheres do)" if count else ""


def sphere_set(centers, radii, radiance) -> SphereLights:
    """Spheres (K, 3), (K,) emitting one radiance (3,) W/(m²·sr) as one SphereLights."""
    peak = float(np.max(radiance))
    energy = 4 * np.pi**2 * float(np.sum(radii * radii)) * peak
    return SphereLights(
        color=np.asarray(radiance) / peak, energy=energy, centers=centers, radii=radii
    )


def scene_with_emitters(scene: Scene) -> Scene:
    """``scene`` with the lights of its emissive spheres (``emitter_lights``) appended; the
    scene itself when nothing emits or when they are already appended (so calling it twice,
    e.g. by a caller and again by the renderer, adds them once)."""
    extra = emitter_lights(scene)
    k = len(extra)
    have = scene.lights[len(scene.lights) - k :] if k else ()
    if not extra or (len(have) == k and all(map(same_light, have, extra))):
        return scene
    return replace(scene, lights=(*scene.lights, *extra))


def same_light(a, b) -> bool:
    """True when lights a and b are of one type with equal fields (arrays compared whole)."""
    if type(a) is not type(b):
        return False
    fields = vars(a)
    return all(np.array_equal(fields[name], value) for name, value in vars(b).items())
