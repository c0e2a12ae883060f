"""The built zip installs, registers its classes and unregisters cleanly, twice in a row."""

import os
import subprocess
import sys
import zipfile

import bpy
import pytest

pytestmark = pytest.mark.bpy


def test_zip_vendors_core_relatively(addon):
    names = zipfile.ZipFile(addon.zip_path).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert (
        "core/render/schedule.py" in names
        and "core/trace/intersect.py" in names
        and "core/scene.py" in names
    )
    assert not any(n.startswith("analytic_spheres/") for n in names)
    core = addon.module("core")
    assert core.__name__ == f"{addon.package}.core"


def test_register_unregister_twice(addon):
    addon.ensure()
    package = addon.package
    for _ in range(2):
        bpy.ops.preferences.addon_disable(module=package)
        assert not hasattr(bpy.types.Scene, "analytic_spheres")
        assert not hasattr(bpy.types, "ANALYTIC_SPHERES_OT_render")
        assert not _engine_listed()
        bpy.ops.preferences.addon_enable(module=package)
        assert hasattr(bpy.types.Scene, "analytic_spheres")
        assert hasattr(bpy.types.Object, "analytic_spheres_mode")
        assert hasattr(bpy.types, "ANALYTIC_SPHERES_OT_render")
        assert _engine_listed()


def _engine_listed() -> bool:
    """Whether the engine can be selected (the enum refuses unregistered engines)."""
    render = bpy.context.scene.render
    before = render.engine
    try:
        render.engine = "ANALYTIC_SPHERES"
    except TypeError:
        return False
    render.engine = before
    return True


def test_enabling_keeps_the_kernel_cache_in_the_user_folder_without_importing_numba(
    addon, monkeypatch
):
    """Registering points numba's cache at the extension's user folder (unless the user set
    NUMBA_CACHE_DIR) and imports no numba: that waits for the first render."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    bpy.ops.preferences.addon_disable(module=addon.package)
    addon.ensure()
    folder = bpy.utils.extension_path_user(addon.package, path="kernel_cache")
    assert os.environ["NUMBA_CACHE_DIR"] == folder and os.path.isdir(folder)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere/by/the/user")
    bpy.ops.preferences.addon_disable(module=addon.package)
    addon.ensure()
    assert os.environ["NUMBA_CACHE_DIR"] == "/elsewhere/by/the/user"


def test_blender_panels_show_for_the_engine(addon):
    addon.ensure()
    for name in ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output"):
        panel = getattr(bpy.types, name)
        assert "ANALYTIC_SPHERES" in panel.COMPAT_ENGINES, name
    assert bpy.types.VIEW3D_PT_analytic_spheres.bl_category == "Spheres"


NO_BPY_IMPORT = """
import pickle, sys
import numpy as np
import pytest
import analytic_spheres
from analytic_spheres.core.scene import Scene
from analytic_spheres.core.render import render
assert "bpy" not in sys.modules, sorted(m for m in sys.modules if m.startswith("bpy"))
assert "numba" not in sys.modules  # compiled kernels load on the first render only
assert callable(analytic_spheres.register) and callable(render)
print("ok")
"""


def test_package_and_core_import_without_bpy(addon, tmp_path):
    """Dask workers unpickle core scenes in plain Python: importing the installed package and
    its vendored core must not need bpy (a ``bpy`` that raises is first on sys.path)."""
    unpacked = tmp_path / "site"
    zipfile.ZipFile(addon.zip_path).extractall(unpacked / "analytic_spheres")
    (unpacked / "bpy.py").write_text("raise ImportError('bpy must not be imported')\n")
    env = {**os.environ, "PYTHONPATH": str(unpacked)}
    result = subprocess.run(
        [sys.executable, "-c", NO_BPY_IMPORT], capture_output=True, text=True, env=env, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "ok"


def test_panel_tries_the_embreex_import_once(addon, monkeypatch):
    """The panel asks on every redraw whether embreex is there: the import is tried once (here
    made to fail) and cached; registering again tries again."""
    addon.ensure()
    props, mesh = addon.module("props"), addon.module("core.backends.mesh")
    assert addon.module("panel").embreex_available is props.embreex_available
    tries = []

    def missing():
        tries.append(True)
        raise mesh.EmbreexMissingError(mesh.INSTALL_HINT)

    monkeypatch.setattr(mesh, "_load_embreex", missing)
    props.embreex_available.cache_clear()
    try:
        assert [props.embreex_available() for _ in range(5)] == [False] * 5
        assert len(tries) == 1
        bpy.ops.preferences.addon_disable(module=addon.package)
        bpy.ops.preferences.addon_enable(module=addon.package)
        addon.module("props").embreex_available()
        assert len(tries) == 2
    finally:
        monkeypatch.undo()
        addon.module("props").embreex_available.cache_clear()


def test_the_compiled_kernels_preference_switches_the_numpy_path_on_and_off(addon):
    """Preferences ▸ Compiled Kernels: Off takes the numpy code whatever the environment says,
    Auto lets it decide again; the status line is drawn without importing numba."""
    addon.ensure()
    loader = addon.module("core.kernels.loader")
    preferences = bpy.context.preferences.addons[addon.package].preferences
    assert preferences.compiled_kernels == "AUTO"
    try:
        preferences.compiled_kernels = "OFF"
        assert loader.mode() == "off" and loader.kernels() is None
        assert loader.status(load=False) == "numpy (compiled kernels switched off)"
    finally:
        preferences.compiled_kernels = "AUTO"
    assert loader.mode() == os.environ.get("ANALYTIC_SPHERES_KERNELS", "auto").strip().lower()
