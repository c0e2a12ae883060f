"""What render.py renders is what Cycles' F12 renders: objects hidden only in the viewport are
there, objects hidden in renders are not; the per-object Always / Never override and the scene's
detection tolerance saved in the .blend are obeyed (the add-on's properties are registered)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from exr import read_exr
from script_helpers import REPO, add_front_camera

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

bpy = pytest.importorskip("bpy")


HERE = Path(__file__).resolve().parent
SIZE = 40
HALF = 3.6  # half-width of the view at the spheres' distance 10 (36 mm sensor, 50 mm lens)


def pixel_of(x: float) -> tuple[int, int]:
    """(row, column) of the pixel whose centre ray passes closest to (x, 10, 0)."""
    return SIZE // 2, int((x + HALF) / (2 * HALF / SIZE))


def sphere_depth(row: int, col: int, x: float, radius: float) -> float:
    """Depth (distance along the camera's +Y axis) of the pixel-centre ray's first hit on the
    sphere at (x, 10, 0), computed here from the camera geometry; inf on a miss."""
    px = 2 * HALF / 10 / SIZE
    d = np.array([-HALF / 10 + (col + 0.5) * px, 1.0, HALF / 10 - (row + 0.5) * px])
    f = np.array([0.0, -10.0, 0.0]) - np.array([x, 0.0, 0.0])
    a, b, c = d @ d, 2 * f @ d, f @ f - radius**2
    disc = b * b - 4 * a * c
    return np.inf if disc < 0 else (-b - np.sqrt(disc)) / (2 * a)


def _mesh(name: str, shape: str, radius: float = 0.5, bump: float = 0.0):
    import bmesh

    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    if shape in ("sphere", "bumpy"):
        bmesh.ops.create_uvsphere(bm, u_segments=32, v_segments=16, radius=radius)
        if bump:
            bm.verts.ensure_lookup_table()
            bm.verts[5].co *= 1.0 + bump  # one vertex off the sphere by bump x radius
    else:
        bmesh.ops.create_cube(bm, size=2 * radius)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def save_scene(path, objects, *, tolerance=None):
    """objects: (name, shape, x, setup(obj, collection) or None); camera at (0, -10, 0) along +Y."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    for name, shape, x, setup in objects:
        obj = bpy.data.objects.new(name, _mesh(name, shape, bump=0.002 if shape == "bumpy" else 0))
        obj.location = (x, 0.0, 0.0)
        collection = scene.collection
        if setup is not None and setup.__name__ == "in_hidden_collection":
            collection = bpy.data.collections.new(f"{name} collection")
            scene.collection.children.link(collection)
        collection.objects.link(obj)
        if setup is not None:
            setup(obj, collection)
    add_front_camera(scene)
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    if tolerance is not None:  # the add-on's scene setting (registered: see override_blend)
        scene.analytic_spheres.tolerance = tolerance
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


def hide_viewport(obj, collection):
    obj.hide_viewport = True  # the monitor icon


def hide_eye(obj, collection):
    obj.hide_set(True)  # the eye icon (view layer)


def in_hidden_collection(obj, collection):
    collection.hide_viewport = True  # collection disabled in viewports


def hide_render(obj, collection):
    obj.hide_render = True  # the camera icon: not in renders


def override(mode: str):
    def setup(obj, collection):
        obj.analytic_spheres_mode = mode  # the add-on's property (registered)

    setup.__name__ = f"override_{mode.lower()}"
    return setup


def override_blend(path: str) -> None:
    """Save the override scene as a user does: with the add-on registered (Blender 5 keeps
    Python-defined properties apart from custom properties, so they cannot be faked)."""
    from blender_scripts import project

    project.load_project()  # registers the staged add-on
    layout = [
        ("Ball", "sphere", -2.5, override("NEVER")),
        ("Cube", "cube", 0.0, override("ALWAYS")),
        ("Bumpy", "bumpy", 2.5, None),  # 0.2 % off: a sphere at tolerance 0.05, not at 1e-4
    ]
    save_scene(path, layout, tolerance=0.05)


def render_depth(script, blend, tmp_path):
    out, report = tmp_path / "out.exr", tmp_path / "report.json"
    result = script("render.py", blend, "-o", out, "--passes", "depth", "--report", report)
    assert result.returncode == 0, result.stderr
    depth = read_exr(out)["ViewLayer.Depth.Z"]
    return depth, json.loads(report.read_text())["frames"][0]


def test_objects_hidden_only_in_viewport_render_and_hidden_in_render_do_not(script, tmp_path):
    layout = [
        ("Plain", "sphere", -3.0, None),
        ("Monitor", "sphere", -1.5, hide_viewport),
        ("Eye", "sphere", 0.0, hide_eye),
        ("Collection", "sphere", 1.5, in_hidden_collection),
        ("NoRender", "sphere", 3.0, hide_render),
    ]
    blend = save_scene(tmp_path / "hidden.blend", layout)
    depth, frame = render_depth(script, blend, tmp_path)
    assert frame["spheres"] == 4
    for name, _, x, _ in layout:
        row, col = pixel_of(x)
        if name == "NoRender":
            assert depth[row, col] > 1e9, name
        else:
            assert depth[row, col] == pytest.approx(sphere_depth(row, col, x, 0.5), abs=0.01), name


def test_always_never_override_and_scene_tolerance_are_obeyed(script, tmp_path):
    blend = tmp_path / "override.blend"
    code = (
        f"import sys; sys.path[:0] = [{str(HERE)!r}, {str(HERE.parent)!r}, {str(REPO)!r}]; "
        f"import test_render_visibility as t; t.override_blend({str(blend)!r})"
    )
    made = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert made.returncode == 0 and blend.exists(), made.stderr
    depth, frame = render_depth(script, blend, tmp_path)
    assert frame["spheres"] == 2
    assert frame["skipped"] == []  # Never is a choice, not a failed detection
    row, col = pixel_of(0.0)
    # The cube as Always-analytic sphere: enclosing radius sqrt(3) * 0.5 (corners).
    assert depth[row, col] == pytest.approx(sphere_depth(row, col, 0.0, np.sqrt(0.75)), abs=0.01)
    row, col = pixel_of(-2.5)
    try:
        import embreex  # noqa: F401
    except ImportError:
        assert depth[row, col] > 1e9  # Never: not analytic, and no meshes without embreex
    else:  # Never: traced as the mesh it is (hybrid), never as an exact sphere
        mesh_depth = depth[row, col]
        assert sphere_depth(row, col, -2.5, 0.5) < mesh_depth < sphere_depth(row, col, -2.5, 0.49)
    row, col = pixel_of(2.5)
    assert depth[row, col] < 10.0


def test_scene_tolerance_default_rejects_the_bumpy_sphere(script, tmp_path):
    layout = [("Plain", "sphere", -2.0, None), ("Bumpy", "bumpy", 2.0, None)]
    blend = save_scene(tmp_path / "bumpy.blend", layout)
    _, frame = render_depth(script, blend, tmp_path)
    assert frame["spheres"] == 1 and frame["skipped"] == ["Bumpy"]
