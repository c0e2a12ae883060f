"""Where the scripts' project code comes from: the add-on package as Blender installs it.

Scripts run ``analytic_spheres`` with ``core`` vendored inside (``analytic_spheres.core``), so
extraction, rendering and comparison all use one copy of ``core``. :func:`load_project` takes, in
this order: (1) the Analytic Spheres extension when it is enabled in the running Blender (a
user's ``blender -b`` with the extension installed), or installed but not enabled, as PyPI
bpy starts every process: the scripts then enable it (``bpy.ops.preferences.addon_enable``);
(2) the zip given with ``--extension`` (unpacked into a temporary folder, the user's Blender
profile is not touched); (3) the checkout: ``addon/`` plus ``core/`` staged into a temporary
folder the same way ``blender_scripts/build_extension.py`` stages the zip. Only (2) and (3)
add a temporary folder to ``sys.path``, in the script's process; the add-on itself never edits
``sys.path``.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from blender_scripts.cli import ScriptError

REPO_ROOT = Path(__file__).resolve().parents[1]


PACKAGE = "analytic_spheres"


_staged: list = []  # temporary folders holding staged packages, kept for the process's lifetime


def enabled_extension_module() -> str | None:
    """The module name of an enabled Analytic Spheres add-on in this Blender, else None."""
    try:
        import bpy
    except ImportError:
        return None
    for name in bpy.context.preferences.addons.keys():
        if name == PACKAGE or name.endswith("." + PACKAGE):
            return name
    return None


def installed_extension_module() -> str | None:
    """The module name (``bl_ext.<repo>.analytic_spheres``) of an Analytic Spheres extension
    installed in this Blender's extension repositories, else None."""
    try:
        import addon_utils
    except ImportError:
        return None
    for module in addon_utils.modules():
        name = module.__name__
        if name.startswith("bl_ext.") and name.endswith("." + PACKAGE):
            return name
    return None


def enable_installed_extension() -> str | None:
    """Enable an installed but disabled Analytic Spheres extension (PyPI bpy starts every
    process with it disabled); its module name, or None where there is none or it fails."""
    import bpy

    name = installed_extension_module()
    if name is None:
        return None
    try:
        bpy.ops.preferences.addon_enable(module=name)
    except RuntimeError:
        return None
    return name if name in bpy.context.preferences.addons else None


#: The package's modules the scripts use, imported by :func:`load_project` (extract may be absent
#: in an old build: the scripts then say so when they need it).
SUBMODULES = (
    "core.scene",
    "core.frame",
    "core.passes",
    "core.render",
    "core.backends.analytic",
    "core.backends.mesh",
    "core.compare.uvsphere",
    "core.compare.report",
    "core.compare.comparison",
    "core.compare.heatmap",
)


