"""blender_scripts/demo_scene.py with the real bpy: what it holds, and that it is deterministic."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scripts.demo_scene import TESSELLATIONS, build_demo_scene  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]


def fingerprint() -> dict:
    """Everything that defines the current scene's render: names, transforms, geometry, colours."""
    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    instances = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        entry = [obj.type, obj.name, np.round(np.array(inst.matrix_world), 6).tolist()]
        if obj.type == "POINTCLOUD":
            n = len(obj.data.points)
            pos = np.zeros(3 * n, np.float32)
            obj.data.attributes["position"].data.foreach_get("vector", pos)
            entry.append(pos.tolist())
        instances.append(entry)
    colors = {
        m.name: [
            round(v, 6)
            for v in next(n for n in m.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
            .inputs["Base Color"]
            .default_value
        ]
        for m in bpy.data.materials
    }
    return {
        "instances": sorted(instances, key=lambda e: (e[0], e[1], str(e[2]))),
        "colors": colors,
        "meshes": {m.name: len(m.vertices) for m in bpy.data.meshes},
        "resolution": (scene.render.resolution_x, scene.render.resolution_y),
        "camera": scene.camera.name,
    }


def count_spheres(depsgraph) -> dict:
    """Count the spheres by walking the evaluated depsgraph (independent of build_demo_scene)."""
    counts = {"uniform": 0, "ellipsoid": 0, "instanced": 0, "points": 0, "other_meshes": 0}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type == "POINTCLOUD":
            counts["points"] += len(obj.data.points)
        elif obj.type == "MESH" and obj.data.name.startswith("UVSphere"):
            m = np.array(inst.matrix_world)[:3, :3]
            s = np.linalg.svd(m, compute_uv=False)
            if inst.is_instance:
                counts["instanced"] += 1
            elif np.ptp(s) > 1e-6 * s.max():
                counts["ellipsoid"] += 1
            else:
                counts["uniform"] += 1
        elif obj.type == "MESH" and len(obj.data.vertices):
            counts["other_meshes"] += 1
    return counts


def test_demo_holds_every_kind_of_sphere_and_the_counts_it_reports():
    counts = build_demo_scene(seed=0)
    found = count_spheres(bpy.context.evaluated_depsgraph_get())
    assert found == {
        "uniform": counts.mesh_spheres,
        "ellipsoid": counts.ellipsoids,
        "instanced": counts.instanced,
        "points": counts.points,
        "other_meshes": counts.non_spheres,
    }
    assert 200 <= counts.total <= 600
    assert counts.ellipsoids >= 3 and counts.instanced >= 10 and counts.points >= 50
    scene = bpy.context.scene
    assert scene.camera is not None and scene.camera.type == "CAMERA"
    light_types = sorted(o.data.type for o in scene.objects if o.type == "LIGHT")
    assert light_types == ["POINT", "SUN"]
    # Linked duplicates: many objects, few meshes.
    users = [m.users for m in bpy.data.meshes if m.name.startswith("UVSphere")]
    assert max(users) > 3


def test_sphere_meshes_are_blender_uv_spheres_of_each_tessellation():
    build_demo_scene(seed=0)
    seen = set()
    for mesh in bpy.data.meshes:
        if not mesh.name.startswith("UVSphere"):
            continue
        segments, rings = map(int, mesh.name.split()[1].split("x"))
        seen.add((segments, rings))
        co = np.zeros(3 * len(mesh.vertices))
        mesh.vertices.foreach_get("co", co)
        assert len(mesh.vertices) == segments * (rings - 1) + 2
        np.testing.assert_allclose(np.linalg.norm(co.reshape(-1, 3), axis=1), 1.0, atol=5e-6)
    assert seen == set(TESSELLATIONS)


def test_same_seed_same_scene_other_seed_other_scene():
    build_demo_scene(seed=7)
    first = fingerprint()
    build_demo_scene(seed=7)
    assert fingerprint() == first
    build_demo_scene(seed=8)
    assert fingerprint() != first


def test_script_saves_the_same_scene_as_the_function(tmp_path, script):
    out = tmp_path / "demo.blend"
    result = script("demo_scene.py", out, "--seed", "3", "--resolution", "96x54")
    assert result.returncode == 0, result.stderr
    assert "336 spheres" in result.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.blend"]
    build_demo_scene(seed=3, resolution=(96, 54))
    expected = fingerprint()
    bpy.ops.wm.open_mainfile(filepath=str(out))
    assert fingerprint() == expected
    bpy.ops.wm.read_homefile(use_empty=True)


def test_animated_demo_moves_spheres_over_three_frames():
    build_demo_scene(seed=0, animate=True)
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, 3)
    sphere = bpy.data.objects["Sphere 000"]
    xs = []
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        xs.append(sphere.matrix_world.translation.x)
    np.testing.assert_allclose(np.diff(xs), [1.0, 1.0], atol=1e-5)
    scene.frame_set(1)


def test_script_rejects_bad_output_with_one_line(tmp_path, script):
    result = script("demo_scene.py", tmp_path / "missing" / "demo.blend")
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0 and "does not exist" in result.stderr
    result = script("demo_scene.py", tmp_path / "demo.png")
    assert result.returncode == 1 and ".blend" in result.stderr
    assert list(tmp_path.iterdir()) == []
