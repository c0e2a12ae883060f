"""The demo scene, built deterministically in code with bpy (no binary .blend in the repo).

A few hundred spheres of every kind the add-on finds: linked duplicates of UV sphere meshes of
four tessellations, a few non-uniformly scaled ones (ellipsoids), instances of a collection, and a
point cloud; Principled materials (matte ones, satin dielectrics, gold metal on the instanced
cluster, and the point cloud's colour read per point through an Attribute node), a camera, a point
light, a sun, a world colour and a ground plane (a mesh that is not a sphere: drawn by the mesh
backend in hybrid renders, skipped by the analytic one).

    build_demo_scene(seed=0) -> DemoCounts       (in the running Blender / PyPI bpy)
    python blender_scripts/demo_scene.py demo.blend [--seed N] [--resolution WxH] [--animate]
    blender -b -P blender_scripts/demo_scene.py -- demo.blend [options]

The same seed gives the same scene (names, transforms, colours, radii) on every run.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script: make `blender_scripts` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blender_scripts import cli, outputs  # noqa: E402

#: (segments, rings) of the UV sphere meshes the duplicates use.
TESSELLATIONS = ((12, 6), (16, 8), (32, 16), (64, 32))
GRID = 14  # GRID × GRID jittered cells, one sphere each
ELLIPSOIDS = 5
CLUSTER_SPHERES = 5
CLUSTER_INSTANCES = 4
POINTS = 120
GROUND_SIZE = 40.0
DEFAULT_RESOLUTION = (640, 360)


@dataclass(frozen=True)
class DemoCounts:
    """How many spheres of each kind the demo holds (``total`` = what extraction must find)."""

    mesh_spheres: int  # uniformly scaled UV sphere objects (linked duplicates)
    ellipsoids: int  # non-uniformly scaled UV sphere objects
    instanced: int  # spheres inside the collection instances
    points: int  # points of the point cloud
    non_spheres: int  # mesh objects that are not spheres (the ground plane)

    @property
    def total(self) -> int:
        return self.mesh_spheres + self.ellipsoids + self.instanced + self.points

    def as_dict(self) -> dict:
        return {**asdict(self), "total": self.total}


def _principled_material(
    bpy, name: str, color, roughness=1.0, specular=0.0, metallic=0.0, attribute=None
) -> object:
    """A Principled BSDF material of this linear RGB base colour (Roughness 1 and Specular IOR
    Level 0, the defaults here: Lambert); attribute: the name of a point attribute feeding Base
    Color through an Attribute node instead."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # always node-based from 5.0 (use_nodes is deprecated)
        mat.use_nodes = True
    rgba = (float(color[0]), float(color[1]), float(color[2]), 1.0)
    mat.diffuse_color = rgba  # the viewport colour
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = rgba
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Specular IOR Level"].default_value = specular
    bsdf.inputs["Metallic"].default_value = metallic
    if attribute is not None:
        node = mat.node_tree.nodes.new("ShaderNodeAttribute")
        node.attribute_type, node.attribute_name = "GEOMETRY", attribute
        mat.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def _uv_sphere_mesh(bpy, name: str, segments: int, rings: int, material, smooth: bool):
    """A unit-radius UV sphere mesh exactly as Blender's Add ▸ UV Sphere builds it."""
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=1.0)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.polygons.foreach_set("use_smooth", [smooth] * len(mesh.polygons))
    mesh.materials.append(material)
    return mesh


def _look_at(location, target):
    """Euler rotation pointing a Blender camera / light (looks down local -Z, +Y up) at target."""
    from mathutils import Vector

    direction = Vector(target) - Vector(location)
    return direction.to_track_quat("-Z", "Y").to_euler()