def import_submodules(package) -> None:
    """Import the modules of SUBMODULES (and ``extract`` when present)."""
    import importlib

    for name in SUBMODULES:
        importlib.import_module(f"{package.__name__}.{name}")
    for name in ("extract",):
        try:
            importlib.import_module(f"{package.__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{package.__name__}.{name}":
                raise


def _import_staged(folder: Path, source: str):
    import importlib

    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    module = importlib.import_module(PACKAGE)
    if Path(module.__file__).resolve().parent != (folder / PACKAGE).resolve():
        raise ScriptError(f"another '{PACKAGE}' package is already imported: {module.__file__}")
    module.SCRIPT_SOURCE = source
    import_submodules(module)
    register_package(module)
    return module


def register_package(module) -> None:
    """Run the staged package's ``register()`` once (its scene settings and the per-object
    Always / Never override then read what the .blend saved) and ``unregister()`` at exit."""
    import atexit

    if getattr(module, "SCRIPT_REGISTERED", False) or not hasattr(module, "register"):
        return
    module.register()
    module.SCRIPT_REGISTERED = True
    atexit.register(unregister_package, module)  # Blender 4.2 crashes at exit with it registered


def unregister_package(module) -> None:
    """Undo :func:`register_package` (once; later calls do nothing)."""
    if not getattr(module, "SCRIPT_REGISTERED", False):
        return
    module.SCRIPT_REGISTERED = False
    with contextlib.suppress(Exception):  # Blender may already be shutting down
        module.unregister()


def load_project(extension_zip: Path | None = None):
    """The ``analytic_spheres`` package the scripts run (see the module docstring).

    Returns the imported package; ``package.SCRIPT_SOURCE`` says where it came from, without
    machine paths (reports quote it): "checkout", "extension zip NAME.zip" or "enabled
    extension MODULE".
    """
    import importlib
    import shutil
    import tempfile
    import zipfile

    name = None
    if extension_zip is None:
        name = enabled_extension_module()
        if name is None and PACKAGE not in sys.modules:  # none staged in this process yet
            name = enable_installed_extension()
    if name is not None:
        module = importlib.import_module(name)
        module.SCRIPT_SOURCE = f"enabled extension {name}"
        import_submodules(module)
        return module
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    kept = None if extension_zip is not None else kept_checkout_stage()
    if kept is not None:
        return _import_staged(kept, "checkout")
    temp = tempfile.TemporaryDirectory(prefix="analytic_spheres_")
    _staged.append(temp)
    folder = Path(temp.name)
    package = folder / PACKAGE
    if extension_zip is not None:
        extension_zip = Path(extension_zip)
        if not extension_zip.is_file():
            raise ScriptError(f"no such extension zip: {extension_zip}")
        try:
            with zipfile.ZipFile(extension_zip) as archive:
                archive.extractall(package)
        except zipfile.BadZipFile:
            raise ScriptError(f"{extension_zip} is not a zip file") from None
        inner = [p.parent for p in package.glob("*/blender_manifest.toml")]
        if not (package / "blender_manifest.toml").exists() and len(inner) == 1:
            inner[0].rename(folder / "unpacked")
            shutil.rmtree(package)
            (folder / "unpacked").rename(package)
        if not (package / "__init__.py").exists():
            raise ScriptError(f"{extension_zip} does not hold the {PACKAGE} add-on")
        return _import_staged(folder, f"extension zip {extension_zip.name}")
    stage_checkout(package)  # the checkout is not writable: a temporary stage
    return _import_staged(folder, "checkout")


def stage_checkout(package: Path) -> None:
    """Copy the checkout's ``addon/`` with ``core/`` inside into the folder ``package``."""
    import shutil

    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(REPO_ROOT / "addon", package, ignore=ignore)
    shutil.copytree(REPO_ROOT / "core", package / "core", ignore=ignore, dirs_exist_ok=True)


def kept_checkout_stage() -> Path | None:
    """A folder holding the checkout staged as a package, kept under ``build/staged/`` by the
    digest of its sources and reused while they are unchanged, so that what is compiled on first
    use (numba caches its kernels beside their source) is compiled once, not on every run.
    None where the checkout is not writable (a temporary stage is used then)."""
    import hashlib
    import os
    import shutil

    digest = hashlib.sha256()
    for root in ("addon", "core"):
        for path in sorted((REPO_ROOT / root).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                digest.update(str(path.relative_to(REPO_ROOT)).encode() + b"\0")
                digest.update(path.read_bytes())
    folder = REPO_ROOT / "build" / "staged" / digest.hexdigest()[:16]
    if (folder / PACKAGE / "__init__.py").exists():
        return folder
    partial = folder.with_name(f"{folder.name}.{os.getpid()}.partial")
    try:
        shutil.rmtree(partial, ignore_errors=True)
        stage_checkout(partial / PACKAGE)
        os.replace(partial, folder)  # whole or not at all, also against a concurrent run
    except OSError:
        shutil.rmtree(partial, ignore_errors=True)
        return folder if (folder / PACKAGE / "__init__.py").exists() else None
    return folder
