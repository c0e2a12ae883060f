"""Scene builders for the material tests (real bpy): node materials, a multi-sphere mesh, a
geometry-nodes point cloud with per-point materials and a Molecular-Nodes-like molecule."""

import bmesh
import bpy
import numpy as np
from helpers import bmesh_object
from mathutils import Matrix

# Instance attributes of geometry-nodes instances are readable from Python from Blender 4.5.
INSTANCE_ATTRIBUTES = bpy.app.version >= (4, 5, 0)


def node_material(name, shader="ShaderNodeBsdfPrincipled", **inputs):
    """A material whose output's Surface is one new ``shader`` node with these input values
    (socket name with spaces as underscores -> value); returns (material, shader node)."""
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    node = tree.nodes.new(shader)
    tree.links.new(node.outputs[0], output.inputs["Surface"])
    for key, value in inputs.items():
        node.inputs[key.replace("_", " ")].default_value = value
    return material, node


def diffuse_principled(name, color):
    """A Principled BSDF that renders as Lambert (Specular IOR Level 0, Roughness 1)."""
    return node_material(name, Base_Color=(*color, 1.0), Specular_IOR_Level=0.0, Roughness=1.0)


def link_attribute(material, node, socket, name, kind="GEOMETRY", output="Color"):
    """An Attribute node reading ``name`` (type ``kind``) into ``node.inputs[socket]``."""
    tree = material.node_tree
    attribute = tree.nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = name
    attribute.attribute_type = kind
    out = attribute.outputs["Fac" if output == "Fac" and "Fac" in attribute.outputs else output]
    if output == "Fac" and "Fac" not in attribute.outputs:
        out = attribute.outputs["Factor"]
    tree.links.new(out, node.inputs[socket])
    return attribute


def spheres_mesh_object(name, centers, radius=0.4, segments=16, rings=8):
    """One mesh object holding a UV sphere per centre (vertex order: sphere by sphere)."""

    def build(bm):
        for center in centers:
            matrix = np.eye(4)
            matrix[:3, 3] = center
            bmesh.ops.create_uvsphere(
                bm,
                u_segments=segments,
                v_segments=rings,
                radius=radius,
                matrix=Matrix(matrix.tolist()),
            )

    return bmesh_object(name, build)


def face_sphere(mesh, faces_per_sphere):
    """(F,) the sphere of each face of a spheres_mesh_object mesh."""
    return np.arange(len(mesh.polygons)) // faces_per_sphere


def _group(name):
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return tree


