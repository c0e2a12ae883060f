"""Geometry-nodes objects read in bulk from their evaluated geometry (Blender 4.5+:
``Object.evaluated_geometry``): the own point cloud, and the instances of plain mesh / point
cloud references with one transform read for all."""

from __future__ import annotations

import bpy
import numpy as np

from .collector import InstanceCollector
from .overrides import NEVER_REASON, override_mode
from .sources import SPHERE_SOURCES, is_sphere_source, traced_as_triangles


def _reference_entries(
    collector: InstanceCollector, host, geometry
) -> tuple[list[int | str], list, list] | None:
    """(entry ids, not-analytic meshes, material bindings) of a geometry's instance references,
    or None when one is not a plain mesh / point cloud geometry or object (collections, nested
    instances: use the iterator). The second list holds, per reference, the mesh datablock whose
    triangles hybrid renders trace (not a sphere, or override Never), else None; the third the
    binding of its spheres (collector.object_style)."""
    entries = []
    others = []
    bindings = []
    references = geometry.instance_references()
    collector.keep_alive.append(references)
    for i, ref in enumerate(references):
        if isinstance(ref, bpy.types.Object):
            if not is_sphere_source(ref.type) or ref.is_instancer:
                return None
            mode = override_mode(ref.original)
            if mode == "NEVER":
                entries.append(NEVER_REASON)
            else:
                entries.append(SPHERE_SOURCES[ref.type].entry(collector.catalog, ref.data, mode))
            is_mesh = traced_as_triangles(ref.type, ref.data)
            others.append(ref.data if is_mesh and isinstance(entries[-1], str) else None)
            bindings.append(collector.object_style(ref.original, ref.data)[0])
            continue
        if not isinstance(ref, bpy.types.GeometrySet) or ref.instances_pointcloud() is not None:
            return None
        parts = []
        data = []
        mode = override_mode(host.original)
        other = None
        if ref.mesh is not None and len(ref.mesh.vertices):
            parts.append(collector.catalog.mesh_entry(ref.mesh, mode))
            data.append(ref.mesh)
            if mode == "NEVER" or isinstance(parts[-1], str):
                other = ref.mesh
        others.append(other)
        if ref.pointcloud is not None and len(ref.pointcloud.points):
            parts.append(collector.catalog.pointcloud_entry(ref.pointcloud))
            data.append(ref.pointcloud)
        bindings.append(
            collector.object_style(host.original, tuple(data), host.original)[0] if data else 0
        )
        if mode == "NEVER":
            parts = [NEVER_REASON]
        bad = [p for p in parts if isinstance(p, str)]
        if not parts:
            entries.append("empty geometry")
        elif bad:
            entries.append(bad[0])
        elif len(parts) == 1:
            entries.append(parts[0])
        else:
            entries.append(
                collector.catalog.combined_entry(("GEOMETRY", host.as_pointer(), i), parts)
            )
    return entries, others, bindings


def read_geometry_nodes(collector: InstanceCollector, obj) -> bool:
    """Read a geometry-nodes object's evaluated point cloud and instances in bulk; False when
    its instances need the depsgraph iterator."""
    geometry = obj.evaluated_geometry()
    collector.keep_alive.append(geometry)
    instances = geometry.instances_pointcloud()
    references = None
    if instances is not None and len(instances.points):
        found = _reference_entries(collector, obj, geometry)
        if found is None:
            return False
        references, other_meshes, bindings = found
    name = obj.original.name
    mode = override_mode(obj.original)
    pointcloud = geometry.pointcloud
    if pointcloud is not None and len(pointcloud.points) and mode != "NEVER":
        entry = collector.catalog.pointcloud_entry(pointcloud)
        if isinstance(entry, str):
            collector.skip(name, entry)
        else:
            binding, pass_index = collector.object_style(obj.original, pointcloud)
            collector.add(
                np.array(obj.matrix_world, dtype=np.float64), entry, binding, pass_index, name
            )
    if references is None:
        return True
    n = len(instances.points)
    flat = np.empty(n * 16, np.float32)
    instances.attributes["instance_transform"].data.foreach_get("value", flat)
    local = flat.reshape(n, 4, 4).transpose(0, 2, 1).astype(np.float64)  # stored column-major
    reference = np.zeros(n, np.int32)
    if ".reference_index" in instances.attributes:
        instances.attributes[".reference_index"].data.foreach_get("value", reference)
    # host @ local[n] for every n as one BLAS product: (n*4, 4) rows of columns.
    host = np.array(obj.matrix_world, dtype=np.float64)
    columns = local.transpose(0, 2, 1).reshape(-1, 4) @ host.T
    world = columns.reshape(n, 4, 4).transpose(0, 2, 1)
    pass_index = collector.object_style(obj.original, obj.data)[1]
    source = collector.instance_source(instances)
    for r, entry in enumerate(references):
        chosen = reference == r
        if not chosen.any():
            continue
        rows = np.flatnonzero(chosen)
        if isinstance(entry, str):
            if entry != NEVER_REASON:
                collector.skip(name, entry)
            if other_meshes[r] is not None:
                collector.add_others(
                    other_meshes[r], obj.original, world[chosen], name, (source, rows)
                )
            continue
        collector.add_batch(world[chosen], np.full(len(rows), entry), bindings[r], pass_index,
                            name, (source, rows))  # fmt: skip
    return True
