"""Blender scene -> core scene: spheres, ellipsoids, camera, lights and world from a depsgraph.

Every object instance the depsgraph evaluates (plain objects, linked duplicates, array modifiers,
collection instances, particles, geometry-nodes instances, point clouds) is matched against a
per-datablock cache of detected spheres (``detect.py``), so a thousand duplicates cost one fit
(copies with identical vertices and topology share a fit too, through a content hash).
Geometry-nodes instances are read in bulk from the evaluated geometry (Blender 4.5+:
``Object.evaluated_geometry``) when the scene has no other instancer; otherwise, and on older
Blender, ``depsgraph.object_instances`` is iterated (copying each ``matrix_world`` at once).

Visibility follows a *render* depsgraph (``RenderEngine.render`` gets one): objects hidden in
render, in disabled or excluded collections are absent from it. For the viewport depsgraph (the
sidebar's Render button) the same rules are applied here: ``hide_render``, collections'
``hide_render``, view-layer exclusion, instancers' ``show_instancer_for_render``; objects that are
invisible to camera rays (``visible_camera`` off) are left out in both cases.

Mesh objects that are not analytic (not spheres, or overridden "Never") are kept per instance as
(evaluated mesh, world matrices, colour, pass index) in ``Extraction.others()`` for hybrid renders
(``hybrid.py`` reads their loop triangles in bulk). UV spheres also record their segments x rings
(``sphere_tessellation``, 0 where unknown) for the Compare backend's bounds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from . import colors, detect
from .core import scene as core_scene

OVERRIDE_ITEMS = (
    ("AUTO", "Auto", "Analytic when the mesh is detected as a sphere"),
    (
        "ALWAYS",
        "Always",
        "Always an analytic sphere (fitted centre, enclosing radius)",
    ),
    ("NEVER", "Never", "Never an analytic sphere"),
)
OVERRIDE_PROPERTY = "analytic_spheres_mode"  # the Object property props.py registers
DEFAULT_POINT_RADIUS = 0.01  # Cycles' radius for point clouds without a radius attribute
SIMILARITY_TOLERANCE = 1e-6  # relative: |A^T A - s^2 I| <= tol * s^2 -> uniform scale
FAST_MATRIX_ARRAY = bpy.app.version >= (5, 0, 0)


class ExtractionError(ValueError):
    """The scene cannot be rendered; the message is written for the user."""


@dataclass
class Extraction:
    """What was found. scene: the core scene; instance_names (N,) int index into ``names`` per
    analytic object instance (``object_id`` of a primitive is its instance number);
    skipped: names of objects that are not spheres (unique, in scene order); reasons: name ->
    why; seconds: time spent."""

    scene: core_scene.Scene
    names: list[str]
    instance_names: np.ndarray
    skipped: list[str] = field(default_factory=list)
    reasons: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    bulk_instances: int = 0
    mesh_instances: list = field(default_factory=list)
    other_meshes: list = field(default_factory=list)
    sphere_tessellation: tuple = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    # The evaluated geometry sets read in bulk: they own the meshes in mesh_instances and
    # other_meshes, so they live as long as this extraction.
    keep_alive: list = field(default_factory=list, repr=False)

    def other_names(self) -> list[str]:
        """Names of the mesh objects that are not spheres (unique, in scene order)."""
        return list(dict.fromkeys(item[4] for item in self.other_meshes))

    def triangles(self):
        """The analytic objects' own triangles, for the mesh backend: a list of
        (mesh, matrices (k, 4, 4), colors (k, 3), pass_index (k,), instance ids (k,)) per mesh
        datablock; point-cloud spheres have no triangles and are absent."""
        return self.mesh_instances

    def others(self):
        """The mesh objects that are not analytic (not spheres, or override Never), for hybrid
        renders: a list of (mesh, matrices (k, 4, 4), colour (3,), pass index, name, object ids
        (k,)) per (mesh datablock, object); ids follow the analytic instances' ids."""
        return self.other_meshes

    @property
    def primitive_count(self) -> int:
        """Spheres + ellipsoids found."""
        return len(self.scene.spheres) + len(self.scene.ellipsoids)

    def skipped_summary(self, first: int = 3) -> str:
        """'2 objects skipped (Cube, Plane)' or ''."""
        if not self.skipped:
            return ""
        names = ", ".join(self.skipped[:first]) + (", ..." if len(self.skipped) > first else "")
        plural = "s" if len(self.skipped) != 1 else ""
        return f"{len(self.skipped)} object{plural} skipped ({names})"


