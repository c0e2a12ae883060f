"""The built zip installs, registers its classes and unregisters cleanly, twice in a row."""

import zipfile

import bpy


def test_zip_vendors_core_relatively(addon):
    names = zipfile.ZipFile(addon.zip_path).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "core/render.py" in names and "core/scene.py" in names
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


def test_blender_panels_show_for_the_engine(addon):
    addon.ensure()
    for name in ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output"):
        panel = getattr(bpy.types, name)
        assert "ANALYTIC_SPHERES" in panel.COMPAT_ENGINES, name
    assert bpy.types.VIEW3D_PT_analytic_spheres.bl_category == "Spheres"
