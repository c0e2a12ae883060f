"""Hybrid scenes: mesh objects that are not spheres (plane, cube) traced through embreex in the
same image as the analytic spheres, checked against an independent ray cast of the same
geometry (planes, boxes and spheres solved here in closed form)."""

import bpy
import numpy as np
import pytest
from exr import read_exr
from helpers import add_camera, add_light, add_material, add_uv_sphere, render_engine_exr

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

SPHERE_A = (np.array([0.0, 0.0, 1.0]), 1.0)
SPHERE_B = (np.array([2.5, 0.0, 0.7]), 0.7)
PLANE = (np.array([-3.0, -4.0]), np.array([5.0, 4.0]))  # x, y extent at z = 0
CUBE = (np.array([2.0, -0.5, 2.1]), np.array([3.0, 0.5, 3.1]))
PLANE_COLOR = (0.2, 0.5, 0.8)
EPS = 1e-6


def hybrid_scene(width=96, height=72):
    """A ground plane, two UV spheres, a cube above the second sphere, a sun straight down."""
    add_camera(location=(1.0, -8.0, 3.5), rotation=(np.radians(70.0), 0.0, 0.0), lens=35.0)
    add_uv_sphere("A", radius=SPHERE_A[1], location=tuple(SPHERE_A[0]))
    add_uv_sphere("B", radius=SPHERE_B[1], location=tuple(SPHERE_B[0]))
    bpy.ops.mesh.primitive_plane_add(size=8.0, location=(1.0, 0.0, 0.0))
    bpy.context.object.name = "Ground"
    add_material(bpy.context.object, PLANE_COLOR)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=tuple((CUBE[0] + CUBE[1]) / 2))
    bpy.context.object.name = "Box"
    sun = add_light("SUN", location=(0.0, 0.0, 10.0), energy=3.0)
    sun.data.angle = 0.0
    scene = bpy.context.scene
    scene.world = None
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.analytic_spheres.samples = 1
    return scene


# --- the independent reference: closed-form ray casts ----------------------------------------


def _spheres(o, d, grow):
    """(N, 2) near-root t of unit rays against spheres A and B (radius + grow), inf on miss or
    when the ray starts inside."""
    out = np.full((len(o), 2), np.inf)
    for k, (c, r) in enumerate((SPHERE_A, SPHERE_B)):
        f = o - c
        b = np.einsum("ij,ij->i", f, d)
        disc = b * b - (np.einsum("ij,ij->i", f, f) - (r + grow) ** 2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        out[:, k] = np.where((disc > 0) & (t > EPS), t, np.inf)
    return out


def _plane(o, d, grow):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[:, 2] / d[:, 2]
    p = o + np.nan_to_num(t)[:, None] * d
    inside = np.all((p[:, :2] >= PLANE[0] - grow) & (p[:, :2] <= PLANE[1] + grow), axis=1)
    return np.where(inside & (t > EPS), t, np.inf)


def _box(o, d, grow):
    """(t of the entry face, its axis); inf when the ray starts inside or misses."""
    lo, hi = CUBE[0] - grow, CUBE[1] + grow
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    t_near, t_far = near.max(axis=1), far.min(axis=1)
    hit = (t_near <= t_far) & (t_near > EPS)
    return np.where(hit, t_near, np.inf), near.argmax(axis=1)


def cast(o, d, grow=0.0):
    """First hit of unit rays: (t (N,), label (N,): 0 sphere A, 1 sphere B, 2 plane, 3 cube,
    -1 none, normal (N, 3))."""
    spheres = _spheres(o, d, grow)
    box_t, box_axis = _box(o, d, grow)
    ts = np.column_stack([spheres, _plane(o, d, grow), box_t])
    label = np.argmin(ts, axis=1)
    t = ts[np.arange(len(o)), label]
    label = np.where(np.isfinite(t), label, -1)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    normal = np.zeros_like(o)
    for k, (c, r) in enumerate((SPHERE_A, SPHERE_B)):
        normal[label == k] = (p[label == k] - c) / r
    normal[label == 2] = (0.0, 0.0, 1.0)
    axis = np.eye(3)[box_axis] * -np.sign(d)
    normal[label == 3] = axis[label == 3]
    return t, label, normal, p


def blocked_upwards(points, grow):
    """(N,) bool: a vertical ray up from each point meets a sphere or the cube (grown by grow)."""
    up = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    o = points + 1e-4 * up
    return np.isfinite(_spheres(o, up, grow)).any(axis=1) | np.isfinite(_box(o, up, grow)[0])


def camera_rays(addon, scene):
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    grid = addon.module("core.render.camera").ray_grid(extracted.scene.camera)
    o, d = grid.rays()
    return o, d / np.linalg.norm(d, axis=1)[:, None], extracted


# --- tests ------------------------------------------------------------------------------------


def test_plane_and_cube_are_extracted_as_triangles(addon, fresh_scene):
    hybrid_scene()
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    assert len(extracted.scene.spheres) == 2
    assert extracted.other_names() == ["Ground", "Box"]
    assert set(extracted.skipped) == {"Ground", "Box"}
    colors = {item.name: item.colors for item in extracted.others()}
    assert len(colors["Ground"]) == 2  # one row per triangle of the plane's one quad
    np.testing.assert_allclose(colors["Ground"], np.tile(PLANE_COLOR, (2, 1)), atol=1e-6)
    seg, rng = extracted.sphere_tessellation
    assert seg.tolist() == [32, 32] and rng.tolist() == [16, 16]


def test_uv_tessellation_is_inferred_only_for_uv_spheres(addon, fresh_scene):
    add_camera()
    add_uv_sphere("UV", segments=12, rings=7, location=(-2, 0, 0))
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, location=(2, 0, 0))
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    names = [
        extracted.names[i] for i in extracted.instance_names[extracted.scene.spheres.object_id]
    ]
    seg, rng = extracted.sphere_tessellation
    found = {name: (int(s), int(r)) for name, s, r in zip(names, seg, rng, strict=True)}
    assert found == {"UV": (12, 7), "Icosphere": (0, 0)}


