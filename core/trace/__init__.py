"""Rays against spheres: the exact root solver, ray sets, the strategies that find each ray's
candidates (brute force, a uniform grid, camera pixel grids, cube maps around one point,
parallel bundles) and the public queries that choose between them (``intersect``)."""
