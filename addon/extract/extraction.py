"""extract(depsgraph): the core scene of a Blender depsgraph, with what the backends need."""

from __future__ import annotations

import time

import numpy as np

from ..core import scene as core_scene
from ..core.instances import place_spheres
from . import bulk, iterating
from .camera import camera_from_blender
from .collector import InstanceCollector
from .errors import ExtractionError
from .records import Extraction, SphereMesh
from .visibility import RenderVisibility
from .world import world_from_blender


def _collect(depsgraph, tolerance: float) -> tuple[InstanceCollector, list]:
    """(collector, lights) of the bulk path, or of the iterator where the bulk path gives up."""
    render_mode = getattr(depsgraph, "mode", "VIEWPORT") == "RENDER"
    visibility = RenderVisibility(depsgraph.view_layer, render_mode)
    collector = InstanceCollector(tolerance)
    lights: list = []
    if not bulk.collect_bulk(collector, depsgraph, visibility, lights):
        collector, lights = InstanceCollector(tolerance), []
        iterating.collect_iterating(collector, depsgraph, visibility, lights)
    return collector, lights


def _sphere_meshes(collector: InstanceCollector, table) -> list[SphereMesh]:
    """One SphereMesh per catalog entry fitted to a mesh that has instances."""
    found = []
    for entry_id, entry in enumerate(collector.catalog.entries):
        if entry.mesh is None:
            continue
        chosen = np.flatnonzero(table.entries == entry_id)
        if len(chosen):
            found.append(
                SphereMesh(
                    entry.mesh,
                    table.matrices[chosen],
                    table.colors[chosen],
                    table.pass_index[chosen],
                    chosen,
                )
            )
    return found


def left_out_effects(scene) -> list[str]:
    """One note per effect the scene's render settings ask for that is not rendered."""
    notes = []
    if scene.render.use_motion_blur:
        notes.append("motion blur is not rendered")
    return notes


def extract(
    depsgraph,
    tolerance: float = 1e-4,
    percentage: int | None = None,
    camera_object=None,
    require_spheres: bool = True,
) -> Extraction:
    """The core scene of an evaluated depsgraph (render or viewport). ``percentage`` overrides
    the scene's resolution percentage; ``camera_object`` the scene camera (e.g. the render
    engine's camera_override). Raises ExtractionError for a scene without camera or spheres."""
    start = time.perf_counter()
    scene = depsgraph.scene
    camera_object = camera_object or scene.camera
    if camera_object is None:
        raise ExtractionError("The scene has no camera: add one and make it the active camera")
    camera_object = camera_object.evaluated_get(depsgraph)
    camera = camera_from_blender(camera_object, scene.render, percentage)
    collector, lights = _collect(depsgraph, tolerance)
    table = collector.instance_table()
    if len(table.entries):
        placed = place_spheres(
            table.matrices,
            table.entries,
            collector.catalog.local_spheres(),
            table.colors,
            table.pass_index,
        )
        spheres, ellipsoids = placed.spheres, placed.ellipsoids
        local = collector.catalog.local_tessellations()
        tessellations = np.concatenate(
            [local[placed.sphere_source], local[placed.ellipsoid_source]]
        )
        mesh_instances = _sphere_meshes(collector, table)
    else:
        spheres, ellipsoids = core_scene.Spheres.empty(), core_scene.Ellipsoids.empty()
        tessellations = np.zeros((0, 2), np.int64)
        mesh_instances = []
    other_meshes = collector.other_meshes(len(table.entries))
    world = world_from_blender(scene.world, scene.render.film_transparent)
    result = Extraction(
        scene=core_scene.Scene(camera, spheres, ellipsoids, lights, world),
        names=collector.names,
        instance_names=table.name_ids,
        skipped=list(collector.skipped),
        reasons=dict(collector.skipped),
        notes=left_out_effects(scene),
        seconds=time.perf_counter() - start,
        bulk_instances=collector.bulk_instances,
        mesh_instances=mesh_instances,
        other_meshes=other_meshes,
        tessellations=tessellations,
        keep_alive=collector.keep_alive,
    )
    if require_spheres and result.primitive_count == 0:
        detail = result.skipped_summary()
        raise ExtractionError("No spheres found in the scene" + (f": {detail}" if detail else ""))
    return result