def test_f12_hybrid_depth_and_shadows_both_ways(addon, fresh_scene, tmp_path):
    """F12 with embreex: the plane and the cube are in the image at their exact depth, the
    spheres shadow the plane, the cube shadows sphere B, lit surfaces follow Lambert with each
    object's colour."""
    pytest.importorskip("embreex")
    scene = hybrid_scene()
    assert scene.analytic_spheres.trace_meshes  # on by default with embreex
    channels = read_exr(render_engine_exr(tmp_path, scene))
    prefix = scene.view_layers[0].name + "."
    h, w = 72, 96
    depth = channels[prefix + "Depth.Z"].reshape(-1)
    rgb = np.stack([channels[prefix + "Combined." + c] for c in "RGB"], axis=-1).reshape(-1, 3)

    o, d, _ = camera_rays(addon, scene)
    t, label, normal, p = cast(o, d)
    robust = (label == cast(o, d, 0.03)[1]) & (label == cast(o, d, -0.03)[1])
    assert robust.sum() > 0.9 * h * w
    for k in range(4):
        assert (robust & (label == k)).sum() >= 20, k  # every object is in view
    # Depth (along the view axis) wherever the first hit is unambiguous.
    axis = -np.array(scene.camera.matrix_world.to_3x3().col[2])
    expected = np.where(label >= 0, (p - o) @ axis, 1e10)
    hit = robust & (label >= 0)
    np.testing.assert_allclose(depth[hit], expected[hit], rtol=1e-5)
    assert np.all(depth[robust & (label < 0)] >= 1e9)

    # Shadows from a sun straight down: blocked when a vertical ray meets another object.
    albedo = np.where((label == 2)[:, None], PLANE_COLOR, 0.8)
    facing = hit & (normal[:, 2] > 0.3)
    shadow = facing & blocked_upwards(p, -0.06)
    lit = facing & ~blocked_upwards(p, 0.06)
    lambert = albedo * normal[:, 2:3]
    k = np.median(rgb[lit] / lambert[lit])
    assert k > 0
    np.testing.assert_allclose(rgb[lit], k * lambert[lit], rtol=0.02, atol=1e-4 * k)
    assert np.all(rgb[shadow] <= 0.02 * k * lambert[shadow])
    on_plane = shadow & (label == 2)
    under_a = on_plane & (np.hypot(p[:, 0], p[:, 1]) < 1.0)
    assert under_a.sum() >= 5  # sphere A's shadow on the plane (analytic -> mesh)
    assert (shadow & (label == 1)).sum() >= 5  # the cube's shadow on sphere B (mesh -> analytic)
    assert (lit & (label == 2)).sum() > 500 and (lit & (label == 1)).sum() >= 5


