"""Small scene builders for the add-on tests (real bpy)."""

import bpy
import numpy as np
from exr import read_exr


def add_camera(location=(0.0, -10.0, 0.0), rotation=(np.pi / 2, 0.0, 0.0), **data):
    cam_data = bpy.data.cameras.new("Camera")
    for key, value in data.items():
        setattr(cam_data, key, value)
    cam = bpy.data.objects.new("Camera", cam_data)
    bpy.context.scene.collection.objects.link(cam)
    cam.location = location
    cam.rotation_euler = rotation
    bpy.context.scene.camera = cam
    return cam


def add_uv_sphere(name="Sphere", segments=32, rings=16, radius=1.0, location=(0, 0, 0)):
    bpy.ops.mesh.primitive_uv_sphere_add(
        segments=segments, ring_count=rings, radius=radius, location=location
    )
    obj = bpy.context.object
    obj.name = name
    return obj


def add_light(kind="POINT", location=(0, -5, 5), energy=1000.0):
    data = bpy.data.lights.new(kind.title(), kind)
    data.energy = energy
    obj = bpy.data.objects.new(kind.title(), data)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    return obj


def geometry_nodes_points_to_instances(host, instance_object, count, as_points=False):
    """Geometry nodes on ``host``: ``count`` points at (i, 0, 0) each instancing
    ``instance_object`` (or, with as_points, Mesh to Points spheres of radius 0.25)."""
    modifier = host.modifiers.new("GN", "NODES")
    tree = bpy.data.node_groups.new("instances", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    modifier.node_group = tree
    nodes, links = tree.nodes, tree.links
    points = nodes.new("GeometryNodePoints")
    points.inputs["Count"].default_value = count
    index = nodes.new("GeometryNodeInputIndex")
    combine = nodes.new("ShaderNodeCombineXYZ")
    links.new(index.outputs[0], combine.inputs[0])
    links.new(combine.outputs[0], points.inputs["Position"])
    output = nodes.new("NodeGroupOutput")
    if as_points:
        points.inputs["Radius"].default_value = 0.25
        links.new(points.outputs[0], output.inputs[0])
        return modifier
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = instance_object
    links.new(points.outputs[0], on_points.inputs["Points"])
    links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    links.new(on_points.outputs[0], output.inputs[0])
    return modifier


def add_material(obj, color):
    """A matte Principled BSDF material (Specular IOR Level 0: Lambert, no specular layer) of
    base colour ``color`` (linear RGB) on ``obj``."""
    material = bpy.data.materials.new(f"{obj.name} material")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    principled = material.node_tree.nodes["Principled BSDF"]
    principled.inputs["Base Color"].default_value = (*color, 1.0)
    principled.inputs["Specular IOR Level"].default_value = 0.0
    obj.data.materials.append(material)
    return material


def use_float_exr(scene):
    """Render output: multilayer, uncompressed 32-bit float EXR (4.2 and 5.0 spellings)."""
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.0
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "NONE"


def render_channels(tmp_path, scene, engine, name):
    """F12 of ``scene`` through ``engine`` into a multilayer float EXR ``name``*.exr (the passes
    its view layer has on); returns its channels {"Combined.R": (H, W), ...} by pass name."""
    scene.render.engine = engine
    use_float_exr(scene)
    scene.render.filepath = str(tmp_path / name)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    (path,) = tmp_path.glob(f"{name}*.exr")
    prefix = scene.view_layers[0].name + "."
    return {key[len(prefix) :]: value for key, value in read_exr(path).items()}


def render_engine_exr(tmp_path, scene):
    """F12 through the ANALYTIC_SPHERES engine with Depth, Normal and object index passes into a
    multilayer float EXR; returns its path."""
    scene.render.engine = "ANALYTIC_SPHERES"
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_normal = layer.use_pass_object_index = True
    use_float_exr(scene)
    scene.render.filepath = str(tmp_path / "frame")
    scene.render.use_file_extension = True
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    (path,) = tmp_path.glob("frame*.exr")
    return path


def bmesh_object(name, build):
    """A mesh object ``name`` linked to the scene, its mesh made by ``build(bm)`` on a new
    bmesh."""
    import bmesh

    bm = bmesh.new()
    build(bm)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj
