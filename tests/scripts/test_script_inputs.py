"""render.py / compare.py from the command line: --help, and bad input -> one line, exit != 0,
no output written."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

bpy = pytest.importorskip("bpy")

SCRIPTS = ("render.py", "compare.py")


def out_args(name, folder):
    return ["-o", folder / "out.png"] if name == "render.py" else ["--output-dir", folder / "out"]


def assert_one_line_error(result, *needles, code=1):
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize("name", SCRIPTS)
def test_help(script, name):
    result = script(name, "--help")
    assert result.returncode == 0, result.stderr
    for option in ("--resolution", "--samples", "--workers", "--report", "blend"):
        assert option in result.stdout
    if name == "render.py":
        for option in ("--output", "--passes", "--backend", "--frame", "--frames"):
            assert option in result.stdout


@pytest.fixture(scope="module")
def no_camera_blend(tmp_path_factory):
    """A .blend holding a UV sphere and a light but no camera."""
    path = tmp_path_factory.mktemp("blends") / "no_camera.blend"
    bpy.ops.wm.read_homefile(use_empty=True)
    import bmesh

    mesh = bpy.data.meshes.new("Sphere")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Sphere", mesh))
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


@pytest.mark.parametrize("name", SCRIPTS)
def test_bad_inputs_give_one_line_and_no_output(script, tmp_path, no_camera_blend, name):
    fake = tmp_path / "fake.blend"
    fake.write_text("not a blend file")
    (tmp_path / "notes.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    out = out_args(name, tmp_path)
    cases = [
        ([tmp_path / "missing.blend", *out], ("no such .blend file",), 1),
        ([tmp_path / "notes.txt", *out], ("not a .blend file",), 1),
        ([fake, *out], ("not a Blender file",), 1),
        ([no_camera_blend, *out], ("no camera",), 1),
        (["--resolution", "0x10", *out], ("resolution",), 2),
        (["--resolution", "65536x65536", *out], ("GiB", "memory"), 1),
        (["--samples", "0", *out], ("samples",), 2),
    ]
    if name == "compare.py":  # shares render.py's checks: a few suffice
        cases = [cases[0], cases[3], cases[5]]
        cases.append((["--output-dir", tmp_path / "a" / "b"], ("does not exist",), 1))
    else:
        cases += [
            (["-o", tmp_path / "missing" / "out.png"], ("does not exist",), 1),
            (["-o", tmp_path / "notes.txt" / "out.png"], ("does not exist",), 1),
            (["-o", tmp_path / "out.gif"], (".png",), 1),
            (["-o", tmp_path / "out.png", "--passes", "depth"], (".exr",), 1),
            (["-o", tmp_path / "out.exr", "--passes", "albedo"], ("unknown pass",), 2),
        ]
    for args, needles, code in cases:
        result = script(name, *args)
        assert_one_line_error(result, *needles, code=code)
        assert sorted(p.name for p in tmp_path.iterdir()) == before, args
