"""Real bpy with the BUILT extension zip installed, exactly as a user installs it.

The zip is built once per session (blender_scripts/build_extension.py), installed into a
temporary user repository with ``bpy.ops.extensions.package_install_files`` and enabled; the
add-on's modules (``bl_ext.<repo>.analytic_spheres...``) are then imported from the install.
Each test starts from factory settings with an empty scene (``fresh_scene``).
"""

import importlib
import shutil
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

REPO = Path(__file__).resolve().parents[2]
REPO_MODULE = "analytic_spheres_tests"
sys.path.insert(0, str(REPO / "blender_scripts"))
import build_extension  # noqa: E402

sys.path.pop(0)


class Installed:
    """The installed add-on: ``module(name)`` imports its submodule (e.g. "extract", "core")."""

    def __init__(self, package: str, zip_path: Path, repo_dir: Path):
        self.package = package
        self.zip_path = zip_path
        self.repo_dir = repo_dir

    def module(self, name: str):
        return importlib.import_module(f"{self.package}.{name}")

    def ensure(self) -> None:
        """Install and enable the zip unless it is enabled (other test folders reset the
        preferences with read_factory_settings, which disables it)."""
        if self.package in bpy.context.preferences.addons:
            return
        repos = bpy.context.preferences.extensions.repos
        if not any(repo.module == REPO_MODULE for repo in repos):
            repos.new(name=REPO_MODULE, module=REPO_MODULE, custom_directory=str(self.repo_dir))
        result = bpy.ops.extensions.package_install_files(
            filepath=str(self.zip_path), repo=REPO_MODULE, enable_on_install=True
        )
        assert result == {"FINISHED"}, result
        if self.package not in bpy.context.preferences.addons:
            bpy.ops.preferences.addon_enable(module=self.package)
        assert self.package in bpy.context.preferences.addons


@pytest.fixture(scope="session")
def addon(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    (zip_path,) = build_extension.build(out, False, [], out / "wheels")
    repo_dir = tmp_path_factory.mktemp("extensions")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    installed = Installed(f"bl_ext.{REPO_MODULE}.analytic_spheres", zip_path, repo_dir)
    installed.ensure()
    yield installed
    # Later tests may have reset the preferences: look everything up again.
    if installed.package in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_disable(module=installed.package)
    repos = bpy.context.preferences.extensions.repos
    for index, repo in enumerate(repos):
        if repo.module == REPO_MODULE:
            repos.remove(repos[index])
            break
    shutil.rmtree(repo_dir, ignore_errors=True)


@pytest.fixture
def fresh_scene(addon):
    """An empty factory-startup scene with the add-on enabled."""
    addon.ensure()
    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x = 32
    scene.render.resolution_y = 24
    scene.render.resolution_percentage = 100
    return scene