def test_operator_traces_other_meshes_like_the_engine(addon, fresh_scene, tmp_path):
    """The panel's Render button gives the same hybrid image as core.render with the hybrid
    backend, and reports the traced meshes."""
    pytest.importorskip("embreex")
    scene = hybrid_scene(48, 36)
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    props = scene.analytic_spheres
    assert props.last_meshes_traced == 2 and props.last_left_out == ""
    image = bpy.data.images["Analytic Spheres"]
    pixels = np.empty(48 * 36 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    got = addon.module("core.frame").from_blender(pixels, 48, 36, 4)
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    found = addon.module("hybrid").scene_backend(extracted, "ANALYTIC", True)
    settings = addon.module("render_settings").settings_from_props(props, passes=("combined",))
    reference = addon.module("core.render").render(
        extracted.scene, settings, workers=1, backend=found.backend
    )
    np.testing.assert_allclose(got, reference.combined, atol=1e-6)
    spheres_only = addon.module("core.render").render(extracted.scene, settings, workers=1)
    changed = np.abs(got - spheres_only.combined).max(axis=-1) > 1e-3
    assert changed.sum() > 300  # the plane and the cube


def test_trace_meshes_off_renders_spheres_only(addon, fresh_scene):
    scene = hybrid_scene(48, 36)
    props = scene.analytic_spheres
    props.trace_meshes = False
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    assert props.last_meshes_traced == 0 and props.last_skipped == 2
    pixels = np.empty(48 * 36 * 4, np.float32)
    bpy.data.images["Analytic Spheres"].pixels.foreach_get(pixels)
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    settings = addon.module("render_settings").settings_from_props(props, passes=("combined",))
    reference = addon.module("core.render").render(extracted.scene, settings, workers=1)
    got = addon.module("core.frame").from_blender(pixels, 48, 36, 4)
    np.testing.assert_allclose(got, reference.combined, atol=1e-6)


# --- Compare ------------------------------------------------------------------------------------


def _image(name):
    image = bpy.data.images[name]
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(h, w, 4)[::-1]  # rows top-first


def test_compare_shows_three_heatmaps_and_the_figures(addon, fresh_scene):
    """Compare: a 16 x 8 UV sphere in the upper left of the frame over a traced ground plane;
    three heatmap images (frame + legend) and the panel's figures, checked against a closed-form
    silhouette of the sphere."""
    pytest.importorskip("embreex")
    add_camera(location=(0.0, -6.0, 0.0), rotation=(np.pi / 2, 0.0, 0.0), lens=35.0)
    center, radius = np.array([-0.9, 0.0, 0.5]), 1.0
    add_uv_sphere("S", segments=16, rings=8, radius=radius, location=tuple(center))
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(0.0, 0.0, -1.2))
    add_light("POINT", location=(2.0, -4.0, 4.0), energy=800.0)
    scene = bpy.context.scene
    width, height = 40, 30
    scene.render.resolution_x, scene.render.resolution_y = width, height
    props = scene.analytic_spheres
    props.backend = "COMPARE"
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}

    names = addon.module("compare_job").IMAGE_NAMES
    images = {key: _image(name) for key, name in names.items()}
    for key, rgba in images.items():
        assert rgba.shape == (height + 17, width, 4), key  # the frame + a 17 px legend strip
        assert len(np.unique(rgba[height:].reshape(-1, 4), axis=0)) >= 3, key  # legend drawn
    # Closed-form silhouette of the analytic sphere through the pixel centres.
    o, d, _ = camera_rays(addon, scene)
    f = o - center
    b = np.einsum("ij,ij->i", f, d)
    covered = (b * b - np.einsum("ij,ij->i", f, f) + radius**2 > 0).reshape(height, width)
    silhouette = images["silhouette"][:height, :, :3]
    colors = addon.module("core.compare.heatmap").SILHOUETTE_COLORS
    both = np.all(np.abs(silhouette - colors["both"][:3]) < 1e-3, axis=-1)
    sphere_only = np.all(np.abs(silhouette - colors["analytic only"][:3]) < 1e-3, axis=-1)
    mesh_only = np.all(np.abs(silhouette - colors["mesh only"][:3]) < 1e-3, axis=-1)
    np.testing.assert_array_equal(both | sphere_only, covered)  # row order and coverage
    assert not mesh_only.any()  # the mesh is inscribed in the sphere
    assert sphere_only.sum() == props.last_analytic_only > 0 and props.last_mesh_only == 0
    assert props.last_iou == pytest.approx(both.sum() / covered.sum())
    rows, cols = np.nonzero(covered)
    assert rows.mean() < height / 2 and cols.mean() < width / 2  # upper left, as placed
    # Error heatmaps: colours vary over the sphere, background is "no data".
    no_data = addon.module("core.compare.heatmap").NO_DATA
    for key in ("depth_error", "normal_error"):
        rgb = images[key][:height, :, :3]
        assert np.allclose(rgb[~covered], no_data[:3], atol=1e-3), key
        assert len(np.unique(rgb[both].round(4), axis=0)) >= 5, key
    # Figures: 16 x 8 bounds (DESIGN.md): radial gap 1 - cos(pi/16) cos(pi/16), flat normals
    # within 2 arccos(h_min / r) of the sphere's.
    h_min = np.cos(np.pi / 16) * np.cos(np.pi / 16)
    assert props.last_compare_spheres == 1
    assert 0 < props.last_depth_p95 <= props.last_depth_max
    assert props.last_depth_max > (1 - h_min) / 4  # a coarse mesh: clearly visible errors
    assert 0 < props.last_normal_p95 <= np.degrees(2 * np.arccos(h_min)) + 1e-6
    assert props.last_speed_ratio > 0
    # The rendered image is the hybrid one (the plane shows under the sphere).
    assert _image("Analytic Spheres").shape == (height, width, 4)


