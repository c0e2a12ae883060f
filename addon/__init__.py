"""Analytic Spheres: exact ray tracing of the spheres in a Blender scene (register only).

Importing the package (or its vendored ``core``) never imports bpy: the Blender modules are
imported inside ``register()``/``unregister()``, so processes without bpy (Dask workers
unpickling ``core.scene.Scene``) can import ``analytic_spheres.core``.
"""

import importlib

# Registration order; unregister runs it backwards.
MODULE_NAMES = ("preferences", "props", "operators", "panel", "engine")


def _modules():
    """The add-on's bpy modules, imported on first use (relative to this package)."""
    return [importlib.import_module(f".{name}", __package__) for name in MODULE_NAMES]


def _keep_kernels_in_user_folder():
    """Compiled kernels are cached in the extension's user folder (numba is not imported here:
    it loads on the first render)."""
    import bpy

    from .core.kernels import loader

    try:
        path = bpy.utils.extension_path_user(__package__, path="kernel_cache", create=True)
    except ValueError:  # loaded as a legacy add-on, not an extension: numba's default cache
        return
    loader.set_cache_dir(path)


def register():
    _keep_kernels_in_user_folder()
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
