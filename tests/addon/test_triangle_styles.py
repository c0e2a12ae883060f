"""The mesh backend's per-triangle colours and material rows of linked duplicates: resolved once
per (instance, slot) and spread over the triangles only when read, they must be what each
triangle's own face slot and object give; and the material grouping without a sort must group
as np.unique does."""

import bpy
import numpy as np
import pytest
from helpers import add_camera, add_uv_sphere
from material_scenes import diffuse_principled, link_attribute, node_material

pytestmark = [pytest.mark.bpy]


def extract(addon):
    return addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())


def triangle_faces(mesh) -> np.ndarray:
    triangles = mesh.loop_triangles
    faces = np.empty(len(triangles), np.int32)
    triangles.foreach_get("polygon_index", faces)
    return faces


def object_info_material(name):
    """A Principled BSDF whose Base Color is the object's colour (Object Info)."""
    material, node = node_material(name)
    info = material.node_tree.nodes.new("ShaderNodeObjectInfo")
    material.node_tree.links.new(info.outputs["Color"], node.inputs["Base Color"])
    return material


def test_linked_duplicates_triangles_follow_their_face_slot_and_object(addon, fresh_scene):
    add_camera()
    proto = add_uv_sphere("P0", segments=12, rings=6)
    mesh = proto.data
    red = diffuse_principled("Red", (0.9, 0.1, 0.1))[0]
    blue = node_material("Blue", Base_Color=(0.1, 0.1, 0.9, 1.0), Metallic=1.0)[0]
    mesh.materials.append(red)
    mesh.materials.append(blue)
    # Red, Blue and Info: three distinct rows (a row holds all but the base colour); slots 0
    # and 1 over the faces; the last slot index is clamped to slot 1
    index = (np.arange(len(mesh.polygons)) % 3).astype(np.int32)
    mesh.polygons.foreach_set("material_index", index)
    info = object_info_material("Info")
    objects = [proto]
    for i in range(1, 6):
        obj = bpy.data.objects.new(f"P{i}", mesh)
        bpy.context.scene.collection.objects.link(obj)
        obj.location = (3.0 * i, 0.0, 0.0)
        objects.append(obj)
    for i, obj in enumerate(objects):
        obj.color = (0.1 * i, 0.5, 1.0 - 0.1 * i, 1.0)
        if i % 2:  # slot 1 linked to the object: its Object Info colour there
            obj.material_slots[1].link = "OBJECT"
            obj.material_slots[1].material = info
    found = extract(addon)
    (item,) = found.triangles()
    # resolved per (instance, slot in use): two slots, not one row per triangle
    assert len(item.styles.pair_rows) == 2 * len(objects)
    faces = triangle_faces(item.mesh)
    slot = np.minimum(index[faces], 1)
    t = len(faces)
    assert len(item.colors) == len(item.materials) == len(item.object_ids) * t
    names = found.scene.materials.names
    by_name = {obj.name: obj for obj in objects}
    for row, instance in enumerate(item.object_ids.tolist()):
        obj = by_name[found.names[found.instance_names[instance]]]
        colors = item.colors[row * t : (row + 1) * t]
        rows = item.materials[row * t : (row + 1) * t]
        second = list(obj.color[:3]) if obj.material_slots[1].link == "OBJECT" else [0.1, 0.1, 0.9]
        expected = np.where((slot == 0)[:, None], [0.9, 0.1, 0.1], second)
        np.testing.assert_allclose(colors, expected, atol=1e-6)
        second_name = "Info" if obj.material_slots[1].link == "OBJECT" else "Blue"
        assert [names[r] for r in rows] == np.where(slot == 0, "Red", second_name).tolist()


def test_triangles_of_a_colour_attribute_material_keep_their_own_values(addon, fresh_scene):
    add_camera()
    obj = add_uv_sphere("Painted", segments=12, rings=6)
    material, node = node_material("Painted")
    link_attribute(material, node, "Base Color", "paint")
    obj.data.materials.append(material)
    paint = obj.data.attributes.new("paint", "FLOAT_COLOR", "FACE")
    values = np.random.default_rng(5).uniform(0.0, 1.0, (len(paint.data), 4)).astype(np.float32)
    paint.data.foreach_set("color", values.ravel())
    twin = bpy.data.objects.new("Twin", obj.data)
    bpy.context.scene.collection.objects.link(twin)
    twin.location = (3.0, 0.0, 0.0)
    found = extract(addon)
    (item,) = found.triangles()
    faces = triangle_faces(item.mesh)
    expected = np.tile(values[faces, :3].astype(np.float64), (2, 1))
    np.testing.assert_allclose(item.colors, expected, atol=1e-6)


@pytest.mark.parametrize("top", [1, 3, 50, 10**9])
def test_groups_without_a_sort_are_np_unique(addon, top):
    groups = addon.module("extract.materials").groups
    keys = np.random.default_rng(top).integers(0, top, 5000)
    unique, group = groups(keys)
    expected, inverse = np.unique(keys, return_inverse=True)
    np.testing.assert_array_equal(unique, expected)
    np.testing.assert_array_equal(group, inverse.reshape(-1))
