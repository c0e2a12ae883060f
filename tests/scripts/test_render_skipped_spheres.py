"""Scripts and the render engine never stop at an object that cannot be rendered: a scene
without spheres renders the world with a warning line, and an animation whose instances grow in
from scale 0 renders every frame."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from exr import read_exr
from script_helpers import ANIMATE, REPO, add_front_camera, make_sphere_blend

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.bpy


def make_growing_atoms_blend(path):
    """Save a .blend: five geometry-nodes instances (host "Atoms") of a radius-0.4 UV sphere at
    x = -2..2 in front of the camera, instance scale 0 at frame 1 and 1 from frame 2 on (the
    Instance on Points "Scale" keyed constant); frames 1..2, 16x16 px. Leaves an empty file."""
    import bmesh

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("Atom")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=0.4)
    bm.to_mesh(mesh)
    bm.free()
    atom = bpy.data.objects.new("Atom", mesh)
    atom.hide_render = True
    scene.collection.objects.link(atom)
    host = bpy.data.objects.new("Atoms", bpy.data.meshes.new("Atoms"))
    host.location.x = -2.0
    scene.collection.objects.link(host)
    tree = bpy.data.node_groups.new("atoms", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    host.modifiers.new("GN", "NODES").node_group = tree
    nodes, links = tree.nodes, tree.links
    points = nodes.new("GeometryNodePoints")
    points.inputs["Count"].default_value = 5
    combine = nodes.new("ShaderNodeCombineXYZ")
    links.new(nodes.new("GeometryNodeInputIndex").outputs[0], combine.inputs[0])
    links.new(combine.outputs[0], points.inputs["Position"])
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = atom
    links.new(points.outputs[0], on_points.inputs["Points"])
    links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    links.new(on_points.outputs[0], nodes.new("NodeGroupOutput").inputs[0])
    scale = on_points.inputs["Scale"]
    for frame, value in ((1, 0.0), (2, 1.0)):
        scale.default_value = (value,) * 3
        scale.keyframe_insert("default_value", frame=frame)
    add_front_camera(scene)
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.resolution_percentage = 100
    scene.frame_start, scene.frame_end = 1, 2
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


def covered(path) -> np.ndarray:
    return read_exr(path)["ViewLayer.Depth.Z"] < 1e9


def test_render_py_renders_a_scene_without_spheres_with_a_warning(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "cube.blend", sphere=False, resolution=(12, 8))
    out = tmp_path / "cube.png"
    result = script("render.py", blend, "-o", out, "--quiet")
    assert result.returncode == 0, result.stderr
    assert out.is_file()
    assert result.stderr.strip().splitlines() == [
        "render.py: warning: frame 1: No spheres found in the scene: 1 object skipped (Ball)"
    ]


def test_render_py_frames_of_instances_growing_from_scale_zero(script, tmp_path):
    blend = make_growing_atoms_blend(tmp_path / "atoms.blend")
    out = tmp_path / "frame_#.exr"
    result = script("render.py", blend, "-o", out, "--passes", "depth", "--frames", "1:2")
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip().splitlines() == [
        "render.py: warning: frame 1: No spheres found in the scene; "
        "5 spheres skipped: zero scale (Atoms: 5 instances)"
    ]
    assert "frame 2: 5 spheres" in result.stdout
    assert not covered(tmp_path / "frame_1.exr").any()
    assert covered(tmp_path / "frame_2.exr").any()


def test_engine_animation_of_instances_growing_from_scale_zero(tmp_path):
    blend = make_growing_atoms_blend(tmp_path / "atoms.blend")
    code = ANIMATE.format(repo=str(REPO), blend=str(blend), pattern=str(tmp_path / "frame_###"))
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=240
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert (
        "Warning: 0 spheres; No spheres found in the scene; "
        "5 spheres skipped: zero scale (Atoms: 5 instances)" in result.stdout
    ), result.stdout[-2000:]
    names = sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".exr")
    assert names == ["frame_001.exr", "frame_002.exr"]
    assert not covered(tmp_path / "frame_001.exr").any()
    assert covered(tmp_path / "frame_002.exr").any()
