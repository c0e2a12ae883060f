"""Rendering through the operator and the render engine, against core.render of the extracted
scene, Blender's own camera projection and the multilayer EXR Blender writes."""

import dataclasses

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from exr import read_exr
from helpers import add_camera, add_light, add_uv_sphere, render_engine_exr, use_float_exr
from mathutils import Vector

from core.scene import RenderSettings

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]


def small_scene():
    add_camera(location=(0.0, -8.0, 0.5), rotation=(np.pi / 2, 0.0, 0.0), lens=40.0)
    add_uv_sphere(name="Big", radius=1.0, location=(0.0, 0.0, 0.0)).pass_index = 3
    add_uv_sphere(name="Small", radius=0.4, location=(1.5, -1.0, 0.8), segments=16, rings=8)
    add_light("POINT", location=(2.0, -4.0, 4.0), energy=800.0)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 40, 30
    # one sample: depth and coverage at the pixel centres, where the tests compute them
    scene.analytic_spheres.samples = 1
    return scene


def core_reference(addon, scene, passes=("combined", "depth", "normal", "index_ob")):
    """core.render of the extracted scene with the panel's settings."""
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    render_settings = addon.module("render_settings")
    settings = render_settings.settings_from_props(scene.analytic_spheres, passes=passes)
    render = addon.module("core.render").render
    return render(extracted.scene, settings, workers=1), extracted


