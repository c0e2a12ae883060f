"""The general path over a depsgraph: every entry of ``depsgraph.object_instances``.

The iterator hands out one reused temporary object per instance: decisions are cached per
(data, original object, top level), so an instance costs a few attribute reads and a matrix
copy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collector import InstanceCollector
from .lights import light_from_blender
from .objects import is_other_mesh, resolve_object
from .overrides import override_mode
from .records import ResolvedInstance
from .sources import is_sphere_source
from .visibility import RenderVisibility


class _Ignored:
    """Decision: the entry is not traced (not a sphere source or light, invisible, empty)."""


class _Light:
    """Decision: the entry is a light."""


@dataclass
class _OtherMesh:
    """Decision: a mesh instance that is not analytic; its triangles go to hybrid renders."""

    mesh: object
    original: object
    name: str


def collect_iterating(
    collector: InstanceCollector, depsgraph, visibility: RenderVisibility, lights: list
) -> None:
    """Fill ``collector`` and ``lights`` from ``depsgraph.object_instances``."""
    decisions: dict[tuple, object] = {}
    for inst in depsgraph.object_instances:
        obj = inst.object
        data = obj.data
        if data is None:
            continue
        top_level = not inst.is_instance
        if top_level and not visibility.shows_instancer(inst):
            continue
        original = obj.original
        parent = None if top_level else inst.parent
        instancer = parent.original if parent is not None else None
        key = (data.as_pointer(), original.as_pointer(), top_level,
               instancer.as_pointer() if instancer is not None else 0)  # fmt: skip
        decision = decisions.get(key)
        if decision is None:
            decision = decisions[key] = _decide(collector, obj, data, original, top_level,
                                                visibility, instancer)  # fmt: skip
        if decision is _Ignored:
            continue
        if decision is _Light:
            lights.append(light_from_blender(data, np.array(inst.matrix_world, dtype=np.float64)))
            continue
        if isinstance(decision, _OtherMesh):
            collector.add_other(decision.mesh, decision.original, inst.matrix_world, decision.name)
            continue
        source = None
        if parent is not None and collector.resolver.reads_instancer(decision.binding):
            source = _instance_row(collector, inst, parent)
        collector.add_resolved(inst.matrix_world, decision, source)  # copied: the iterator reuses


FIRST_LEVEL_END = 2147483647  # persistent_id entries past the instance's own level


def _instance_row(collector: InstanceCollector, inst, parent) -> tuple[int, int] | None:
    """(instance source, row) of a geometry-nodes instance of ``parent`` (its persistent id
    [0, row, end]: a first-level instance of the host's instances), None for any other."""
    pid = inst.persistent_id
    if pid[0] != 0 or pid[2] != FIRST_LEVEL_END:
        return None
    source = collector.host_source(parent)
    return None if source < 0 else (source, int(pid[1]))


def _decide(
    collector: InstanceCollector, obj, data, original, top_level: bool, visibility, instancer
) -> type | _OtherMesh | ResolvedInstance:
    """_Ignored, _Light, an _OtherMesh or the resolved instance of one kind of depsgraph entry
    (instancer: the original object instancing it, None at top level)."""
    kind = obj.type
    if kind != "LIGHT" and not is_sphere_source(kind):
        return _Ignored
    if not visibility(original, top_level, geometry=kind != "LIGHT"):
        return _Ignored
    if kind == "LIGHT":
        return _Light
    mode = override_mode(original)
    if mode != "NEVER":
        resolved = resolve_object(collector, obj, data, original, original.name, mode, instancer)
        if resolved is not None:
            return resolved
    if is_other_mesh(collector, kind, data, original.name, mode):
        return _OtherMesh(data, original, original.name)
    return _Ignored
