"""Objects that cannot be rendered (scale 0, NaN location, radius 0) are skipped and reported in
one warning line; a scene without spheres renders what is there."""

import bpy
import numpy as np
import pytest
from exr import read_exr
from helpers import (
    add_camera,
    add_uv_sphere,
    geometry_nodes_points_to_instances,
    render_engine_exr,
    use_float_exr,
)

pytestmark = pytest.mark.bpy


def extract(addon):
    return addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())


def scale_first_instances_to_zero(modifier, hidden: int):
    """Instance on Points of ``modifier``'s tree: scale 0 for the points of index < ``hidden``,
    1 for the others (the usual way to hide instances or grow them in)."""
    tree = modifier.node_group
    on_points = next(n for n in tree.nodes if n.bl_idname == "GeometryNodeInstanceOnPoints")
    index = tree.nodes.new("GeometryNodeInputIndex")
    shown = tree.nodes.new("ShaderNodeMath")
    shown.operation = "GREATER_THAN"
    shown.inputs[1].default_value = hidden - 0.5
    tree.links.new(index.outputs[0], shown.inputs[0])
    tree.links.new(shown.outputs[0], on_points.inputs["Scale"])


def atoms_scene(count=100, hidden=10):
    """``count`` geometry-nodes instances of a radius-0.2 sphere on the host "Atoms", the first
    ``hidden`` of them at scale 0."""
    add_camera()
    ball = add_uv_sphere(name="Atom", radius=0.2, location=(0, 0, -50))
    ball.hide_render = True
    host = bpy.data.objects.new("Atoms", bpy.data.meshes.new("Atoms"))
    bpy.context.scene.collection.objects.link(host)
    modifier = geometry_nodes_points_to_instances(host, ball, count)
    scale_first_instances_to_zero(modifier, hidden)
    return host


def test_geometry_nodes_instances_at_scale_zero_are_skipped_and_named(addon, fresh_scene):
    atoms_scene(100, 10)
    found = extract(addon)
    s = found.scene.spheres
    assert len(s) == 90 and len(found.scene.ellipsoids) == 0
    np.testing.assert_allclose(np.sort(s.centers[:, 0]), np.arange(10, 100), atol=1e-6)
    assert found.warning() == "10 spheres skipped: zero scale (Atoms: 10 instances)"
    Dropped = addon.module("extract.records").DroppedSpheres
    assert found.dropped == [Dropped("zero scale", "Atoms", 10, 10)]


def test_an_object_at_scale_zero_is_skipped(addon, fresh_scene):
    add_camera()
    add_uv_sphere(name="Kept", location=(2, 0, 0))
    add_uv_sphere(name="Flat", location=(-2, 0, 0)).scale = (1, 0, 1)
    add_uv_sphere(name="Gone").scale = (0, 0, 0)
    found = extract(addon)
    assert len(found.scene.spheres) == 1 and len(found.scene.ellipsoids) == 0
    assert found.warning() == "2 spheres skipped: zero scale (Flat: 1 instance, Gone: 1 instance)"
    assert found.triangles()[0].object_ids.tolist() == [int(found.scene.spheres.object_id[0])]


def test_an_object_at_a_nan_location_is_skipped(addon, fresh_scene):
    add_camera()
    add_uv_sphere(name="Kept")
    add_uv_sphere(name="Lost").location = (float("nan"), 0.0, 0.0)
    add_uv_sphere(name="Far").location = (0.0, 0.0, float("inf"))  # Blender keeps FLT_MAX
    found = extract(addon)
    assert len(found.scene.spheres) == 2  # far but finite is kept
    assert found.scene.spheres.centers[:, 2].max() > 1e38
    assert found.warning() == "1 sphere skipped: non-finite transform (Lost: 1 instance)"


def test_point_cloud_points_of_radius_zero_are_counted(addon, fresh_scene):
    add_camera()
    host = bpy.data.objects.new("Cloud", bpy.data.meshes.new("Cloud"))
    bpy.context.scene.collection.objects.link(host)
    modifier = geometry_nodes_points_to_instances(host, None, 8, as_points=True)
    tree = modifier.node_group
    points = next(n for n in tree.nodes if n.bl_idname == "GeometryNodePoints")
    index = tree.nodes.new("GeometryNodeInputIndex")
    radius = tree.nodes.new("ShaderNodeMath")
    radius.operation = "GREATER_THAN"  # radius 0 for the first three points, 1 for the others
    radius.inputs[1].default_value = 2.5
    tree.links.new(index.outputs[0], radius.inputs[0])
    tree.links.new(radius.outputs[0], points.inputs["Radius"])
    found = extract(addon)
    assert len(found.scene.spheres) == 5
    np.testing.assert_allclose(found.scene.spheres.radii, 1.0)
    assert found.warning() == "3 spheres skipped: zero radius (Cloud: 3 spheres)"