def _point_cloud_object(bpy, scene, name: str, positions, radii, colors, material):
    """A PointCloud object with ``radius`` and ``color`` attributes.

    Blender 5.0 converts a vertex mesh into a real PointCloud; Blender 4.2 cannot (no Python API
    to size a point cloud), so there the points come from a Mesh to Points geometry-nodes
    modifier, which evaluates to the same point cloud.
    """
    n = len(positions)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(n)
    mesh.vertices.foreach_set("co", np.asarray(positions, np.float32).ravel())
    mesh.attributes.new("radius", "FLOAT", "POINT").data.foreach_set(
        "value", np.asarray(radii, np.float32)
    )
    rgba = np.concatenate([colors, np.ones((n, 1))], axis=1).astype(np.float32)
    mesh.attributes.new("point_color", "FLOAT_COLOR", "POINT").data.foreach_set(
        "color", rgba.ravel()
    )
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    targets = [
        i.identifier for i in bpy.ops.object.convert.get_rna_type().properties["target"].enum_items
    ]
    if "POINTCLOUD" in targets:
        with bpy.context.temp_override(
            object=obj, active_object=obj, selected_objects=[obj], selected_editable_objects=[obj]
        ):
            bpy.ops.object.convert(target="POINTCLOUD")
        bpy.data.meshes.remove(mesh)  # the vertex mesh it came from, now unused
        obj = bpy.data.objects[name]
        if not obj.data.materials:
            obj.data.materials.append(material)
        return obj
    tree = bpy.data.node_groups.new(f"{name} Mesh to Points", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    group_in = tree.nodes.new("NodeGroupInput")
    group_out = tree.nodes.new("NodeGroupOutput")
    to_points = tree.nodes.new("GeometryNodeMeshToPoints")
    radius = tree.nodes.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = "radius"
    set_material = tree.nodes.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = material
    tree.links.new(group_in.outputs[0], to_points.inputs["Mesh"])
    tree.links.new(radius.outputs["Attribute"], to_points.inputs["Radius"])
    tree.links.new(to_points.outputs["Points"], set_material.inputs["Geometry"])
    tree.links.new(set_material.outputs["Geometry"], group_out.inputs[0])
    obj.modifiers.new("Mesh to Points", "NODES").node_group = tree
    return obj


def _clear_file(bpy) -> None:
    """Start from an empty file (add-ons and preferences stay as they are)."""
    bpy.ops.wm.read_homefile(use_empty=True)


def build_demo_scene(
    seed: int = 0,
    *,
    resolution: tuple[int, int] = DEFAULT_RESOLUTION,
    animate: bool = False,
    clear: bool = True,
) -> DemoCounts:
    """Build the demo in the running Blender's current scene and return its sphere counts.

    seed: everything random (positions, radii, colours, tessellations) comes from
    ``np.random.default_rng(seed)``. resolution: (width, height) in pixels at 100 %.
    animate: frames 1..3 with the first spheres and the point light keyframed (linear).
    clear: empty the file first (read_homefile(use_empty=True)); the demo then owns the file.
    """
    import bpy

    if clear:
        _clear_file(bpy)
    rng = np.random.default_rng(seed)
    scene = bpy.context.scene
    scene.name = "Demo"
    width, height = resolution
    scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
    scene.render.resolution_percentage = 100
    scene.frame_start, scene.frame_end = 1, 3 if animate else 1
    scene.frame_set(1)
    scene.view_settings.view_transform = "Standard"  # PNGs show linear colours, sRGB-encoded

    palette = rng.uniform(0.1, 0.9, size=(6, 3))
    materials = [  # matte and satin (a dielectric specular layer) in turn
        _principled_material(bpy, f"Demo Color {i}", c, *((1.0, 0.0) if i % 2 else (0.35, 0.5)))
        for i, c in enumerate(palette)
    ]
    gold = _principled_material(bpy, "Gold", (1.0, 0.71, 0.29), roughness=0.25, metallic=1.0)
    meshes = [
        [
            _uv_sphere_mesh(bpy, f"UVSphere {s}x{r} {m}", s, r, mat, smooth=(m % 2 == 1))
            for m, mat in enumerate(materials)
        ]
        for s, r in TESSELLATIONS
    ]

    # Linked duplicates on a jittered grid, resting on the ground (z = radius).
    cell = 24.0 / GRID
    gx, gy = np.meshgrid(np.arange(GRID), np.arange(GRID), indexing="ij")
    centers_xy = (np.stack([gx.ravel(), gy.ravel()], 1) + 0.5) * cell - 12.0
    centers_xy += rng.uniform(-0.15, 0.15, size=centers_xy.shape) * cell
    radii = rng.uniform(0.2, 0.42, size=len(centers_xy)) * cell
    tess = rng.integers(0, len(TESSELLATIONS), size=len(centers_xy))
    mats = rng.integers(0, len(materials), size=len(centers_xy))
    ellipsoid_cells = set(rng.choice(len(centers_xy), size=ELLIPSOIDS, replace=False).tolist())
    spheres = []
    for i, ((x, y), r) in enumerate(zip(centers_xy, radii, strict=True)):
        obj = bpy.data.objects.new(f"Sphere {i:03d}", meshes[tess[i]][mats[i]])
        obj.location = (float(x), float(y), float(r))
        if i in ellipsoid_cells:
            scale = rng.uniform(0.6, 1.5, size=3)
            obj.scale = tuple(float(r * s) for s in scale)
            obj.location.z = float(r * scale[2])
            obj.rotation_euler = (0.0, 0.0, float(rng.uniform(0, math.pi)))
            obj.name = f"Ellipsoid {i:03d}"
        else:
            obj.scale = (float(r),) * 3
        obj.pass_index = 1 + i % 10
        scene.collection.objects.link(obj)
        spheres.append(obj)

    # A collection of spheres (not linked to the scene itself), instanced by empties.
    cluster = bpy.data.collections.new("Cluster")
    for k in range(CLUSTER_SPHERES):
        angle = 2 * math.pi * k / CLUSTER_SPHERES
        obj = bpy.data.objects.new(f"Cluster Sphere {k}", meshes[2][k % len(materials)])
        obj.material_slots[0].link = "OBJECT"  # the object's own material: gold
        obj.material_slots[0].material = gold
        obj.location = (0.9 * math.cos(angle), 0.9 * math.sin(angle), 0.45)
        obj.scale = (0.4,) * 3
        cluster.objects.link(obj)
    for j in range(CLUSTER_INSTANCES):
        empty = bpy.data.objects.new(f"Cluster Instance {j}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = cluster
        empty.location = (-9.0 + 6.0 * j, 14.0, float(rng.uniform(0.0, 1.0)))
        empty.rotation_euler = (0.0, 0.0, float(rng.uniform(0, math.pi)))
        scene.collection.objects.link(empty)

    # A point cloud: a rising helix of small spheres.
    s = np.linspace(0.0, 1.0, POINTS)
    helix = np.stack(
        [5.0 * np.cos(6 * math.pi * s), 5.0 * np.sin(6 * math.pi * s) + 2.0, 3.0 + 5.0 * s], 1
    )
    helix += rng.normal(0.0, 0.05, size=helix.shape)
    point_radii = rng.uniform(0.12, 0.3, size=POINTS)
    point_colors = rng.uniform(0.2, 1.0, size=(POINTS, 3))
    per_point = _principled_material(bpy, "Point Colors", (0.8, 0.8, 0.8), attribute="point_color")
    _point_cloud_object(bpy, scene, "Point Cloud", helix, point_radii, point_colors, per_point)

    # The ground plane (not a sphere).
    ground_mesh = bpy.data.meshes.new("Ground")
    h = GROUND_SIZE / 2
    ground_mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    ground_mesh.materials.append(_principled_material(bpy, "Ground", (0.5, 0.5, 0.5)))
    ground = bpy.data.objects.new("Ground", ground_mesh)
    scene.collection.objects.link(ground)

    camera_data = bpy.data.cameras.new("Camera")
    camera_data.lens = 32.0
    camera_data.sensor_width = 36.0
    camera_data.clip_start, camera_data.clip_end = 0.1, 200.0
    camera = bpy.data.objects.new("Camera", camera_data)
    camera.location = (0.0, -28.0, 13.0)
    camera.rotation_euler = _look_at(camera.location, (0.0, 2.0, 1.5))
    scene.collection.objects.link(camera)
    scene.camera = camera

    point_data = bpy.data.lights.new("Point", "POINT")
    point_data.energy = 4000.0
    point_data.shadow_soft_size = 0.0
    point_light = bpy.data.objects.new("Point", point_data)
    point_light.location = (7.0, -9.0, 13.0)
    scene.collection.objects.link(point_light)

    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 1.5
    sun_data.angle = 0.0
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = _look_at((-4.0, -3.0, 10.0), (0.0, 0.0, 0.0))
    scene.collection.objects.link(sun)

    world = bpy.data.worlds.new("Demo World")
    world.color = (0.05, 0.06, 0.08)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next((n for n in world.node_tree.nodes if n.type == "BACKGROUND"), None)
    if background is not None:
        background.inputs["Color"].default_value = (0.05, 0.06, 0.08, 1.0)
        background.inputs["Strength"].default_value = 1.0
    scene.world = world

    if animate:
        for frame, dx in ((1, 0.0), (3, 2.0)):
            for obj in spheres[:3]:
                obj.location.x += dx
                obj.keyframe_insert("location", frame=frame)
                obj.location.x -= dx
            point_light.location.x = 7.0 - dx
            point_light.keyframe_insert("location", frame=frame)
        for obj in [*spheres[:3], point_light]:
            for fcurve in _fcurves(obj):
                for key in fcurve.keyframe_points:
                    key.interpolation = "LINEAR"
        scene.frame_set(1)

    return DemoCounts(
        mesh_spheres=len(spheres) - ELLIPSOIDS,
        ellipsoids=ELLIPSOIDS,
        instanced=CLUSTER_SPHERES * CLUSTER_INSTANCES,
        points=POINTS,
        non_spheres=1,
    )


def _fcurves(obj):
    """The F-curves of an object's action (Blender 4.2 ``action.fcurves``; 5.0 layered slots)."""
    action = obj.animation_data.action
    if hasattr(action, "fcurves") and len(getattr(action, "fcurves", ())):
        return list(action.fcurves)
    curves = []
    for layer in getattr(action, "layers", ()):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                curves.extend(bag.fcurves)
    return curves


def main(argv=None) -> int:
    parser = cli.Parser(
        prog="demo_scene.py",
        description="Build the Analytic Spheres demo scene and save it as a .blend file.",
    )
    parser.add_argument("output", type=Path, help="the .blend file to write")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--resolution", type=cli.resolution, default=DEFAULT_RESOLUTION, metavar="WxH"
    )
    parser.add_argument("--animate", action="store_true", help="3 frames with moving spheres")
    parser.add_argument("--quiet", action="store_true")
    args = cli.parse_args(parser, argv)
    output = outputs.check_output_path(args.output, {".blend": "BLEND"})
    counts = build_demo_scene(args.seed, resolution=args.resolution, animate=args.animate)
    import bpy

    with outputs.atomic_output(output) as temp:
        bpy.ops.wm.save_as_mainfile(filepath=str(temp), copy=True, compress=False)
    cli.say(f"demo scene (seed {args.seed}): {counts.total} spheres -> {output}", quiet=args.quiet)
    return 0


if __name__ == "__main__":
    cli.run_main(main, "demo_scene.py")