def test_operator_execute_matches_core_render(addon, fresh_scene):
    scene = small_scene()
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    image = bpy.data.images["Analytic Spheres"]
    assert tuple(image.size) == (40, 30)
    pixels = np.empty(40 * 30 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    got = addon.module("core.frame").from_blender(pixels, 40, 30, 4)
    reference, extracted = core_reference(addon, scene)
    np.testing.assert_allclose(got, reference.combined, atol=1e-6)
    assert got[:, :, :3].max() > 0.05  # lit
    props = scene.analytic_spheres
    assert props.last_spheres == 2 and props.last_skipped == 0
    assert props.last_seconds > 0 and props.last_rays_per_second > 0


def test_percentage_resolution_and_shading_modes(addon, fresh_scene):
    scene = small_scene()
    props = scene.analytic_spheres
    props.resolution_mode, props.resolution_percentage = "PERCENTAGE", 50
    props.shading = "NORMAL"
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    image = bpy.data.images["Analytic Spheres"]
    assert tuple(image.size) == (20, 15)


def test_camera_agrees_with_world_to_camera_view(addon, fresh_scene):
    """The pixel where a sphere's centre projects (Blender's own projection) is covered, and the
    Depth pass there is the distance along the view axis minus the radius."""
    scene = small_scene()
    cam = scene.camera
    reference, extracted = core_reference(addon, scene)
    view_axis = -np.array(cam.matrix_world.to_3x3().col[2])
    for name in ("Big", "Small"):
        obj = bpy.data.objects[name]
        ndc = world_to_camera_view(scene, cam, obj.matrix_world.translation)
        x = int(ndc.x * 40)
        y = int((1 - ndc.y) * 30)  # frame rows are top-first
        radius = obj.dimensions.x / 2
        depth = float((np.array(obj.matrix_world.translation) - np.array(cam.location)) @ view_axis)
        assert reference.depth[y, x] == pytest.approx(depth - radius, abs=0.05 * radius)
    # A point just outside the big sphere's silhouette misses (background depth).
    edge = world_to_camera_view(scene, cam, Vector((0.0, 0.0, 1.6)))
    assert reference.depth[int((1 - edge.y) * 30), int(edge.x * 40)] >= 1e9


def test_engine_render_writes_passes_matching_core(addon, fresh_scene, tmp_path):
    scene = small_scene()
    path = render_engine_exr(tmp_path, scene)
    reference, _ = core_reference(addon, scene)
    result = bpy.data.images["Render Result"]
    assert result is not None
    channels = read_exr(path)
    prefix = scene.view_layers[0].name + "."
    combined = np.stack([channels[prefix + "Combined." + c] for c in "RGBA"], axis=-1)
    np.testing.assert_allclose(combined, reference.combined, atol=1e-6)
    np.testing.assert_allclose(channels[prefix + "Depth.Z"], reference.depth, rtol=1e-6)
    normal = np.stack([channels[prefix + "Normal." + c] for c in "XYZ"], axis=-1)
    np.testing.assert_allclose(normal, reference.normal, atol=1e-6)
    index = "Object Index" if bpy.app.version >= (5, 0, 0) else "IndexOB"
    np.testing.assert_array_equal(channels[f"{prefix}{index}.X"], reference.index_ob)
    assert set(np.unique(reference.index_ob)) == {0.0, 3.0}  # background / Small, Big


def test_engine_reports_missing_camera(addon, fresh_scene):
    add_uv_sphere()
    scene = bpy.context.scene
    scene.render.engine = "ANALYTIC_SPHERES"
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.render.render()


def test_cancel_leaves_previous_image_and_figures(addon, fresh_scene):
    scene = small_scene()
    scene.analytic_spheres.samples = 1
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    image = bpy.data.images["Analytic Spheres"]
    before = np.empty(40 * 30 * 4, np.float32)
    image.pixels.foreach_get(before)
    figures = scene.analytic_spheres.last_seconds
    bpy.data.objects["Big"].location.x += 0.5  # a new render would differ
    # 64 tiles in a row: more than any machine's workers (a step renders a tile per worker)
    scene.render.resolution_x = 64 * RenderSettings().tile_size
    assert bpy.ops.analytic_spheres.render(cancel_after_tiles=2) == {"CANCELLED"}
    after = np.empty(40 * 30 * 4, np.float32)
    image.pixels.foreach_get(after)
    assert tuple(image.size) == (40, 30)
    np.testing.assert_array_equal(before, after)
    assert scene.analytic_spheres.last_seconds == figures


def test_cancel_of_a_first_render_leaves_no_image(addon, fresh_scene):
    """Esc (here: cancel after the first piece) during a first render with many samples: the
    running pieces stop, no half-rendered "Analytic Spheres" image is made."""
    scene = small_scene()
    scene.analytic_spheres.samples = 64
    scene.render.resolution_x, scene.render.resolution_y = 400, 40  # pieces of two tiles
    assert "Analytic Spheres" not in bpy.data.images
    assert bpy.ops.analytic_spheres.render(cancel_after_tiles=1) == {"CANCELLED"}
    assert "Analytic Spheres" not in bpy.data.images
    assert scene.analytic_spheres.last_spheres == -1  # no figures of a render that did not end


def test_engine_says_what_it_left_out_once_per_animation(addon, fresh_scene, tmp_path, capfd):
    """F12 reports what the render leaves out (motion blur here) as a warning once per
    animation, not once per frame; a still says it again."""
    scene = small_scene()
    scene.render.use_motion_blur = True
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.engine = "ANALYTIC_SPHERES"
    scene.render.filepath = str(tmp_path / "anim_")
    capfd.readouterr()
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    assert len(sorted(tmp_path.glob("anim_*"))) == 3
    assert capfd.readouterr().out.count("motion blur is not rendered") == 1
    assert bpy.ops.render.render() == {"FINISHED"}
    assert capfd.readouterr().out.count("motion blur is not rendered") == 1


def _snapshot():
    """Everything the user's .blend holds except our image and settings."""
    bpy.context.view_layer.update()
    state = {}
    for obj in bpy.data.objects:
        state[("object", obj.name)] = (
            tuple(map(tuple, obj.matrix_world)),
            obj.hide_render,
            obj.pass_index,
            tuple(obj.color),
            len(obj.modifiers),
        )
    for mesh in bpy.data.meshes:
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        state[("mesh", mesh.name)] = co.tobytes()
    for attr in ("cameras", "lights", "materials", "worlds", "collections", "node_groups"):
        state[attr] = sorted(x.name for x in getattr(bpy.data, attr))
    render = bpy.context.scene.render
    state["render"] = (render.resolution_x, render.resolution_y, render.resolution_percentage)
    state["images"] = sorted(i.name for i in bpy.data.images if i.name != "Analytic Spheres")
    state["frame"] = bpy.context.scene.frame_current
    return state


def test_render_leaves_the_blend_data_unchanged(addon, fresh_scene):
    small_scene()
    before = _snapshot()
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    assert _snapshot() == before
    bpy.context.scene.render.engine = "ANALYTIC_SPHERES"
    bpy.ops.render.render()
    after = _snapshot()
    after["images"] = [name for name in after["images"] if name != "Render Result"]
    assert after == before


def test_ellipsoid_renders_as_its_exact_silhouette(addon, fresh_scene):
    """A sphere scaled (3, 1, 1) seen from the front: an ellipse 3 times wider than high."""
    scene = fresh_scene
    add_camera(location=(0.0, -20.0, 0.0), type="ORTHO", ortho_scale=8.0)
    ball = add_uv_sphere(name="Egg", radius=1.0, segments=64, rings=32)
    ball.scale = (3.0, 1.0, 1.0)
    scene.render.resolution_x, scene.render.resolution_y = 80, 80
    scene.analytic_spheres.shading = "NORMAL"
    scene.analytic_spheres.samples = 1  # depth at the pixel centre
    reference, extracted = core_reference(addon, scene)
    assert len(extracted.scene.ellipsoids) == 1
    covered = reference.depth < 1e9
    pixel = 8.0 / 80
    columns = np.flatnonzero(covered.any(axis=0))
    rows = np.flatnonzero(covered.any(axis=1))
    assert (columns[-1] - columns[0] + 1) * pixel == pytest.approx(6.0, abs=2 * pixel)
    assert (rows[-1] - rows[0] + 1) * pixel == pytest.approx(2.0, abs=2 * pixel)
    # Pixel (40, 40) looks along -y through x = z = +-half a pixel: the surface of
    # (x/3)^2 + y^2 + z^2 = 1 is at |y| = sqrt(1 - (x/3)^2 - z^2) in front of the centre.
    half = pixel / 2
    expected = 20.0 - np.sqrt(1.0 - (half / 3) ** 2 - half**2)
    assert reference.depth[40, 40] == pytest.approx(expected, abs=1e-5)


def test_engine_renders_animation_frames(addon, fresh_scene, tmp_path):
    """bpy.ops.render.render(animation=True) (what `blender -b file.blend -a` runs) writes one
    correct file per frame: a keyframed sphere moves across the image."""
    scene = small_scene()
    big = bpy.data.objects["Big"]
    for frame, x in ((1, -1.0), (3, 1.0)):
        big.location.x = x
        big.keyframe_insert("location", index=0, frame=frame)
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.engine = "ANALYTIC_SPHERES"
    use_float_exr(scene)
    scene.view_layers[0].use_pass_z = True
    scene.render.filepath = str(tmp_path / "anim_")
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    paths = sorted(tmp_path.glob("anim_*.exr"))
    assert [p.name for p in paths] == ["anim_0001.exr", "anim_0002.exr", "anim_0003.exr"]
    prefix = scene.view_layers[0].name + "."
    centroids = []
    for path in paths:
        depth = read_exr(path)[prefix + "Depth.Z"]
        big_pixels = np.argwhere((depth < 1e9) & (np.abs(depth - 7.0) < 1.0))
        centroids.append(big_pixels[:, 1].mean())
    assert centroids[0] < centroids[1] < centroids[2]


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_viewport_projection_gives_the_same_camera(addon, fresh_scene, kind):
    """The Rendered viewport rebuilds a camera from a view and projection matrix; fed the
    matrices Blender computes for the scene camera (calc_matrix_camera), it renders the same
    Depth as the camera itself."""
    scene = small_scene()
    cam = scene.camera
    cam.data.type = kind
    cam.data.shift_x, cam.data.shift_y = 0.1, -0.05
    depsgraph = bpy.context.evaluated_depsgraph_get()
    extract_module = addon.module("extract")
    found = extract_module.extract(depsgraph)
    projection = cam.calc_matrix_camera(depsgraph, x=40, y=30)
    viewport = extract_module.camera_from_projection(
        cam.matrix_world.inverted(), projection, 40, 30
    )
    render = addon.module("core.render").render
    settings = addon.module("core.scene").RenderSettings(passes=("combined", "depth"))
    ours = render(found.scene, settings, workers=1).depth
    theirs = render(dataclasses.replace(found.scene, camera=viewport), settings, workers=1).depth
    np.testing.assert_allclose(theirs, ours, rtol=1e-6)
    assert (ours < 1e9).sum() > 50


def test_mesh_and_compare_backends(addon, fresh_scene):
    """The Mesh backend traces the objects' own triangles (Big 32 x 16, Small 16 x 8): the
    panel's image is that render; on interior pixels (the ray passes within h_min of the
    centre, so the inscribed mesh is always hit) the depth is never nearer than the sphere's
    and at most core.compare.uvsphere.depth_error_bound farther (per pixel, converted to depth along
    the view axis), and the normal within ray_normal_angle_bound."""
    pytest.importorskip("embreex")
    scene = small_scene()
    props = scene.analytic_spheres
    props.shading = "NORMAL"
    props.backend = "MESH"
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    image = bpy.data.images["Analytic Spheres"]
    mesh_rgba = np.empty(40 * 30 * 4, np.float32)
    image.pixels.foreach_get(mesh_rgba)
    props.backend = "COMPARE"
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    for name in addon.module("compare_job").IMAGE_NAMES.values():
        heatmap = bpy.data.images[name]
        assert heatmap.size[0] == 40 and heatmap.size[1] > 30  # image + colour bar
    job = addon.module("render_settings")
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    passes = ("combined", "depth", "normal", "sphere_id")
    settings = job.settings_from_props(props, passes=passes)
    render = addon.module("core.render").render
    analytic = render(extracted.scene, settings, workers=1)
    backend = addon.module("mesh_backend").mesh_backend(extracted)
    mesh = render(extracted.scene, settings, workers=1, backend=backend)
    got = addon.module("core.frame").from_blender(mesh_rgba, 40, 30, 4)
    np.testing.assert_allclose(got, mesh.combined, atol=1e-6)
    # Per pixel: the analytic hit's sphere, the ray's distance b to its centre, |d| (t along
    # these rays is depth along the view axis, so a unit-t gap g is a depth gap g / |d|).
    uvsphere = addon.module("core.compare.uvsphere")
    grid = addon.module("core.render.camera").ray_grid(extracted.scene.camera)
    ys, xs = np.mgrid[0:30, 0:40]
    d = grid.direction + xs[..., None] * grid.direction_dx + ys[..., None] * grid.direction_dy
    length = np.linalg.norm(d, axis=-1)
    spheres = extracted.scene.spheres
    hit = analytic.sphere_id >= 0
    k = np.searchsorted(spheres.object_id, analytic.sphere_id[hit])
    assert np.array_equal(spheres.object_id[k], analytic.sphere_id[hit])
    segments = np.array([32, 16])[k]  # object_id follows the objects: Big, Small
    rings = np.array([16, 8])[k]
    assert np.allclose(spheres.radii[k], np.where(segments == 32, 1.0, 0.4))
    to_center = spheres.centers[k] - grid.origin
    b = np.linalg.norm(np.cross(to_center, d[hit] / length[hit, None]), axis=-1)
    h_min = spheres.radii[k] * uvsphere.inscribed_ratio(segments, rings)
    interior = b < h_min * (1 - 1e-6)
    assert interior.sum() > 100
    assert np.all(mesh.depth[hit][interior] < 1e9)  # watertight: always hit
    gap = (mesh.depth[hit] - analytic.depth[hit])[interior]
    bound = (uvsphere.depth_error_bound(b, spheres.radii[k], segments, rings) / length[hit])[
        interior
    ]
    assert gap.min() >= -1e-5
    assert np.all(gap <= bound * (1 + 1e-4) + 1e-5), (gap - bound).max()
    assert gap.max() > 0.2 * bound.max()  # the facets are really there
    cosine = np.sum(mesh.normal[hit][interior] * analytic.normal[hit][interior], axis=-1)
    angle = np.arccos(np.clip(cosine, -1.0, 1.0))
    assert np.all(angle <= uvsphere.ray_normal_angle_bound(segments, rings)[interior] + 1e-6)
    assert angle.max() > 0.01


def test_animation_follows_camera_markers(addon, fresh_scene, tmp_path):
    """Markers bound to cameras switch the render camera per frame, as in Blender's pipeline."""
    scene = small_scene()
    near = scene.camera
    far = add_camera(location=(0.0, -16.0, 0.5), rotation=(np.pi / 2, 0.0, 0.0), lens=40.0)
    scene.camera = near
    for frame, cam in ((1, near), (2, far)):
        scene.timeline_markers.new(f"F{frame}", frame=frame).camera = cam
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.engine = "ANALYTIC_SPHERES"
    use_float_exr(scene)
    scene.view_layers[0].use_pass_z = True
    scene.render.filepath = str(tmp_path / "cams_")
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    prefix = scene.view_layers[0].name + "."
    nearest = [read_exr(tmp_path / f"cams_000{f}.exr")[prefix + "Depth.Z"].min() for f in (1, 2)]
    # The nearest surface is the small sphere's front (centre at y = -1, radius 0.4): 8 - 1 - 0.4
    # from the near camera, 8 more from the far one.
    assert nearest[0] == pytest.approx(8.0 - 1.0 - 0.4, abs=0.05)
    assert nearest[1] == pytest.approx(nearest[0] + 8.0, abs=0.05)


def test_engine_visibility_matches_the_panel_extraction(addon, fresh_scene, tmp_path):
    """F12 (a render depsgraph) and the panel (viewport depsgraph + render rules) leave out the
    same objects: hidden in render, in a render-disabled or excluded collection, or invisible to
    camera rays."""
    scene = small_scene()
    add_uv_sphere(name="HiddenInRender", radius=0.5, location=(-1.5, -1.0, 0.0)).hide_render = True
    add_uv_sphere(name="NoCamera", radius=0.5, location=(-1.5, -1.0, 1.0)).visible_camera = False
    for name, x in (("Disabled", 1.5), ("Excluded", 0.0)):
        collection = bpy.data.collections.new(name)
        scene.collection.children.link(collection)
        obj = add_uv_sphere(name=f"In{name}", radius=0.5, location=(x, -1.0, -1.2))
        for c in obj.users_collection:
            c.objects.unlink(obj)
        collection.objects.link(obj)
    bpy.data.collections["Disabled"].hide_render = True
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True
    reference, extracted = core_reference(addon, scene)
    assert len(extracted.scene.spheres) == 2  # Big and Small only
    path = render_engine_exr(tmp_path, scene)
    depth = read_exr(path)[scene.view_layers[0].name + ".Depth.Z"]
    np.testing.assert_allclose(depth, reference.depth, rtol=1e-6)


def test_engine_resolution_percentage_and_film_transparent(addon, fresh_scene, tmp_path):
    scene = small_scene()
    scene.render.resolution_percentage = 50
    scene.render.film_transparent = True
    path = render_engine_exr(tmp_path, scene)
    channels = read_exr(path)
    prefix = scene.view_layers[0].name + "."
    alpha = channels[prefix + "Combined.A"]
    assert alpha.shape == (15, 20)
    covered = channels[prefix + "Depth.Z"] < 1e9
    assert covered.any() and not covered.all()
    np.testing.assert_array_equal(alpha[~covered], 0.0)
    assert alpha[covered].min() > 0.0


def test_operator_warns_of_a_scene_without_spheres_and_renders_it(addon, fresh_scene, capfd):
    add_camera()
    bpy.ops.mesh.primitive_cube_add()
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    assert "Analytic Spheres" in bpy.data.images
    warning = "No spheres found in the scene: 1 object skipped (Cube)"
    out = capfd.readouterr().out
    line = next(line for line in out.splitlines() if line.startswith("Warning: 0 spheres, "))
    assert line.endswith(f"; {warning}"), out


def test_image_snapshot_and_restore(addon, fresh_scene):
    """What the modal path's Esc uses after it has shown partial frames."""
    image_module = addon.module("image")
    assert image_module.snapshot_image("Analytic Spheres") is None
    rgba = np.random.default_rng(1).random((6, 5, 4)).astype(np.float32)
    image_module.frame_to_image(rgba, "Analytic Spheres")
    saved = image_module.snapshot_image("Analytic Spheres")
    np.testing.assert_array_equal(saved, rgba)
    image_module.frame_to_image(np.zeros((3, 3, 4), np.float32), "Analytic Spheres")
    image_module.restore_image("Analytic Spheres", saved)
    np.testing.assert_array_equal(image_module.snapshot_image("Analytic Spheres"), rgba)
    image_module.restore_image("Analytic Spheres", None)
    assert "Analytic Spheres" not in bpy.data.images


@pytest.mark.parametrize("crop", [True, False])
def test_engine_render_border(addon, fresh_scene, tmp_path, crop):
    """Render farms split frames with borders: the border's pixels equal the full frame's."""
    scene = small_scene()
    render = scene.render
    render.use_border, render.use_crop_to_border = True, crop
    render.border_min_x, render.border_max_x = 0.25, 0.75
    render.border_min_y, render.border_max_y = 0.1, 0.6
    path = render_engine_exr(tmp_path, scene)
    reference, _ = core_reference(addon, scene)
    depth = read_exr(path)[scene.view_layers[0].name + ".Depth.Z"]
    # x: 10..30 of 40; y (from the bottom): 3..18 of 30 -> rows 12..27 from the top.
    expected = reference.depth[12:27, 10:30]
    if crop:
        np.testing.assert_allclose(depth, expected, rtol=1e-6)
    else:
        assert depth.shape == (30, 40)
        np.testing.assert_allclose(depth[12:27, 10:30], expected, rtol=1e-6)
    assert (expected < 1e9).any()


def test_panel_reports_spheres_hidden_only_in_the_viewport(addon, fresh_scene, tmp_path):
    """Spheres hidden only in the viewport (hide_viewport, the eye icon, a collection disabled in
    viewports) are absent from the viewport depsgraph the panel traces although F12 renders them:
    the panel names each of them in a warning; hidden-in-render ones and a collection hidden by
    the view layer's eye (still in the depsgraph, rendered) are not named."""
    scene = small_scene()
    add_uv_sphere(name="NoViewport", radius=0.3, location=(-1.5, -1.0, 1.0)).hide_viewport = True
    add_uv_sphere(name="EyeHidden", radius=0.3, location=(-1.5, -1.0, 0.0)).hide_set(True)
    both = add_uv_sphere(name="HiddenBoth", radius=0.3, location=(-1.5, -1.0, -1.0))
    both.hide_viewport = both.hide_render = True
    for name, x in (("ViewportOff", 1.5), ("LayerEye", 0.0)):
        collection = bpy.data.collections.new(name)
        scene.collection.children.link(collection)
        obj = add_uv_sphere(name=f"In{name}", radius=0.3, location=(x, -1.0, -1.2))
        for c in obj.users_collection:
            c.objects.unlink(obj)
        collection.objects.link(obj)
    bpy.data.collections["ViewportOff"].hide_viewport = True
    bpy.context.view_layer.layer_collection.children["LayerEye"].hide_viewport = True
    extract_module = addon.module("extract")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    hidden = sorted(extract_module.viewport_hidden_names(depsgraph))
    assert hidden == ["EyeHidden", "InViewportOff", "NoViewport"]
    # F12 renders the three (and InLayerEye); the panel's depsgraph has Big, Small, InLayerEye.
    reference, extracted = core_reference(addon, scene)
    assert len(extracted.scene.spheres) == 3
    depth = read_exr(render_engine_exr(tmp_path, scene))[scene.view_layers[0].name + ".Depth.Z"]
    for name in ("NoViewport", "EyeHidden", "InViewportOff"):
        ndc = world_to_camera_view(scene, scene.camera, bpy.data.objects[name].location)
        y, x = int((1 - ndc.y) * 30), int(ndc.x * 40)
        assert depth[y, x] < reference.depth[y, x] - 1.0, name  # F12 sees it, the panel not
    assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
    left_out = scene.analytic_spheres.last_left_out
    assert "3 objects hidden in the viewport" in left_out
    for name in ("NoViewport", "EyeHidden", "InViewportOff"):
        assert name in left_out
    for name in ("HiddenBoth", "InLayerEye", "Big", "Small"):
        assert name not in left_out


class _Reports:
    """Records ``report(type, message)`` calls as the operator's report() receives them."""

    def __init__(self):
        self.calls = []

    def report(self, kind, message):
        self.calls.append((kind, message))


@pytest.mark.parametrize(
    "outcome,stops",
    [
        ({"RUNNING_MODAL"}, False),
        ({"PASS_THROUGH"}, False),
        ({"FINISHED"}, True),
        ({"CANCELLED"}, True),
        (KeyError("tile"), True),
        (RuntimeError("no GPU"), True),
    ],
)
def test_modal_always_stops_its_timer_when_it_ends(addon, outcome, stops):
    """The modal event runs through run_guarded: any exception (not only ValueError /
    MemoryError) ends the modal with the timer / progress bar stopped and an ERROR report."""
    run_guarded = addon.module("operators").run_guarded
    stopped, reports = [], _Reports()

    def handle():
        if isinstance(outcome, Exception):
            raise outcome
        return outcome

    result = run_guarded(handle, lambda: stopped.append(True), reports)
    assert stopped == ([True] if stops else [])
    if isinstance(outcome, Exception):
        assert result == {"CANCELLED"}
        assert reports.calls == [({"ERROR"}, f"Render failed: {outcome}")]
    else:
        assert result == outcome and reports.calls == []


def test_modal_stops_its_timer_on_keyboard_interrupt(addon):
    run_guarded = addon.module("operators").run_guarded
    stopped = []

    def handle():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_guarded(handle, lambda: stopped.append(True), _Reports())
    assert stopped == [True]


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_camera_view_renders_the_region_with_the_camera_frame_inside(addon, fresh_scene, kind):
    """Rendered shading in camera view: Blender's region projection is the camera projection
    zoomed and offset into the region (here the 40 x 30 camera frame at x 10..50, y 15..45 of
    an 80 x 60 region). viewport_camera renders at the region's size, and the frame's pixels
    equal the scene camera's own render pixel for pixel."""
    scene = small_scene()
    cam = scene.camera
    cam.data.type = kind
    depsgraph = bpy.context.evaluated_depsgraph_get()
    found = addon.module("extract").extract(depsgraph)
    projection = np.array(cam.calc_matrix_camera(depsgraph, x=40, y=30))
    into_region = np.array(
        [[0.5, 0, 0, -0.25], [0, 0.5, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    )  # clip space: x' = x / 2 - w / 4, y' = y / 2
    camera = addon.module("engine").viewport_camera(
        np.array(cam.matrix_world.inverted()), into_region @ projection, 80, 60
    )
    assert (camera.resolution_x, camera.resolution_y) == (80, 60)
    render = addon.module("core.render").render
    settings = addon.module("core.scene").RenderSettings(passes=("combined", "depth"))
    own = render(found.scene, settings, workers=1).depth
    region = render(dataclasses.replace(found.scene, camera=camera), settings, workers=1).depth
    assert region.shape == (60, 80)
    np.testing.assert_allclose(region[15:45, 10:50], own, rtol=1e-6)
    assert (own < 1e9).sum() > 50
    with pytest.raises(ValueError, match="region"):
        addon.module("engine").viewport_camera(np.eye(4), projection, 0, 60)


def test_result_image_keeps_its_pixels_after_save_and_reload(addon, fresh_scene, tmp_path):
    """The "Analytic Spheres" image (and after a second render its new pixels) is packed into
    the .blend: after save + reload it holds exactly the rendered float pixels."""
    scene = small_scene()
    scene.render.film_transparent = True  # alpha < 1 on the silhouette edges
    path = str(tmp_path / "saved.blend")
    for shift in (0.0, 0.3):
        bpy.data.objects["Big"].location.x = shift
        assert bpy.ops.analytic_spheres.render() == {"FINISHED"}
        image = bpy.data.images["Analytic Spheres"]
        rendered = np.empty(40 * 30 * 4, np.float32)
        image.pixels.foreach_get(rendered)
        assert 0.0 < rendered[3::4].mean() < 1.0 and rendered.max() > 0.05
        assert bpy.ops.wm.save_as_mainfile(filepath=path) == {"FINISHED"}
        bpy.ops.wm.open_mainfile(filepath=path)
        image = bpy.data.images["Analytic Spheres"]
        assert image.packed_file is not None and tuple(image.size) == (40, 30)
        reloaded = np.empty(40 * 30 * 4, np.float32)
        image.pixels.foreach_get(reloaded)
        np.testing.assert_array_equal(reloaded, rendered)


@pytest.mark.parametrize("workers,region", [(2, None), (3, (17, 9, 101, 77)), (1, (0, 0, 5, 3))])
def test_render_job_steps_give_core_render_pixels_for_threads_and_regions(
    addon, fresh_scene, workers, region
):
    """The panel's and the engine's steps (core.render.RenderJob: culling, kept maps) give the
    pixels of core.render, for any worker count and render border, and stop their threads."""
    scene = small_scene()
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    extracted = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    render_settings = addon.module("render_settings")
    passes = ("combined", "depth", "normal", "index_ob", "sphere_id")
    settings = render_settings.settings_from_scene(scene, tile_size=32, passes=passes)
    core_render = addon.module("core.render")
    reference = core_render.render(extracted.scene, settings, workers=1)
    job = core_render.RenderJob(extracted.scene, settings, workers=workers, region=region)
    finished = [0]
    while job.step():
        finished.append(job.finished)
    finished.append(job.finished)
    assert job.done and job.fraction == 1.0 and job._pool is None
    # the first step builds the shared maps; a step finishes at most the pieces it keeps in
    # flight (2 per worker), none when it returns while they run
    steps = np.diff(finished)
    assert steps[0] == 0 and np.all(steps <= 2 * workers) and finished[-1] == job.total
    x0, y0, width, height = job.region
    for name in passes:
        expected = getattr(reference, name)[y0 : y0 + height, x0 : x0 + width]
        np.testing.assert_array_equal(job.region_pass(name), expected)
    assert (reference.sphere_id >= 0).mean() > 0.05  # the spheres are in view


def test_engine_depth_of_field_matches_core(addon, fresh_scene, tmp_path, capfd):
    """F12 with a DOF camera (focus object, polygonal aperture) gives core.render's pixels of the
    extracted scene, blurred where the pinhole render is sharp; motion blur is reported."""
    scene = small_scene()
    focus = bpy.data.objects.new("Focus", None)
    scene.collection.objects.link(focus)
    focus.location = (0.7, -5.0, 0.2)  # 3 in front of the camera: both spheres are blurred
    dof = scene.camera.data.dof
    dof.use_dof, dof.focus_object, dof.aperture_fstop = True, focus, 0.05
    dof.aperture_blades, dof.aperture_rotation, dof.aperture_ratio = 5, 0.4, 1.2
    scene.analytic_spheres.samples = 4
    scene.render.use_motion_blur = True
    path = render_engine_exr(tmp_path, scene)
    reference, extracted = core_reference(addon, scene, passes=("combined", "depth"))
    assert extracted.scene.camera.focus_distance == pytest.approx(3.0, abs=1e-5)
    channels = read_exr(path)
    prefix = scene.view_layers[0].name + "."
    combined = np.stack([channels[prefix + "Combined." + c] for c in "RGBA"], axis=-1)
    np.testing.assert_allclose(combined, reference.combined, atol=1e-6)
    np.testing.assert_allclose(channels[prefix + "Depth.Z"], reference.depth, rtol=1e-6)
    pinhole = dataclasses.replace(extracted.scene.camera, use_dof=False)
    settings = addon.module("core.scene").RenderSettings(samples=4)
    render = addon.module("core.render").render
    sharp = render(dataclasses.replace(extracted.scene, camera=pinhole), settings, workers=1)
    blurred = np.abs(reference.combined - sharp.combined).max(axis=2) > 0.05
    assert blurred.sum() > 20
    assert "motion blur is not rendered" in capfd.readouterr().out


def test_the_left_out_line_names_emissive_ellipsoids(addon, fresh_scene):
    """An emissive sphere under a non-uniform scale is an ellipsoid: it shows its emission but
    lights nothing, and the render's left-out line says so."""
    from material_scenes import node_material

    add_camera()
    blob = add_uv_sphere("Blob", segments=16, rings=8)
    blob.scale = (1.0, 2.0, 1.0)
    material, _ = node_material("Glow", "ShaderNodeEmission", Strength=5.0)
    blob.data.materials.append(material)
    extraction = addon.module("extract").extract(bpy.context.evaluated_depsgraph_get())
    assert len(extraction.scene.ellipsoids) == 1
    line = addon.module("render_report").left_out_line(extraction)
    assert "1 emissive ellipsoids light nothing" in line, line
