"""What extraction hands out: the Extraction and the named records inside it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..core import scene as core_scene
from ..core.detect.renderable import INSTANCE_REASONS, REASONS


@dataclass
class SphereEntry:
    """The spheres of one datablock in its local space: centers (K, 3), radii (K,); data: the
    datablock (bpy Mesh or PointCloud) whose attributes and materials its elements read; mesh:
    the bpy Mesh they were fitted to (None for point clouds), whose triangles the mesh backend
    traces; tessellations (K, 2) int: (segments, rings) of the UV sphere each came from, (0, 0)
    where none (None: all (0, 0)); slots (K,) int: each sphere's material slot (a point's
    ``material_index``, the slot most of a mesh sphere's faces use; None: all 0), offset by the
    slots of the parts before it in a combined entry; labels (V,) int: the sphere of each mesh
    vertex (None: all the first); parts: the entries a combined entry concatenates."""

    centers: np.ndarray
    radii: np.ndarray
    data: object = None
    mesh: object = None
    tessellations: np.ndarray | None = None
    slots: np.ndarray | None = None
    labels: np.ndarray | None = None
    parts: tuple = ()

    def tessellation_rows(self) -> np.ndarray:
        """(K, 2) int64 (segments, rings) per sphere."""
        if self.tessellations is None:
            return np.zeros((len(self.radii), 2), np.int64)
        return np.asarray(self.tessellations, np.int64).reshape(-1, 2)

    def slot_rows(self) -> np.ndarray:
        """(K,) int64 material slot per sphere."""
        if self.slots is None:
            return np.zeros(len(self.radii), np.int64)
        return np.asarray(self.slots, np.int64)


class ResolvedInstance(NamedTuple):
    """How one object instance is drawn: entry id (into the catalog), binding (its materials:
    an id into materials.MaterialResolver.bindings), pass index, name id (into
    Extraction.names)."""

    entry: int
    binding: int
    pass_index: int
    name_id: int


class InstanceTable(NamedTuple):
    """Every analytic object instance (N rows): matrices (N, 4, 4) world, entries (N,) int,
    bindings (N,) int, pass_index (N,) int, name_ids (N,) int; batches (N,) int: the bulk batch
    of each (-1: read one by one) and batch_rows (N,) its row in that batch's instances."""

    matrices: np.ndarray
    entries: np.ndarray
    bindings: np.ndarray
    pass_index: np.ndarray
    name_ids: np.ndarray
    batches: np.ndarray
    batch_rows: np.ndarray


class SphereMesh:
    """The instances of one analytic mesh datablock, for the mesh backend: mesh (bpy Mesh),
    matrices (k, 4, 4) world, colors (k*T, 3) per triangle (T: the mesh's loop triangles,
    instance-major), pass_index (k,), object_ids (k,) instance ids, materials (k*T,) rows of
    Scene.materials per triangle. colors and materials come from ``styles``
    (styles.TriangleStyles) when first read: only the mesh backend reads them."""

    def __init__(self, mesh, matrices, styles, pass_index, object_ids):
        self.mesh, self.matrices, self.styles = mesh, matrices, styles
        self.pass_index, self.object_ids = pass_index, object_ids

    @property
    def colors(self) -> np.ndarray:
        return self.styles.colors

    @property
    def materials(self) -> np.ndarray:
        return self.styles.materials


class OtherMesh(NamedTuple):
    """The instances of one (mesh datablock, object) that is not analytic (not a sphere, or
    overridden Never), for hybrid renders: mesh (bpy Mesh), matrices (k, 4, 4) world,
    colors (k*T, 3) linear RGB per triangle (T: the mesh's loop triangles, instance-major),
    pass_index, name (the object's), object_ids (k,) following the analytic instances' ids,
    materials (k*T,) rows of Scene.materials per triangle."""

    mesh: object
    matrices: np.ndarray
    colors: np.ndarray
    pass_index: int
    name: str
    object_ids: np.ndarray
    materials: np.ndarray


class DroppedSpheres(NamedTuple):
    """Spheres of one object left out for one reason (core.detect.renderable.REASONS): name (the
    object's, or its geometry-nodes host's); count: instances for a transform reason ("zero
    scale", "non-finite transform"), else spheres; spheres: the spheres left out."""

    reason: str
    name: str
    count: int
    spheres: int

    @property
    def unit(self) -> str:
        """What ``count`` counts: 'instance(s)' or 'sphere(s)'."""
        instance = self.reason in {REASONS[code] for code in INSTANCE_REASONS}
        return ("instance" if instance else "sphere") + ("s" if self.count != 1 else "")


