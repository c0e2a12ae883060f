"""Shared helpers of the script tests (a uniquely named module: other test folders have their
own conftest.py, so tests import these by this name)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = REPO / "blender_scripts"


def add_front_camera(scene):
    """A 50 mm camera at (0, -10, 0) looking along +Y (+Z up), made the scene's camera."""
    import bpy

    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.lens, camera.data.sensor_width = 50.0, 36.0
    camera.location = (0.0, -10.0, 0.0)
    camera.rotation_euler = (1.5707963267948966, 0.0, 0.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera


def run_script(
    name: str, *args, timeout: float = 240, cwd=None, env=None
) -> subprocess.CompletedProcess:
    """``python blender_scripts/<name> args...`` with the interpreter running the tests
    (``env``: extra environment variables)."""
    env = {**os.environ, **(env or {})}
    env.pop("ANALYTIC_SPHERES_DEBUG", None)
    return subprocess.run(
        [sys.executable, str(SCRIPTS / name), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd or REPO,
        env=env,
    )


#: The test camera of ``make_sphere_blend``: a 50 mm lens on a 36 mm sensor, SIZE² px.
SIZE = 33
HALF_WIDTH = 18.0 / 50.0  # sensor half-width / lens: image-plane half-size at distance 1


def expected_mask(center_x: float, size: int = SIZE) -> np.ndarray:
    """(H, W) bool: pixel-centre rays of the test camera that hit the unit sphere at
    (center_x, 0, 0) seen from (0, -10, 0), computed from the geometry alone."""
    px = 2 * HALF_WIDTH / size
    u = -HALF_WIDTH + (np.arange(size) + 0.5) * px  # camera x of the pixel centres
    v = HALF_WIDTH - (np.arange(size) + 0.5) * px  # camera y, rows top-first
    uu, vv = np.meshgrid(u, v)
    d = np.stack([uu, np.ones_like(uu), vv], axis=-1)  # world directions (x, y=forward, z=up)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.array([center_x, 10.0, 0.0])
    along = d @ c
    miss2 = c @ c - along**2
    return (miss2 < 1.0) & (along > 0)


#: A Python program for a fresh bpy process: open {blend!r} and render its animation through
#: our engine into multilayer EXRs at {pattern!r} (the way a farm runs ``blender -b f.blend -a``).
ANIMATE = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {repo!r})
    import bpy
    from blender_scripts import project

    package = project.load_project()  # registers the add-on
    bpy.ops.wm.open_mainfile(filepath={blend!r})
    scene = bpy.context.scene
    scene.render.engine = "ANALYTIC_SPHERES"
    scene.analytic_spheres.samples = 1  # depth at the pixel centres, as expected_mask has it
    bpy.context.view_layer.use_pass_z = True
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.filepath = {pattern!r}
    bpy.ops.render.render(animation=True)
    project.unregister_package(package)  # Blender 4.2 crashes at exit with an engine registered
    """
)


def make_sphere_blend(path, *, animate=False, sphere=True, resolution=(33, 33), pass_index=5):
    """Save a small .blend: a radius-1 UV sphere (32×16) at the origin (moving +1 in x per frame
    over frames 1..3 with ``animate``; a cube instead with ``sphere=False``), a camera at
    (0, -10, 0) looking along +Y (50 mm, 36 mm sensor), a point light. Leaves an empty file."""
    import bpy  # before bmesh: Blender 4.2's bmesh needs bpy loaded

    # isort: split
    import bmesh

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("Ball")
    bm = bmesh.new()
    if sphere:
        bmesh.ops.create_uvsphere(bm, u_segments=32, v_segments=16, radius=1.0)
    else:
        bmesh.ops.create_cube(bm, size=2.0)
    bm.to_mesh(mesh)
    bm.free()
    ball = bpy.data.objects.new("Ball", mesh)
    ball.pass_index = pass_index
    scene.collection.objects.link(ball)
    if animate:
        for frame in (1, 3):
            ball.location.x = float(frame - 1)
            ball.keyframe_insert("location", frame=frame)
        for fcurve in _fcurves(ball):
            for key in fcurve.keyframe_points:
                key.interpolation = "LINEAR"
        scene.frame_start, scene.frame_end = 1, 3
    add_front_camera(scene)
    light = bpy.data.objects.new("Light", bpy.data.lights.new("Light", "POINT"))
    light.data.energy = 1000.0
    light.location = (3.0, -6.0, 4.0)
    scene.collection.objects.link(light)
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


def _fcurves(obj):
    from blender_scripts.demo_scene import _fcurves as fcurves

    return fcurves(obj)
