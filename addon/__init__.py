"""Analytic Spheres: exact ray tracing of the spheres in a Blender scene (register only).

Importing the package (or its vendored ``core``) never imports bpy: the Blender modules are
imported inside ``register()``/``unregister()``, so processes without bpy (Dask workers
unpickling ``core.scene.Scene``) can import ``analytic_spheres.core``.
"""

import importlib

# Registration order; unregister runs it backwards.
MODULE_NAMES = ("props", "operators", "panel", "engine")


def _modules():
    """The add-on's bpy modules, imported on first use (relative to this package)."""
    return [importlib.import_module(f".{name}", __package__) for name in MODULE_NAMES]


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
