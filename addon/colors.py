"""The diffuse colour of a Blender object, read the way a user set it."""

from __future__ import annotations

import bpy

# Blender 5.0 always uses nodes for materials and worlds (use_nodes is deprecated there).
NODES_ALWAYS = bpy.app.version >= (5, 0, 0)

DEFAULT_COLOR = (0.8, 0.8, 0.8)  # what Cycles shows for a surface without a material
WHITE = (1.0, 1.0, 1.0)


def _surface_shader(tree):
    """The shader node linked to the active Material Output's Surface input, or None."""
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    if not outputs:
        return None
    active = [n for n in outputs if n.is_active_output and n.target in {"ALL", "CYCLES"}]
    output = (active or outputs)[0]
    surface = output.inputs.get("Surface")
    if surface is None or not surface.is_linked:
        return None
    return surface.links[0].from_node


def material_color(material) -> tuple[float, float, float] | None:
    """Principled BSDF Base Color / Diffuse BSDF Color (unlinked value), else the material's
    viewport colour; None without a material."""
    if material is None:
        return None
    tree = material.node_tree if NODES_ALWAYS or material.use_nodes else None
    if tree is not None:
        shader = _surface_shader(tree)
        if shader is not None:
            name = {"ShaderNodeBsdfPrincipled": "Base Color", "ShaderNodeBsdfDiffuse": "Color"}
            socket = shader.inputs.get(name.get(shader.bl_idname, ""))
            if socket is not None and not socket.is_linked:
                return tuple(float(v) for v in socket.default_value[:3])
    return tuple(float(v) for v in material.diffuse_color[:3])


def first_material(obj, data=None):
    """The material of the object's first slot (object- or data-linked), else of ``data``."""
    for slot in getattr(obj, "material_slots", ()) if obj is not None else ():
        if slot.material is not None:
            return slot.material
    materials = getattr(data, "materials", None)
    if materials:
        for material in materials:
            if material is not None:
                return material
    return None


def object_color(obj, data=None) -> tuple[float, float, float]:
    """Material colour, else the object's colour if the user changed it from white, else
    Cycles' default grey."""
    color = material_color(first_material(obj, data))
    if color is not None:
        return color
    if obj is not None:
        rgb = tuple(float(v) for v in obj.color[:3])
        if rgb != WHITE:
            return rgb
    return DEFAULT_COLOR