# --- visibility -----------------------------------------------------------------------------


class RenderVisibility:
    """Cycles' render visibility of original objects, for a viewport depsgraph: objects linked to
    a collection that is neither excluded in the view layer nor hidden in render (recursively),
    not hidden in render themselves and visible to camera rays."""

    def __init__(self, view_layer, render_depsgraph: bool):
        self.render_depsgraph = render_depsgraph
        self.top_level: set[int] = set()
        if not render_depsgraph:
            stack = [view_layer.layer_collection]
            while stack:
                layer = stack.pop()
                if layer.exclude or layer.collection.hide_render:
                    continue
                self.top_level.update(o.as_pointer() for o in layer.collection.objects)
                stack.extend(layer.children)
        self._cache: dict[tuple[int, bool], bool] = {}

    def __call__(self, original, top_level: bool, geometry: bool = True) -> bool:
        key = (original.as_pointer(), top_level)
        visible = self._cache.get(key)
        if visible is None:
            # Instances (particles, collection instances, geometry nodes) are generated by the
            # depsgraph; only top-level objects are filtered by their own render flags.
            visible = not (top_level and original.hide_render)
            if geometry:
                visible = visible and getattr(original, "visible_camera", True)
            if top_level and not self.render_depsgraph:
                visible = visible and key[0] in self.top_level
            self._cache[key] = visible
        return visible

    def shows_instancer(self, inst) -> bool:
        """Whether a non-instance depsgraph entry draws its own geometry in a render."""
        if self.render_depsgraph:
            return inst.show_self
        obj = inst.object
        return obj.original.show_instancer_for_render if obj.is_instancer else True


def viewport_hidden_names(depsgraph) -> list[str]:
    """Names of the objects a render (F12) would trace but a viewport depsgraph lacks: mesh /
    point-cloud objects and collection instancers visible in render (``RenderVisibility``) that
    are hidden in the viewport (``hide_viewport``, the eye icon, a collection disabled in
    viewports), so they are absent from ``depsgraph.objects``. [] for a render depsgraph."""
    if getattr(depsgraph, "mode", "VIEWPORT") == "RENDER":
        return []
    visibility = RenderVisibility(depsgraph.view_layer, False)
    present = {o.original.as_pointer() for o in depsgraph.objects}
    names = []
    for obj in depsgraph.scene.objects:
        traced = obj.type in {"MESH", "POINTCLOUD"} or (
            obj.instance_type == "COLLECTION" and obj.instance_collection is not None
        )
        if (
            traced
            and obj.as_pointer() not in present
            and visibility(obj, True, obj.type != "EMPTY")
        ):
            names.append(obj.name)
    return names


def viewport_hidden_summary(names: list[str], first: int = 3) -> str:
    """'2 objects hidden in the viewport not rendered (A, B): unhide them or ...' or ''."""
    if not names:
        return ""
    shown = ", ".join(names[:first]) + (", ..." if len(names) > first else "")
    plural = "s" if len(names) != 1 else ""
    return (
        f"{len(names)} object{plural} hidden in the viewport not rendered ({shown}): "
        "unhide them or render with F12"
    )


# --- camera, lights, world --------------------------------------------------------------------


def _matrix(m) -> np.ndarray:
    return np.array(m, dtype=np.float64)


def camera_from_blender(camera_object, render, percentage: int | None = None):
    """core Camera from an (evaluated) camera object and ``scene.render``."""
    cam = camera_object.data
    if cam.type not in {"PERSP", "ORTHO"}:
        raise ExtractionError(
            f"Camera '{camera_object.name}' is {cam.type.lower()}: only perspective and "
            "orthographic cameras are supported"
        )
    matrix = _matrix(camera_object.matrix_world)
    axes = matrix[:3, :3]
    matrix[:3, :3] = axes / np.linalg.norm(axes, axis=0)  # Blender ignores the camera's scale
    return core_scene.Camera(
        matrix_world=matrix,
        type=cam.type,
        lens=cam.lens,
        sensor_width=cam.sensor_width,
        sensor_height=cam.sensor_height,
        sensor_fit=cam.sensor_fit,
        ortho_scale=cam.ortho_scale,
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        clip_start=cam.clip_start,
        clip_end=cam.clip_end,
        resolution_x=render.resolution_x,
        resolution_y=render.resolution_y,
        resolution_percentage=percentage or render.resolution_percentage,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
    )


