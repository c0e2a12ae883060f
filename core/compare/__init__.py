"""Analytic spheres against their meshes: Blender's UV sphere and its bounds, the per-pixel
error report, the comparison use case and its heatmaps."""
