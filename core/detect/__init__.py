"""Blender's data turned into spheres without Blender: the sphere fit of a mesh, UV-sphere
recognition, instances placed into world spheres and ellipsoids, and what cannot be rendered."""