def camera_from_projection(view_matrix, window_matrix, width: int, height: int):
    """core Camera for a 3D View (``region_data.view_matrix`` / ``window_matrix``, region size in
    px): the projection read back as a horizontally fitted camera (sensor 36 mm)."""
    view = np.array(view_matrix, dtype=np.float64)
    p = np.array(window_matrix, dtype=np.float64)
    aspect = height / width
    common = dict(
        matrix_world=np.linalg.inv(view),
        sensor_width=36.0,
        sensor_fit="HORIZONTAL",
        resolution_x=width,
        resolution_y=height,
    )
    if p[3, 3] == 0.0:  # perspective
        near = p[2, 3] / (p[2, 2] - 1.0)
        far = p[2, 3] / (p[2, 2] + 1.0)
        return core_scene.Camera(
            type="PERSP",
            lens=p[0, 0] * 36.0 / 2.0,
            shift_x=p[0, 2] / 2.0,
            shift_y=p[1, 2] * aspect / 2.0,
            clip_start=near,
            clip_end=far,
            **common,
        )
    far = (1.0 - p[2, 3]) / p[2, 2] if p[2, 2] else 1e4
    return core_scene.Camera(
        type="ORTHO",
        ortho_scale=2.0 / p[0, 0],
        shift_x=-p[0, 3] / 2.0,
        shift_y=-p[1, 3] * aspect / 2.0,
        clip_start=0.0,
        clip_end=abs(far),
        **common,
    )


def light_from_blender(light, matrix_world):
    """core light from a bpy Light datablock and its (4, 4) world matrix."""
    common = dict(
        matrix_world=_matrix(matrix_world),
        color=tuple(light.color),
        energy=light.energy,
        exposure=getattr(light, "exposure", 0.0),
        cast_shadow=getattr(light, "use_shadow", True),
    )
    if light.type == "POINT":
        return core_scene.PointLight(radius=light.shadow_soft_size, **common)
    if light.type == "SUN":
        return core_scene.SunLight(angle=light.angle, **common)
    if light.type == "SPOT":
        return core_scene.SpotLight(
            radius=light.shadow_soft_size,
            spot_size=light.spot_size,
            spot_blend=light.spot_blend,
            **common,
        )
    if light.type == "AREA":
        return core_scene.AreaLight(
            shape=light.shape,
            size=light.size,
            size_y=light.size_y,
            normalize=getattr(light, "normalize", True),
            **common,
        )
    raise ExtractionError(f"Light type {light.type} is not supported")


def world_from_blender(world, film_transparent: bool):
    """core World: the Background node's unlinked colour and strength, else the world colour;
    no world: black (as Cycles)."""
    if world is None:
        return core_scene.World(color=(0, 0, 0), strength=1.0, film_transparent=film_transparent)
    color, strength = tuple(world.color[:3]), 1.0
    tree = world.node_tree if colors.NODES_ALWAYS or world.use_nodes else None
    if tree is not None:
        outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
        active = [n for n in outputs if n.is_active_output] or outputs
        surface = active[0].inputs.get("Surface") if active else None
        if surface is not None and surface.is_linked:
            node = surface.links[0].from_node
            if node.bl_idname == "ShaderNodeBackground":
                if not node.inputs["Color"].is_linked:
                    color = tuple(node.inputs["Color"].default_value[:3])
                if not node.inputs["Strength"].is_linked:
                    strength = node.inputs["Strength"].default_value
        elif surface is not None:
            color = (0.0, 0.0, 0.0)  # a world output with nothing linked renders black
    return core_scene.World(color=color, strength=strength, film_transparent=film_transparent)


# --- geometry ---------------------------------------------------------------------------------


@dataclass
class _Entry:
    """Spheres of one datablock in its local space: centers (K, 3), radii (K,), colors (K, 3) or
    None (use the instance's colour)."""

    centers: np.ndarray
    radii: np.ndarray
    colors: np.ndarray | None = None
    mesh: object = None  # the bpy Mesh the spheres were found in (for the mesh backend)
    tessellation: tuple[int, int] = (0, 0)  # UV sphere (segments, rings); (0, 0): not one


