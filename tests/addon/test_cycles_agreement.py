"""Silhouette and Depth against Cycles itself: exact point-cloud spheres (geometry nodes Points),
one sample, a tiny pixel filter. Our engine renders the same scene, extracted from the same
depsgraph, so camera framing and depth must agree to within edge pixels."""

import bpy
import numpy as np
import pytest
from helpers import add_camera, geometry_nodes_points_to_instances, render_channels

pytestmark = [pytest.mark.bpy, pytest.mark.cycles]


def _render(scene, engine, tmp_path, name):
    channels = render_channels(tmp_path, scene, engine, name)
    return channels["Depth.Z"], channels["Combined.A"]


def test_silhouette_and_depth_match_cycles(addon, fresh_scene, tmp_path):
    scene = fresh_scene
    add_camera(location=(2.0, -6.0, 0.3), rotation=(np.pi / 2, 0.0, 0.05), lens=35.0, shift_x=0.05)
    host = bpy.data.objects.new("Points", bpy.data.meshes.new("Points"))
    scene.collection.objects.link(host)
    host.location = (0.0, 0.0, 0.0)
    geometry_nodes_points_to_instances(host, None, 5, as_points=True)  # radius 0.25 at x = i
    scene.render.resolution_x, scene.render.resolution_y = 48, 20
    scene.render.film_transparent = True
    scene.view_layers[0].use_pass_z = True
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    scene.cycles.device = "CPU"
    depth_cycles, alpha_cycles = _render(scene, "CYCLES", tmp_path, "cycles")
    scene.analytic_spheres.shadows = False
    depth_ours, alpha_ours = _render(scene, "ANALYTIC_SPHERES", tmp_path, "ours")
    covered_cycles, covered_ours = depth_cycles < 1e9, depth_ours < 1e9
    assert covered_cycles.sum() > 40  # the spheres are in view
    differ = covered_cycles != covered_ours
    # Disagreement only on silhouette edges: every differing pixel has a neighbour that both
    # agree is covered or not covered differently (i.e. it lies on an edge), and few of them.
    assert differ.sum() <= 0.05 * covered_cycles.sum() + 2, differ.sum()
    padded = np.pad(covered_cycles, 1)
    window = [
        padded[1 + dy : 1 + dy + 20, 1 + dx : 1 + dx + 48] for dy in (-1, 0, 1) for dx in (-1, 0, 1)
    ]
    on_edge = np.any(window, axis=0) & ~np.all(window, axis=0)
    assert np.all(on_edge[differ])
    both = covered_cycles & covered_ours
    np.testing.assert_allclose(depth_ours[both], depth_cycles[both], rtol=2e-3)
    np.testing.assert_array_equal(alpha_ours > 0.5, covered_ours)