def test_compare_without_uv_spheres_says_so(addon, fresh_scene):
    pytest.importorskip("embreex")
    add_camera()
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2)
    props = bpy.context.scene.analytic_spheres
    props.backend = "COMPARE"
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    assert props.last_compare_spheres == 0
    assert "UV spheres" in props.last_compare_note


# --- without embreex ------------------------------------------------------------------------------

NO_EMBREEX = r"""
import json, sys
sys.modules["embreex"] = None  # embreex cannot be imported in this process
import bpy
zip_path, repo_dir, out_dir = sys.argv[1:4]
bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
repos = bpy.context.preferences.extensions.repos
repos.new(name="noembreex", module="noembreex", custom_directory=repo_dir)
assert bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="noembreex", enable_on_install=True) == {"FINISHED"}
scene = bpy.context.scene
cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
scene.collection.objects.link(cam)
cam.location, cam.rotation_euler = (0, -8, 0), (1.5707963267948966, 0, 0)
scene.camera = cam
bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0)
for i, name in enumerate(["Ground", "Box", "Wall", "Roof"]):
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(-3 + 2 * i, 2, -2))
    bpy.context.object.name = name
scene.render.resolution_x, scene.render.resolution_y = 32, 24
props = scene.analytic_spheres
result = {"trace_default": props.trace_meshes}
props.trace_meshes = True  # asked for, but embreex is missing
result["operator"] = sorted(bpy.ops.analytic_spheres.render())
result["left_out"] = props.last_left_out
result["traced"] = props.last_meshes_traced
result["spheres"] = props.last_spheres
layer = scene.view_layers[0]
layer.use_pass_z = True
scene.render.engine = "ANALYTIC_SPHERES"
settings = scene.render.image_settings
if hasattr(settings, "media_type"):
    settings.media_type = "MULTI_LAYER_IMAGE"
settings.file_format = "OPEN_EXR_MULTILAYER"
settings.color_depth = "32"
settings.exr_codec = "NONE"
scene.render.filepath = out_dir + "/frame"
result["f12"] = sorted(bpy.ops.render.render(write_still=True))
print("RESULT " + json.dumps(result))
"""


