"""blender_scripts/cli.py: argument handling both ways, input checks, atomic writes."""

from __future__ import annotations

import argparse
import json
import os

import pytest

import core.passes
from blender_scripts import cli, outputs, scene_io

pytestmark = pytest.mark.bpy


def test_blender_binary_args_are_those_after_double_dash():
    argv = ["blender", "-b", "scene.blend", "-P", "render.py", "--", "--samples", "4", "x.png"]
    assert cli.script_argv(argv, blender=True) == ["--samples", "4", "x.png"]
    assert cli.script_argv(["blender", "-b", "-P", "render.py"], blender=True) == []


def test_python_args_are_argv_tail_with_optional_double_dash():
    assert cli.script_argv(["render.py", "a.blend", "--samples", "2"], blender=False) == [
        "a.blend",
        "--samples",
        "2",
    ]
    assert cli.script_argv(["render.py", "--", "--samples", "2"], blender=False) == [
        "--samples",
        "2",
    ]


def test_pypi_bpy_is_not_the_blender_binary():
    pytest.importorskip("bpy")
    assert cli.in_blender_binary() is False


def test_both_ways_parse_to_the_same_options():
    parser = cli.make_parser("render.py", "test")
    options = ["s.blend", "--resolution", "64x32", "--samples", "3", "--workers", "2"]
    a = parser.parse_args(
        cli.script_argv(["blender", "-b", "-P", "r.py", "--", *options], blender=True)
    )
    b = parser.parse_args(cli.script_argv(["r.py", *options], blender=False))
    assert vars(a) == vars(b)
    assert a.resolution == (64, 32) and a.samples == 3 and a.workers == 2


@pytest.mark.parametrize("text", ["0x10", "10x0", "-4x4", "65537x1", "abc", "10"])
def test_bad_resolutions_are_rejected(text):
    with pytest.raises(argparse.ArgumentTypeError):
        cli.resolution(text)


def test_resolution_frame_range_and_passes_parse():
    assert cli.resolution(" 640X360 ") == (640, 360)
    assert cli.frame_range("1:3") == (1, 3)
    with pytest.raises(argparse.ArgumentTypeError):
        cli.frame_range("3:1")
    assert cli.pass_list("normal,z,IndexOB") == ["combined", "normal", "depth", "index"]
    parser = cli.make_parser("render.py", "test")
    specs = cli.pass_specs(parser, cli.pass_list("normal,z,IndexOB"), core.passes)
    assert [spec.key for spec in specs] == ["combined", "normal", "depth", "index_ob"]
    with pytest.raises(SystemExit) as exit_info:
        cli.pass_specs(parser, cli.pass_list("albedo"), core.passes)
    assert exit_info.value.code == 2


def test_blend_path_checks(tmp_path):
    with pytest.raises(cli.ScriptError, match="no such"):
        scene_io.check_blend_path(tmp_path / "missing.blend")
    with pytest.raises(cli.ScriptError, match="not a .blend"):
        scene_io.check_blend_path(tmp_path / "scene.txt")
    fake = tmp_path / "fake.blend"
    fake.write_text("hello")
    with pytest.raises(cli.ScriptError, match="not a Blender file"):
        scene_io.check_blend_path(fake)
    real = tmp_path / "real.blend"
    real.write_bytes(b"BLENDER-v405RENDH" + bytes(100))
    assert scene_io.check_blend_path(real) == real


def test_output_path_checks(tmp_path):
    with pytest.raises(cli.ScriptError, match="does not exist"):
        outputs.check_output_path(tmp_path / "nope" / "a.png")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(cli.ScriptError):
        outputs.check_output_path(blocker / "a.png")
    with pytest.raises(cli.ScriptError, match="must end in"):
        outputs.check_output_path(tmp_path / "a.gif", outputs.IMAGE_FORMATS)
    with pytest.raises(cli.ScriptError, match="folder"):
        outputs.check_output_path(tmp_path, None)
    assert (
        outputs.check_output_path(tmp_path / "a.png", outputs.IMAGE_FORMATS) == tmp_path / "a.png"
    )
    assert os.listdir(tmp_path) == ["file"]  # the write probe left nothing behind


def test_memory_check_refuses_what_cannot_fit_and_accepts_small():
    combined = [core.passes.by_key("combined")]
    assert cli.check_memory(64, 64, combined) == 64 * 64 * (4 * 4 * 2 + 16)
    with pytest.raises(cli.ScriptError, match="GiB"):
        cli.check_memory(cli.MAX_RESOLUTION, cli.MAX_RESOLUTION, list(core.passes.PASSES), 2)


def test_atomic_output_replaces_only_on_success(tmp_path):
    target = tmp_path / "report.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with outputs.atomic_output(target) as temp:
            temp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["report.json"]
    outputs.write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}
    assert sorted(os.listdir(tmp_path)) == ["report.json"]


def test_run_main_prints_one_line_and_exits_nonzero(capsys):
    def fails():
        raise cli.ScriptError("scene has no camera")

    with pytest.raises(SystemExit) as exit_info:
        cli.run_main(fails, "render.py")
    assert exit_info.value.code == 1
    err = capsys.readouterr().err
    assert err == "render.py: error: scene has no camera\n"


def test_progress_prints_every_tenth(capsys):
    progress = cli.Progress("render")
    for i in range(1, 101):
        progress(i / 100)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 10
    assert lines[0].startswith("render:  10%") and lines[-1].startswith("render: 100%")