def test_a_zero_scale_collection_instance_is_skipped(addon, fresh_scene):
    add_camera()
    group = bpy.data.collections.new("Balls")
    bpy.context.scene.collection.children.link(group)
    ball = add_uv_sphere(name="Ball", radius=0.3)
    for c in ball.users_collection:
        c.objects.unlink(ball)
    group.objects.link(ball)
    bpy.context.view_layer.layer_collection.children["Balls"].exclude = True
    for name, scale in (("Shown", 1.0), ("Hidden", 0.0)):
        empty = bpy.data.objects.new(name, None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = group
        empty.scale = (scale,) * 3
        bpy.context.scene.collection.objects.link(empty)
    found = extract(addon)
    assert len(found.scene.spheres) == 1
    assert found.warning() == "1 sphere skipped: zero scale (Ball: 1 instance)"


def test_the_default_cube_scene_renders_the_world_with_a_warning(
    addon, fresh_scene, tmp_path, capfd
):
    add_camera()
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, -30))  # behind the camera: world only
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 12, 8
    found = extract(addon)
    assert found.primitive_count == 0
    assert found.warning() == "No spheres found in the scene: 1 object skipped (Cube)"
    channels = read_exr(render_engine_exr(tmp_path, scene))
    prefix = scene.view_layers[0].name + "."
    assert channels[prefix + "Depth.Z"].shape == (8, 12)
    assert (channels[prefix + "Depth.Z"] > 1e9).all()
    assert channels[prefix + "Combined.A"].min() == 1.0
    out = capfd.readouterr().out  # Blender prints the engine's WARNING report
    assert (
        "Warning: 0 spheres" in out
        and "; No spheres found in the scene: 1 object skipped (Cube)" in out
    )


def test_the_sidebar_render_of_a_scene_without_spheres_warns(addon, fresh_scene):
    add_camera()
    bpy.ops.mesh.primitive_cube_add()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 12, 8
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    assert tuple(bpy.data.images["Analytic Spheres"].size) == (12, 8)
    props = scene.analytic_spheres
    assert props.last_spheres == 0
    assert props.last_warning == "No spheres found in the scene: 1 object skipped (Cube)"


def test_the_sidebar_render_names_skipped_spheres(addon, fresh_scene):
    atoms_scene(20, 5)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 12, 8
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    props = scene.analytic_spheres
    assert props.last_spheres == 15
    assert props.last_warning == "5 spheres skipped: zero scale (Atoms: 5 instances)"


@pytest.mark.parametrize("scale", [0.0, 1.0])
def test_engine_renders_geometry_nodes_instances_at_any_scale(addon, fresh_scene, tmp_path, scale):
    host = atoms_scene(5, 0)
    host.scale = (scale,) * 3
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 24, 16
    depth = read_exr(render_engine_exr(tmp_path, scene))[scene.view_layers[0].name + ".Depth.Z"]
    assert (depth < 1e9).any() == (scale == 1.0)


def test_engine_reports_the_skipped_spheres(addon, fresh_scene, tmp_path, capfd):
    atoms_scene(20, 5)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 12, 8
    render_engine_exr(tmp_path, scene)
    out = capfd.readouterr().out
    assert "Warning: 15 spheres; 5 spheres skipped: zero scale (Atoms: 5 instances)" in out, out


def test_an_animation_whose_first_frame_has_every_instance_at_scale_zero_renders_all_frames(
    addon, fresh_scene, tmp_path
):
    """Instances that grow in from scale 0: frame 1 (every instance at scale 0) renders the world
    with a warning, and the animation goes on to the frames where they show."""
    host = atoms_scene(12, 0)  # the host's scale puts every instance at scale 0 on frame 1
    host.scale = (0.0,) * 3
    host.keyframe_insert("scale", frame=1)
    host.scale = (1.0,) * 3
    host.keyframe_insert("scale", frame=3)
    scene = bpy.context.scene
    scene.render.engine = "ANALYTIC_SPHERES"
    scene.render.resolution_x, scene.render.resolution_y = 24, 16
    scene.frame_start, scene.frame_end = 1, 3
    scene.view_layers[0].use_pass_z = True
    use_float_exr(scene)
    scene.render.filepath = str(tmp_path / "frame_###")
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    frames = sorted(tmp_path.glob("frame_*.exr"))
    assert [p.name for p in frames] == ["frame_001.exr", "frame_002.exr", "frame_003.exr"]
    seen = [bool((read_exr(p)[scene.view_layers[0].name + ".Depth.Z"] < 1e9).any()) for p in frames]
    assert seen == [False, True, True]