def test_without_embreex_spheres_only_and_the_left_out_meshes_reported(addon, tmp_path):
    """A real bpy process in which embreex cannot be imported: the operator and F12 render the
    sphere alone, and the warning names the left-out meshes and what to install."""
    import subprocess
    import sys

    script = tmp_path / "no_embreex.py"
    script.write_text(NO_EMBREEX)
    repo_dir = tmp_path / "repo"
    repo_dir.mkdir()
    run = subprocess.run(
        [sys.executable, str(script), str(addon.zip_path), str(repo_dir), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    (line,) = [x for x in run.stdout.splitlines() if x.startswith("RESULT ")]
    import json

    result = json.loads(line[len("RESULT ") :])
    assert result["trace_default"] is False  # off by default without embreex
    assert result["operator"] == ["FINISHED"] and result["f12"] == ["FINISHED"]
    assert result["spheres"] == 1 and result["traced"] == 0
    left_out = result["left_out"]
    assert left_out.startswith("4 mesh objects left out (Ground, Box, Wall, ...)")
    assert "pip install embreex" in left_out
    warnings = [x for x in run.stdout.splitlines() if x.startswith("Warning:")]
    assert len(warnings) == 2 and all("4 mesh objects left out" in x for x in warnings)
    # F12: the sphere is there, the cubes are not (background depth where they would be).
    (path,) = tmp_path.glob("frame*.exr")
    depth = next(v for k, v in read_exr(path).items() if k.endswith("Depth.Z"))
    assert depth.shape == (24, 32)
    assert 20 < (depth < 1e9).sum() < 24 * 32 / 2  # the sphere only
    assert np.all(depth[-3:] >= 1e9)  # the cubes' row (z = -2) is empty


def test_other_meshes_keep_every_instance_and_never_override(addon, fresh_scene):
    """Linked duplicates and collection instances of a cube become one triangle set per
    instance at its own world transform; a sphere overridden "Never" is traced as a mesh."""
    add_camera()
    add_uv_sphere("S")
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(3, 0, 0))
    cube = bpy.context.object
    cube.name = "Cube"
    twin = cube.copy()  # a linked duplicate
    twin.location = (-3, 0, 0)
    bpy.context.scene.collection.objects.link(twin)
    never = add_uv_sphere("Never", location=(0, 0, 3))
    never.analytic_spheres_mode = "NEVER"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    extracted = addon.module("extract").extract(depsgraph)
    found = {item[4]: item[1] for item in extracted.others()}
    assert sorted(found) == ["Cube", "Cube.001", "Never"]
    assert len(extracted.scene.spheres) == 1
    np.testing.assert_allclose(found["Cube.001"][0][:3, 3], (-3, 0, 0))
    # A collection instance of the cube (the depsgraph iterator path) adds its instances.
    collection = bpy.data.collections.new("Cubes")
    collection.objects.link(cube)
    empty = bpy.data.objects.new("Instancer", None)
    empty.instance_type = "COLLECTION"
    empty.instance_collection = collection
    empty.location = (0, 5, 0)
    bpy.context.scene.collection.objects.link(empty)
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    cubes = [m for item in extracted.others() if item[4] == "Cube" for m in item[1]]
    offsets = sorted(tuple(np.round(m[:3, 3], 6)) for m in cubes)
    assert offsets == [(3.0, 0.0, 0.0), (3.0, 5.0, 0.0)]
    if addon.module("core.backends.mesh").embreex_available():
        backend = addon.module("hybrid").other_mesh_backend(extracted)
        # 3 cubes x 12 triangles + the 32 x 16 sphere's 2*32 + 2*32*14 triangles.
        assert len(backend) == 3 * 12 + 2 * 32 + 2 * 32 * 14
