"""Analytic Spheres: exact ray tracing of the spheres in a Blender scene (register only)."""

from . import engine, operators, panel, props

MODULES = (props, operators, panel, engine)


def register():
    for module in MODULES:
        module.register()


def unregister():
    for module in reversed(MODULES):
        module.unregister()
