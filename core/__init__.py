"""Analytic Spheres core: exact ray tracing of spheres with numpy. Never imports bpy."""

from .intersect import intersect_spheres, occluded_spheres

__all__ = ["intersect_spheres", "occluded_spheres"]
