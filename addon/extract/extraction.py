"""extract(depsgraph): the core scene of a Blender depsgraph, with what the backends need."""

from __future__ import annotations

import time

import numpy as np

from ..core import scene as core_scene
from ..core.detect.instances import SkippedSpheres, place_spheres
from ..core.detect.renderable import INSTANCE_REASONS, REASONS
from . import bulk, iterating
from .camera import camera_from_blender
from .collector import InstanceCollector
from .errors import ExtractionError
from .records import DroppedSpheres, Extraction, SphereMesh
from .styles import primitive_styles, triangle_styles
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


def _sphere_meshes(collector: InstanceCollector, table, kept: np.ndarray) -> list[SphereMesh]:
    """One SphereMesh per catalog entry fitted to a mesh that has instances (of those ``kept``
    (N,) bool: the instances whose matrix can be rendered)."""
    found = []
    for entry_id, entry in enumerate(collector.catalog.entries):
        if entry.mesh is None:
            continue
        chosen = np.flatnonzero((table.entries == entry_id) & kept)
        if len(chosen):
            found.append(
                SphereMesh(
                    entry.mesh,
                    table.matrices[chosen],
                    triangle_styles(
                        collector,
                        entry.mesh,
                        table.bindings[chosen],
                        table.batches[chosen],
                        table.batch_rows[chosen],
                    ),
                    table.pass_index[chosen],
                    chosen,
                )
            )
    return found


def _expanded(styles) -> tuple[np.ndarray, np.ndarray]:
    """(colors, materials) per triangle of a TriangleStyles (hybrid renders trace them all)."""
    return styles.colors, styles.materials


def _styled(collector: InstanceCollector, table, placed):
    """The placed spheres and ellipsoids with their resolved base colours and material rows."""
    spheres, ellipsoids = placed.spheres, placed.ellipsoids
    components = np.concatenate([placed.sphere_source, placed.ellipsoid_source])
    instances = np.concatenate([spheres.object_id, ellipsoids.object_id])
    colors, rows = primitive_styles(collector, table, components, instances)
    s = len(spheres)
    spheres.colors, spheres.material = colors[:s], rows[:s]
    ellipsoids.colors, ellipsoids.material = colors[s:], rows[s:]
    return spheres, ellipsoids


def _tessellations(catalog, placed) -> np.ndarray:
    """(S + E, 2) int64 (segments, rings) of the placed spheres, then ellipsoids: all (0, 0)
    where no entry came from a UV sphere (point clouds), as zeros whose pages stay untouched."""
    if all(entry.tessellations is None for entry in catalog.entries):
        return np.zeros((len(placed.sphere_source) + len(placed.ellipsoid_source), 2), np.int64)
    local = catalog.local_tessellations()
    return np.concatenate([local[placed.sphere_source], local[placed.ellipsoid_source]])


def _dropped(skipped: SkippedSpheres, instance_names: np.ndarray, names: list[str]) -> list:
    """DroppedSpheres per (reason, object name) of the spheres a placement left out, in reason
    order then name order of first appearance; instance_names (N,) int index into ``names``."""
    if not len(skipped):
        return []
    name = instance_names[skipped.instance]
    groups, group_of, spheres = np.unique(
        np.stack([skipped.reason.astype(np.int64), name]), axis=1, return_inverse=True,
        return_counts=True,
    )  # fmt: skip
    group_of = group_of.reshape(-1)
    pairs = np.unique(np.stack([group_of, skipped.instance]), axis=1)  # (group, instance)
    instances = np.bincount(pairs[0], minlength=groups.shape[1])
    found = []
    for g, (reason, name_id) in enumerate(groups.T.tolist()):
        count = instances[g] if reason in INSTANCE_REASONS else spheres[g]
        found.append(DroppedSpheres(REASONS[reason], names[name_id], int(count), int(spheres[g])))
    return found


def left_out_effects(scene) -> list[str]:
    """One note per effect the scene's render settings ask for that is not rendered."""
    notes = []
    if scene.render.use_motion_blur:
        notes.append("motion blur is not rendered")
    return notes


def extract(
    depsgraph, tolerance: float = 1e-4, percentage: int | None = None, camera_object=None
) -> Extraction:
    """The core scene of an evaluated depsgraph (render or viewport). ``percentage`` overrides
    the scene's resolution percentage; ``camera_object`` the scene camera (e.g. the render
    engine's camera_override). Raises ExtractionError for a scene without camera (or with an
    unsupported light); a scene without spheres is no error (``Extraction.warning`` says so),
    and instances or spheres that cannot be rendered are left out (``Extraction.dropped``)."""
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
            np.zeros((len(table.entries), 3)),  # colours: resolved per element below
            table.pass_index,
        )
        spheres, ellipsoids = _styled(collector, table, placed)
        tessellations = _tessellations(collector.catalog, placed)
        mesh_instances = _sphere_meshes(collector, table, placed.instance_kept)
        dropped = _dropped(placed.skipped, table.name_ids, collector.names)
    else:
        spheres, ellipsoids = core_scene.Spheres.empty(), core_scene.Ellipsoids.empty()
        tessellations = np.zeros((0, 2), np.int64)
        mesh_instances, dropped = [], []
    other_meshes = collector.other_meshes(
        len(table.entries),
        lambda mesh, bindings, batches, rows: _expanded(
            triangle_styles(collector, mesh, bindings, batches, rows)
        ),
    )
    notes = left_out_effects(scene)
    world = world_from_blender(scene.world, scene.render.film_transparent, notes)
    materials = collector.resolver.materials()
    result = Extraction(
        scene=core_scene.Scene(camera, spheres, ellipsoids, lights, world, materials),
        names=collector.names,
        instance_names=table.name_ids,
        skipped=list(collector.skipped),
        reasons=dict(collector.skipped),
        notes=notes,
        seconds=time.perf_counter() - start,
        bulk_instances=collector.bulk_instances,
        mesh_instances=mesh_instances,
        other_meshes=other_meshes,
        tessellations=tessellations,
        keep_alive=collector.keep_alive + collector.instance_sources,
        dropped=dropped,
        material_warnings=list(collector.resolver.warnings),
    )
    return result