def dropped_summary(dropped: list[DroppedSpheres], first: int = 3) -> str:
    """'3 spheres skipped: zero scale (Atoms: 3 instances)' (reasons in REASONS order, joined
    by '; ', at most ``first`` objects each) or '' when nothing was dropped."""
    if not dropped:
        return ""
    total = sum(item.spheres for item in dropped)
    groups = []
    for reason in dict.fromkeys(item.reason for item in dropped):
        items = [item for item in dropped if item.reason == reason]
        shown = ", ".join(f"{item.name}: {item.count} {item.unit}" for item in items[:first])
        groups.append(f"{reason} ({shown}{', ...' if len(items) > first else ''})")
    return f"{total} sphere{'s' if total != 1 else ''} skipped: " + "; ".join(groups)


@dataclass
class Extraction:
    """What was found. scene: the core scene; names: object names; instance_names (N,) int index
    into ``names`` per analytic object instance (``object_id`` of a primitive is its instance
    number); skipped: names of objects that are not spheres (unique, in scene order); reasons:
    name -> why; seconds: time spent; bulk_instances: instances read in bulk from evaluated
    geometry; mesh_instances: SphereMesh per analytic mesh; other_meshes: OtherMesh per
    non-analytic mesh object; tessellations (len(scene.spheres) + len(scene.ellipsoids), 2)
    int64: (segments, rings) of the UV sphere each analytic primitive (the spheres, then the
    ellipsoids) came from, (0, 0) where it came from no UV sphere (ico sphere, point cloud,
    other closed mesh); dropped: DroppedSpheres per (reason, object) of the spheres left out
    because they cannot be rendered (zero scale, non-finite, radius not > 0); notes: what the
    scene asks for that the render leaves out (one line each, e.g. motion blur), for the
    render's report; material_warnings: one line per material rendered only in part (naming
    it: a texture link, transmission, a Mix Shader ...)."""

    scene: core_scene.Scene
    names: list[str]
    instance_names: np.ndarray
    skipped: list[str] = field(default_factory=list)
    reasons: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    bulk_instances: int = 0
    mesh_instances: list[SphereMesh] = field(default_factory=list)
    other_meshes: list[OtherMesh] = field(default_factory=list)
    tessellations: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    dropped: list[DroppedSpheres] = field(default_factory=list)
    material_warnings: list[str] = field(default_factory=list)
    # The evaluated geometry sets read in bulk: they own the meshes in mesh_instances and
    # other_meshes, so they live as long as this extraction.
    keep_alive: list = field(default_factory=list, repr=False)

    @property
    def sphere_tessellation(self) -> tuple[np.ndarray, np.ndarray]:
        """(segments (S,), rings (S,)) of the spheres: the first S rows of ``tessellations``."""
        spheres = self.tessellations[: len(self.scene.spheres)]
        return spheres[:, 0].copy(), spheres[:, 1].copy()

    def other_names(self) -> list[str]:
        """Names of the mesh objects that are not spheres (unique, in scene order)."""
        return list(dict.fromkeys(item.name for item in self.other_meshes))

    def triangles(self) -> list[SphereMesh]:
        """The analytic objects' own triangles, for the mesh backend: one SphereMesh per mesh
        datablock; point-cloud spheres have no triangles and are absent."""
        return self.mesh_instances

    def others(self) -> list[OtherMesh]:
        """The mesh objects that are not analytic (not spheres, or override Never), for hybrid
        renders: one OtherMesh per (mesh datablock, object)."""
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

    def dropped_summary(self) -> str:
        """'3 spheres skipped: zero scale (Atoms: 3 instances)' or '' (``dropped_summary``)."""
        return dropped_summary(self.dropped)

    def materials_summary(self, first: int = 3) -> str:
        """The first ``first`` material warnings joined by '; ' (and how many more), or ''."""
        shown = self.material_warnings[:first]
        more = len(self.material_warnings) - len(shown)
        return "; ".join(shown) + (f" (and {more} more material warnings)" if more > 0 else "")

    def warning(self) -> str:
        """The one warning line of this extraction, '' when there is nothing to warn about: that
        no sphere was found (with the objects skipped as no sphere), the spheres left out
        (``dropped_summary``) and the materials rendered in part (``materials_summary``),
        joined by '; '."""
        parts = []
        if self.primitive_count == 0:
            detail = self.skipped_summary()
            parts.append("No spheres found in the scene" + (f": {detail}" if detail else ""))
        if self.dropped:
            parts.append(self.dropped_summary())
        if self.material_warnings:
            parts.append(self.materials_summary())
        return "; ".join(parts)