def _points_host(name, positions, attributes):
    """A mesh object of loose vertices at ``positions`` with point attributes (name -> (type,
    values))."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(p) for p in positions], [], [])
    for attribute_name, (kind, values) in attributes.items():
        attribute = mesh.attributes.new(attribute_name, kind, "POINT")
        key = {"INT": "value", "FLOAT": "value", "FLOAT_COLOR": "color"}[kind]
        attribute.data.foreach_set(key, np.asarray(values).ravel())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _element_is(tree, named, value):
    """A Compare node: the named INT attribute ``element`` == value."""
    compare = tree.nodes.new("FunctionNodeCompare")
    compare.data_type = "INT"
    compare.operation = "EQUAL"
    tree.links.new(named.outputs["Attribute"], compare.inputs[2])
    compare.inputs[3].default_value = value
    return compare


def _named_int(tree, name):
    named = tree.nodes.new("GeometryNodeInputNamedAttribute")
    named.data_type = "INT"
    named.inputs["Name"].default_value = name
    return named


def molecule(positions, elements, colors, materials, radii=(0.3, 0.4, 0.5), segments=32):
    """Atoms instanced from a UV sphere (geometry nodes Instance on Points), one Instance on
    Points per element e (``elements`` == e) with a sphere of radius radii[e] whose material is
    set to materials[e] (Set Material), joined; per-atom colour in the point attribute
    ``atom_col`` (propagated to the instances). Returns the host object."""
    rgba = np.concatenate([colors, np.ones((len(colors), 1))], axis=1).astype(np.float32)
    host = _points_host(
        "Molecule",
        positions,
        {"element": ("INT", np.asarray(elements, np.int32)), "atom_col": ("FLOAT_COLOR", rgba)},
    )
    tree = _group("molecule")
    nodes, links = tree.nodes, tree.links
    group_in, group_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    join = nodes.new("GeometryNodeJoinGeometry")
    named = _named_int(tree, "element")
    for e, material in enumerate(materials):
        sphere = nodes.new("GeometryNodeMeshUVSphere")
        sphere.inputs["Segments"].default_value = segments
        sphere.inputs["Rings"].default_value = segments // 2
        sphere.inputs["Radius"].default_value = radii[e]
        set_material = nodes.new("GeometryNodeSetMaterial")
        set_material.inputs["Material"].default_value = material
        links.new(sphere.outputs["Mesh"], set_material.inputs["Geometry"])
        on_points = nodes.new("GeometryNodeInstanceOnPoints")
        links.new(group_in.outputs[0], on_points.inputs["Points"])
        links.new(_element_is(tree, named, e).outputs[0], on_points.inputs["Selection"])
        links.new(set_material.outputs[0], on_points.inputs["Instance"])
        links.new(on_points.outputs[0], join.inputs[0])
    links.new(join.outputs[0], group_out.inputs[0])
    host.modifiers.new("Molecule", "NODES").node_group = tree
    return host


def point_cloud(positions, radii, colors, material):
    """Points (geometry nodes Mesh to Points of loose vertices, radius ``radii``) with one
    material (Set Material: a geometry-nodes point cloud holds one) and the colour attribute
    ``point_col``. Returns the host object."""
    rgba = np.concatenate([colors, np.ones((len(colors), 1))], axis=1).astype(np.float32)
    host = _points_host(
        "Cloud",
        positions,
        {"radius": ("FLOAT", np.asarray(radii, np.float32)), "point_col": ("FLOAT_COLOR", rgba)},
    )
    tree = _group("cloud")
    nodes, links = tree.nodes, tree.links
    group_in, group_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    radius = nodes.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = "radius"
    to_points = nodes.new("GeometryNodeMeshToPoints")
    links.new(group_in.outputs[0], to_points.inputs["Mesh"])
    links.new(radius.outputs["Attribute"], to_points.inputs["Radius"])
    set_material = nodes.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = material
    links.new(to_points.outputs["Points"], set_material.inputs["Geometry"])
    links.new(set_material.outputs[0], group_out.inputs[0])
    host.modifiers.new("Cloud", "NODES").node_group = tree
    return host


# Point cloud objects (several materials, per-point material_index) come from Object > Convert.
CONVERTS_TO_POINT_CLOUDS = bpy.app.version >= (5, 0, 0)


def converted_point_cloud(positions, radii, groups, colors, materials):
    """A point cloud object (loose vertices converted to a point cloud) with ``materials`` in its
    slots, per-point ``material_index`` = groups, ``radius`` and colour ``point_col``."""
    host = _points_host(
        "Cloud",
        positions,
        {
            "radius": ("FLOAT", np.asarray(radii, np.float32)),
            "point_col": ("FLOAT_COLOR", np.concatenate(
                [colors, np.ones((len(colors), 1))], axis=1).astype(np.float32)),
        },
    )  # fmt: skip
    for material in materials:
        host.data.materials.append(material)
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj == host)
    bpy.context.view_layer.objects.active = host
    with bpy.context.temp_override(
        active_object=host, object=host, selected_objects=[host], selected_editable_objects=[host]
    ):
        bpy.ops.object.convert(target="POINTCLOUD")
    cloud = bpy.data.objects["Cloud"]
    assert cloud.type == "POINTCLOUD", cloud.type
    index = cloud.data.attributes.new("material_index", "INT", "POINT")
    index.data.foreach_set("value", np.asarray(groups, np.int32))
    return cloud


def molecule_atoms(n=240, seed=3):
    """(positions (n, 3), elements (n,) in 0..2, colours (n, 3)) of a small lattice molecule."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(n ** (1 / 3)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)[:n]
    positions = (grid - (side - 1) / 2.0) * 1.2
    elements = rng.integers(0, 3, n)
    colors = rng.uniform(0.1, 0.9, (n, 3))
    return positions, elements, colors