def _pointcloud_entry(pointcloud) -> _Entry:
    """Every point a sphere: 'position', 'radius' (default 0.01) and a colour attribute if any."""
    n = len(pointcloud.points)
    position = np.empty(n * 3, np.float32)
    pointcloud.attributes["position"].data.foreach_get("vector", position)
    radius_attribute = pointcloud.attributes.get("radius")
    radii = np.full(n, DEFAULT_POINT_RADIUS, np.float32)
    if radius_attribute is not None and radius_attribute.data_type == "FLOAT":
        radius_attribute.data.foreach_get("value", radii)
    point_colors = None
    for attribute in pointcloud.attributes:
        if (
            attribute.data_type in {"FLOAT_COLOR", "BYTE_COLOR"}
            and attribute.domain == "POINT"
            and not attribute.name.startswith(".")
            and len(attribute.data) == n
        ):
            rgba = np.empty(n * 4, np.float32)
            attribute.data.foreach_get("color", rgba)  # linear, also for byte colours
            point_colors = rgba.reshape(-1, 4)[:, :3].astype(np.float64)
            break
    keep = np.isfinite(radii) & (radii > 0)
    return _Entry(
        position.reshape(-1, 3)[keep].astype(np.float64),
        radii[keep].astype(np.float64),
        None if point_colors is None else point_colors[keep],
    )


