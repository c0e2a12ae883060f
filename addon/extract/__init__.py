"""Blender scene -> core scene: spheres, ellipsoids, camera, lights and world from a depsgraph.

Every object instance the depsgraph evaluates (plain objects, linked duplicates, array modifiers,
collection instances, particles, geometry-nodes instances, point clouds) is matched against a
catalog of each datablock's spheres (``catalog.py``, fitted by core.detect.spherefit), then placed
in world space by core.detect.instances. Geometry-nodes instances are read in bulk from the
evaluated geometry (``bulk.py``, Blender 4.5+) when the scene has no other instancer; otherwise,
and on older Blender, ``depsgraph.object_instances`` is iterated (``iterating.py``).

Visibility follows Cycles' render visibility (``visibility.py``), also for a viewport depsgraph.
Mesh objects that are not analytic are kept per instance in ``Extraction.others()`` for hybrid
renders; the analytic ones' own triangles in ``Extraction.triangles()`` for the mesh backend;
``Extraction.tessellations`` holds each primitive's UV-sphere (segments, rings).

Materials follow Cycles (``materials.py``, ``shader_nodes.py``): every sphere, ellipsoid and
traced triangle gets its own base colour and a row of ``Scene.materials``; what a material asks
for that is not rendered is listed in ``Extraction.material_warnings``.
"""

from .camera import camera_from_blender, camera_from_projection
from .errors import ExtractionError
from .extraction import extract
from .lights import light_from_blender
from .overrides import OVERRIDE_ITEMS, OVERRIDE_PROPERTY
from .pointcloud_source import DEFAULT_POINT_RADIUS
from .records import Extraction, OtherMesh, SphereMesh
from .sources import SPHERE_SOURCES, is_sphere_source
from .visibility import RenderVisibility, viewport_hidden_names, viewport_hidden_summary
from .world import world_from_blender

__all__ = [
    "DEFAULT_POINT_RADIUS",
    "OVERRIDE_ITEMS",
    "OVERRIDE_PROPERTY",
    "SPHERE_SOURCES",
    "Extraction",
    "ExtractionError",
    "OtherMesh",
    "RenderVisibility",
    "SphereMesh",
    "camera_from_blender",
    "camera_from_projection",
    "extract",
    "is_sphere_source",
    "light_from_blender",
    "viewport_hidden_names",
    "viewport_hidden_summary",
    "world_from_blender",
]
