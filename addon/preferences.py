"""The add-on's preferences: whether renders may use the compiled kernels."""

import bpy
from bpy.props import EnumProperty

from .core.kernels import loader

KERNEL_ITEMS = (
    (
        "AUTO",
        "Auto",
        "Compiled kernels where numba loads (else numpy); the ANALYTIC_SPHERES_KERNELS "
        "environment variable may still say off",
    ),
    ("OFF", "Off", "Always the numpy code"),
)


def _apply(preferences, _context=None) -> None:
    loader.switch_off(preferences.compiled_kernels == "OFF")


class AnalyticSpheresPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    compiled_kernels: EnumProperty(
        name="Compiled Kernels", items=KERNEL_ITEMS, default="AUTO", update=_apply
    )

    def draw(self, context):
        self.layout.prop(self, "compiled_kernels")
        self.layout.label(text=loader.status(load=False))  # never imports numba to draw


def register():
    bpy.utils.register_class(AnalyticSpheresPreferences)
    preferences = bpy.context.preferences.addons.get(__package__)
    if preferences is not None:  # a saved "Off" holds from the start
        _apply(preferences.preferences)


def unregister():
    loader.switch_off(False)
    bpy.utils.unregister_class(AnalyticSpheresPreferences)
