"""Multi-file outputs appear together or not at all: a frame range whose last frame fails leaves
no frames behind (and no temporary folder); outputs.staged_outputs moves everything at the end."""

from __future__ import annotations

import pytest
from script_helpers import make_sphere_blend

from blender_scripts import outputs

pytestmark = pytest.mark.bpy

bpy = pytest.importorskip("bpy")


def test_staged_outputs_commit_moves_all_and_failure_leaves_nothing(tmp_path):
    (tmp_path / "b.txt").write_text("old")
    with outputs.staged_outputs(tmp_path) as stage:
        stage.path(tmp_path / "a.txt").write_text("A")
        stage.path(tmp_path / "b.txt").write_text("B")
        assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["b.txt"]
    assert (tmp_path / "a.txt").read_text() == "A" and (tmp_path / "b.txt").read_text() == "B"
    with pytest.raises(RuntimeError), outputs.staged_outputs(tmp_path) as stage:
        stage.path(tmp_path / "c.txt").write_text("C")
        stage.path(tmp_path / "b.txt").write_text("new")
        raise RuntimeError("the third file failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    assert (tmp_path / "b.txt").read_text() == "B"


def test_frame_range_failing_at_its_last_frame_leaves_no_frames(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "anim.blend", animate=True, resolution=(9, 9))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    panorama = bpy.data.cameras.new("Panorama")
    panorama.type = "PANO"  # not supported: frame 3 fails
    scene.collection.objects.link(bpy.data.objects.new("Panorama", panorama))
    scene.timeline_markers.new("F1", frame=1).camera = scene.camera
    scene.timeline_markers.new("F3", frame=3).camera = bpy.data.objects["Panorama"]
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_homefile(use_empty=True)
    out = tmp_path / "frames" / "f_####.png"
    out.parent.mkdir()
    result = script(
        "render.py", blend, "-o", out, "--frames", "1:3", "--report", tmp_path / "r.json"
    )
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("render.py: error: Camera 'Panorama' is pano"), result.stderr
    assert list(out.parent.iterdir()) == []  # frames 1 and 2 were rendered, none is left
    assert not (tmp_path / "r.json").exists()
    result = script("render.py", blend, "-o", out, "--frames", "1:2", "--quiet")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.parent.iterdir()) == ["f_0001.png", "f_0002.png"]