class _Collector:
    """Accumulates object instances (matrix + entry + colour + pass index + name) and turns them
    into core Spheres / Ellipsoids in one vectorised pass."""

    def __init__(self, tolerance: float):
        self.tolerance = tolerance
        self.entries: list[_Entry] = []
        self.entry_cache: dict[tuple, int | str] = {}
        self.names: list[str] = []
        self.name_index: dict[str, int] = {}
        self.skipped: dict[str, str] = {}
        # Loop instances (Python lists), bulk instances (arrays). Blender 5 converts a Matrix
        # to numpy fastest; 4.x is ~5x faster extending a flat list with its rows.
        self.flat = not FAST_MATRIX_ARRAY
        self.matrices: list = []
        self.flat_rows: list[float] = []
        self.entry_ids: list[int] = []
        self.colors: list = []
        self.pass_indices: list[int] = []
        self.name_ids: list[int] = []
        self.batches: list[tuple] = []
        self.bulk_instances = 0
        self.color_cache: dict[tuple, tuple] = {}
        self.others: dict[tuple, tuple] = {}  # (mesh, original) pointers -> add_other's item
        # Geometry sets read in bulk stay referenced until the extraction ends, so the pointers
        # the caches are keyed on cannot be reused by a later geometry set.
        self.keep_alive: list = []

    def name_id(self, name: str) -> int:
        i = self.name_index.get(name)
        if i is None:
            i = self.name_index[name] = len(self.names)
            self.names.append(name)
        return i

    def mesh_entry(self, mesh, mode: str) -> int | str:
        """Entry id for a mesh datablock (cached per datablock and mode) or why it is none."""
        key = ("MESH", mesh.as_pointer(), mode)
        found = self.entry_cache.get(key)
        if found is None:
            arrays = detect.read_mesh(mesh)
            content = ("CONTENT", detect.content_key(arrays), mode)
            found = self.entry_cache.get(content)
            if found is None:
                if mode == "ALWAYS":
                    fit = detect.enclosing_spheres(arrays)
                else:
                    fit = detect.detect_spheres(arrays, self.tolerance)
                if fit.ok:
                    found = len(self.entries)
                    uv = detect.uv_tessellation(arrays, len(fit.radii)) or (0, 0)
                    self.entries.append(_Entry(fit.centers, fit.radii, mesh=mesh, tessellation=uv))
                else:
                    found = fit.reason
                self.entry_cache[content] = found
            self.entry_cache[key] = found
        return found

    def pointcloud_entry(self, pointcloud) -> int | str:
        key = ("POINTCLOUD", pointcloud.as_pointer())
        found = self.entry_cache.get(key)
        if found is None:
            entry = _pointcloud_entry(pointcloud)
            if len(entry.radii):
                found = len(self.entries)
                self.entries.append(entry)
            else:
                found = "no points with a positive radius"
            self.entry_cache[key] = found
        return found

    def combined_entry(self, key: tuple, entry_ids: list[int]) -> int:
        """One entry concatenating several (a geometry with a mesh and a point cloud)."""
        found = self.entry_cache.get(key)
        if found is None:
            parts = [self.entries[i] for i in entry_ids]
            found = len(self.entries)
            self.entries.append(
                _Entry(
                    np.concatenate([p.centers for p in parts]),
                    np.concatenate([p.radii for p in parts]),
                    None
                    if all(p.colors is None for p in parts)
                    else np.concatenate(
                        [
                            p.colors if p.colors is not None else np.full((len(p.radii), 3), np.nan)
                            for p in parts
                        ]
                    ),
                )
            )
            self.entry_cache[key] = found
        return found

    def object_style(self, obj, data) -> tuple[tuple, int]:
        """(colour, pass index) of an object, cached per (object, data)."""
        key = (obj.as_pointer() if obj is not None else 0, data.as_pointer())
        style = self.color_cache.get(key)
        if style is None:
            style = (colors.object_color(obj, data), int(obj.pass_index) if obj else 0)
            self.color_cache[key] = style
        return style

    def skip(self, name: str, reason: str) -> None:
        self.skipped.setdefault(name, reason)

    def add_other(self, mesh, original, matrix, name: str) -> None:
        """One instance of a mesh object that is not analytic (its triangles are traced in hybrid
        renders); matrix (4, 4) copied now."""
        key = (mesh.as_pointer(), original.as_pointer())
        item = self.others.get(key)
        if item is None:
            color, pass_index = self.object_style(original, mesh)
            item = self.others[key] = (mesh, [], color, pass_index, name)
        item[1].append(np.array(matrix, dtype=np.float64))

    def add_others(self, mesh, original, matrices, name: str) -> None:
        """Many instances of a mesh that is not analytic at once: matrices (n, 4, 4)."""
        key = (mesh.as_pointer(), original.as_pointer())
        item = self.others.get(key)
        if item is None:
            color, pass_index = self.object_style(original, mesh)
            item = self.others[key] = (mesh, [], color, pass_index, name)
        item[1].append(np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4))

    def add(self, matrix, entry: int, color, pass_index: int, name: str) -> None:
        """One instance: matrix (4, 4) (array or mathutils Matrix, copied now)."""
        self.add_resolved(matrix, (entry, color, pass_index, self.name_id(name)))

    def add_resolved(self, matrix, resolved: tuple) -> None:
        """One instance of a resolved (entry, colour, pass index, name id)."""
        if self.flat:
            extend = self.flat_rows.extend
            extend(matrix[0])
            extend(matrix[1])
            extend(matrix[2])
        else:
            self.matrices.append(np.array(matrix, dtype=np.float64))
        entry, color, pass_index, name_id = resolved
        self.entry_ids.append(entry)
        self.colors.append(color)
        self.pass_indices.append(pass_index)
        self.name_ids.append(name_id)

    def add_batch(self, matrices, entries, color, pass_index: int, name: str) -> None:
        """Many instances at once: matrices (n, 4, 4), entries (n,) int."""
        self.batches.append((matrices, entries, color, pass_index, self.name_id(name)))
        self.bulk_instances += len(entries)

    def build(self) -> tuple[core_scene.Spheres, core_scene.Ellipsoids, np.ndarray]:
        """Expand instances x entry spheres into world-space spheres and ellipsoids."""
        if self.flat:
            rows = np.array(self.flat_rows, dtype=np.float64).reshape(-1, 3, 4)
            loop = np.zeros((len(rows), 4, 4))
            loop[:, :3] = rows
            loop[:, 3, 3] = 1.0
        else:
            loop = np.array(self.matrices, dtype=np.float64).reshape(-1, 4, 4)
        mats = [loop]
        ent = [np.array(self.entry_ids, dtype=np.int64)]
        col = [np.array(self.colors, dtype=np.float64).reshape(-1, 3)]
        pas = [np.array(self.pass_indices, dtype=np.int64)]
        nam = [np.array(self.name_ids, dtype=np.int64)]
        for matrices, entries, color, pass_index, name in self.batches:
            n = len(entries)
            mats.append(matrices)
            ent.append(entries.astype(np.int64))
            col.append(np.broadcast_to(np.asarray(color, np.float64), (n, 3)))
            pas.append(np.full(n, pass_index, np.int64))
            nam.append(np.full(n, name, np.int64))
        mats = mats[1] if len(mats) == 2 and len(mats[0]) == 0 else np.concatenate(mats)
        ent = np.concatenate(ent)
        col, pas, nam = np.concatenate(col), np.concatenate(pas), np.concatenate(nam)
        if len(ent) == 0:
            return core_scene.Spheres.empty(), core_scene.Ellipsoids.empty(), nam
        counts = np.array([len(e.radii) for e in self.entries], np.int64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        local_c = np.concatenate([e.centers for e in self.entries])
        local_r = np.concatenate([e.radii for e in self.entries])
        local_col = np.concatenate(
            [
                e.colors if e.colors is not None else np.full((len(e.radii), 3), np.nan)
                for e in self.entries
            ]
        )
        per_instance = counts[ent]
        if np.all(per_instance == 1):  # one sphere per instance: no gathers of the matrices
            instance = np.arange(len(ent))
            component = starts[ent]
            linear = mats[:, :3, :3]
            translation = mats[:, :3, 3]
        else:
            instance = np.repeat(np.arange(len(ent)), per_instance)
            first = np.repeat(np.cumsum(per_instance) - per_instance, per_instance)
            component = starts[ent][instance] + (np.arange(len(instance)) - first)
            linear = mats[instance, :3, :3]
            translation = mats[instance, :3, 3]
        # Uniform scale (similarity): equal column lengths, orthogonal columns.
        c0, c1, c2 = linear[:, :, 0], linear[:, :, 1], linear[:, :, 2]
        n0, n1, n2 = (c0 * c0).sum(1), (c1 * c1).sum(1), (c2 * c2).sum(1)
        scale2 = (n0 + n1 + n2) / 3.0
        off = np.maximum.reduce(
            [
                np.abs(n0 - scale2),
                np.abs(n1 - scale2),
                np.abs(n2 - scale2),
                np.abs((c0 * c1).sum(1)),
                np.abs((c0 * c2).sum(1)),
                np.abs((c1 * c2).sum(1)),
            ]
        )
        uniform = off <= SIMILARITY_TOLERANCE * scale2
        local = local_c[component]
        centers = c0 * local[:, 0:1] + c1 * local[:, 1:2] + c2 * local[:, 2:3] + translation
        radii = local_r[component]
        own = local_col[component]
        color = np.where(np.isnan(own), col[instance], own)
        self.instance_table = (mats, ent, col, pas)
        sph = uniform
        spheres = core_scene.Spheres(
            centers[sph],
            radii[sph] * np.sqrt(scale2[sph]),
            color[sph],
            pas[instance[sph]],
            instance[sph],
        )
        ell = ~uniform
        affine = np.zeros((int(ell.sum()), 4, 4))
        affine[:, :3, :3] = linear[ell] * radii[ell, None, None]
        affine[:, :3, 3] = centers[ell]
        affine[:, 3, 3] = 1.0
        ellipsoids = core_scene.Ellipsoids(affine, color[ell], pas[instance[ell]], instance[ell])
        return spheres, ellipsoids, nam


def _has_geometry_nodes(original) -> bool:
    return any(m.type == "NODES" and m.show_render for m in original.modifiers)


def _mode(original) -> str:
    return getattr(original, OVERRIDE_PROPERTY, "AUTO")


def _resolve(collector, obj, data, original, name: str, mode: str):
    """(entry, colour, pass index, name id) of a MESH / POINTCLOUD object's data, or None (not
    a sphere: reported as skipped, or an empty mesh)."""
    if obj.type == "MESH":
        if len(data.vertices) == 0:
            return None  # e.g. a geometry-nodes object whose output is only instances
        entry = collector.mesh_entry(data, mode)
    else:
        entry = collector.pointcloud_entry(data)
    if isinstance(entry, str):
        collector.skip(name, entry)
        return None
    color, pass_index = collector.object_style(original, data)
    return entry, color, pass_index, collector.name_id(name)


def _add_datablock(collector, obj, matrix, name: str, mode: str) -> None:
    """One object instance of a MESH or POINTCLOUD object (a mesh that is not a sphere, or is
    overridden Never: kept as triangles for hybrid renders)."""
    if mode != "NEVER":
        resolved = _resolve(collector, obj, obj.data, obj.original, name, mode)
        if resolved is not None:
            collector.add_resolved(matrix, resolved)
            return
    not_analytic = mode == "NEVER" or name in collector.skipped
    if obj.type == "MESH" and len(obj.data.vertices) and not_analytic:
        collector.add_other(obj.data, obj.original, matrix, name)


def _bulk_references(collector, host, geometry) -> tuple[list[int | str], list] | None:
    """(entry ids, not-analytic meshes) of a geometry's instance references, or None when one is
    not a plain mesh / point cloud geometry or object (collections, nested instances: use the
    iterator). The second list holds, per reference, the mesh datablock whose triangles hybrid
    renders trace (not a sphere, or override Never), else None."""
    import bpy

    entries = []
    others = []
    references = geometry.instance_references()
    collector.keep_alive.append(references)
    for i, ref in enumerate(references):
        if isinstance(ref, bpy.types.Object):
            if ref.type not in {"MESH", "POINTCLOUD"} or ref.is_instancer:
                return None
            original = ref.original
            if _mode(original) == "NEVER":
                entries.append("override: never")
            elif ref.type == "MESH":
                entries.append(collector.mesh_entry(ref.data, _mode(original)))
            else:
                entries.append(collector.pointcloud_entry(ref.data))
            is_mesh = ref.type == "MESH" and len(ref.data.vertices) > 0
            others.append(ref.data if is_mesh and isinstance(entries[-1], str) else None)
            continue
        if not isinstance(ref, bpy.types.GeometrySet) or ref.instances_pointcloud() is not None:
            return None
        parts = []
        mode = _mode(host.original)
        other = None
        if ref.mesh is not None and len(ref.mesh.vertices):
            parts.append(collector.mesh_entry(ref.mesh, mode))
            if mode == "NEVER" or isinstance(parts[-1], str):
                other = ref.mesh
        others.append(other)
        if ref.pointcloud is not None and len(ref.pointcloud.points):
            parts.append(collector.pointcloud_entry(ref.pointcloud))
        if mode == "NEVER":
            parts = ["override: never"]
        bad = [p for p in parts if isinstance(p, str)]
        if not parts:
            entries.append("empty geometry")
        elif bad:
            entries.append(bad[0])
        elif len(parts) == 1:
            entries.append(parts[0])
        else:
            entries.append(collector.combined_entry(("GEOMETRY", host.as_pointer(), i), parts))
    return entries, others


def _bulk_geometry_nodes(collector, obj) -> bool:
    """Read a geometry-nodes object's evaluated point cloud and instances in bulk; False when
    its instances need the depsgraph iterator."""
    geometry = obj.evaluated_geometry()
    collector.keep_alive.append(geometry)
    instances = geometry.instances_pointcloud()
    references = None
    if instances is not None and len(instances.points):
        found = _bulk_references(collector, obj, geometry)
        if found is None:
            return False
        references, other_meshes = found
    name = obj.original.name
    mode = _mode(obj.original)
    pointcloud = geometry.pointcloud
    if pointcloud is not None and len(pointcloud.points) and mode != "NEVER":
        entry = collector.pointcloud_entry(pointcloud)
        if isinstance(entry, str):
            collector.skip(name, entry)
        else:
            color, pass_index = collector.object_style(obj.original, pointcloud)
            collector.add(_matrix(obj.matrix_world), entry, color, pass_index, name)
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
    host = _matrix(obj.matrix_world)
    columns = local.transpose(0, 2, 1).reshape(-1, 4) @ host.T
    world = columns.reshape(n, 4, 4).transpose(0, 2, 1)
    color, pass_index = collector.object_style(obj.original, obj.data)
    for r, entry in enumerate(references):
        chosen = reference == r
        if isinstance(entry, str):
            if entry != "override: never" and chosen.any():
                collector.skip(name, entry)
            if other_meshes[r] is not None and chosen.any():
                collector.add_others(other_meshes[r], obj.original, world[chosen], name)
            continue
        if chosen.any():
            collector.add_batch(world[chosen], np.full(int(chosen.sum()), entry), color,
                                pass_index, name)  # fmt: skip
    return True


def _collect_bulk(collector, depsgraph, visibility, lights) -> bool:
    """Plain objects from ``depsgraph.objects`` and geometry-nodes instances in bulk. False when
    the scene needs the instance iterator (the collector is then partly filled: discard it)."""
    import bpy

    if not hasattr(bpy.types.Object, "evaluated_geometry"):
        return False
    objects = list(depsgraph.objects)
    if any(o.is_instancer for o in objects):
        return False
    for obj in objects:
        original = obj.original
        if obj.type == "LIGHT":
            if visibility(original, True, geometry=False):
                lights.append(light_from_blender(obj.data, obj.matrix_world))
            continue
        if obj.type not in {"MESH", "POINTCLOUD"} or not visibility(original, True):
            continue
        mode = _mode(original)
        if obj.type == "MESH" and _has_geometry_nodes(original):
            if not _bulk_geometry_nodes(collector, obj):
                return False  # the caller starts over with a fresh collector
        _add_datablock(collector, obj, _matrix(obj.matrix_world), original.name, mode)
    return True


_SKIP = object()
_LIGHT = object()


@dataclass
class _OtherMesh:
    """Decision for a mesh object that is not analytic: its triangles go to hybrid renders."""

    mesh: object
    original: object
    name: str


def _collect_iterating(collector, depsgraph, visibility, lights) -> None:
    """Every entry of ``depsgraph.object_instances`` (the general path). The iterator hands out
    one reused temporary object per instance: decisions are cached per (data, original object,
    top level), so an instance costs a few attribute reads and a matrix copy."""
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
        key = (data.as_pointer(), original.as_pointer(), top_level)
        decision = decisions.get(key)
        if decision is None:
            decision = decisions[key] = _decide(collector, obj, data, original, top_level,
                                                visibility)  # fmt: skip
        if decision is _SKIP:
            continue
        if decision is _LIGHT:
            lights.append(light_from_blender(data, _matrix(inst.matrix_world)))
            continue
        if isinstance(decision, _OtherMesh):
            collector.add_other(decision.mesh, decision.original, inst.matrix_world, decision.name)
            continue
        collector.add_resolved(inst.matrix_world, decision)  # copied now: the iterator reuses it


def _decide(collector, obj, data, original, top_level: bool, visibility):
    """_SKIP, _LIGHT or the resolved instance data of one kind of depsgraph entry."""
    kind = obj.type
    if kind not in {"MESH", "POINTCLOUD", "LIGHT"}:
        return _SKIP
    if not visibility(original, top_level, geometry=kind != "LIGHT"):
        return _SKIP
    if kind == "LIGHT":
        return _LIGHT
    mode = _mode(original)
    if mode != "NEVER":
        resolved = _resolve(collector, obj, data, original, original.name, mode)
        if resolved is not None:
            return resolved
    if (
        kind == "MESH"
        and len(data.vertices)
        and (mode == "NEVER" or original.name in collector.skipped)
    ):
        return _OtherMesh(data, original, original.name)
    return _SKIP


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
    render_mode = getattr(depsgraph, "mode", "VIEWPORT") == "RENDER"
    visibility = RenderVisibility(depsgraph.view_layer, render_mode)
    collector = _Collector(tolerance)
    lights: list = []
    if not _collect_bulk(collector, depsgraph, visibility, lights):
        collector, lights = _Collector(tolerance), []
        _collect_iterating(collector, depsgraph, visibility, lights)
    spheres, ellipsoids, instance_names = collector.build()
    mesh_instances = []
    table = getattr(collector, "instance_table", None)
    n_instances = 0
    tessellation = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if table is not None:
        mats, ent, col, pas = table
        n_instances = len(ent)
        uv = np.array([e.tessellation for e in collector.entries], np.int64).reshape(-1, 2)
        entry_of_sphere = ent[spheres.object_id]
        tessellation = (uv[entry_of_sphere, 0], uv[entry_of_sphere, 1])
        for entry_id, entry in enumerate(collector.entries):
            if entry.mesh is None:
                continue
            chosen = np.flatnonzero(ent == entry_id)
            if len(chosen):
                mesh_instances.append((entry.mesh, mats[chosen], col[chosen], pas[chosen], chosen))
    other_meshes = []
    for mesh, parts, color, pass_index, name in collector.others.values():
        # Single instances are (4, 4), bulk ones (n, 4, 4).
        matrices = np.concatenate([m.reshape(-1, 4, 4) for m in parts])
        ids = np.arange(n_instances, n_instances + len(matrices), dtype=np.int64)
        n_instances += len(matrices)
        other_meshes.append((mesh, matrices, color, pass_index, name, ids))
    world = world_from_blender(scene.world, scene.render.film_transparent)
    core = core_scene.Scene(camera, spheres, ellipsoids, lights, world)
    skipped = list(collector.skipped)
    result = Extraction(
        core,
        collector.names,
        instance_names,
        skipped,
        dict(collector.skipped),
        time.perf_counter() - start,
        collector.bulk_instances,
        mesh_instances,
        other_meshes,
        tessellation,
        collector.keep_alive,
    )
    if require_spheres and result.primitive_count == 0:
        detail = result.skipped_summary()
        raise ExtractionError("No spheres found in the scene" + (f": {detail}" if detail else ""))
    return result
