"""core World from a Blender world: its Background colour and strength."""

from __future__ import annotations

from ..core import scene as core_scene
from .shader_nodes import NODES_ALWAYS


def world_from_blender(world, film_transparent: bool):
    """core World: the Background node's unlinked colour and strength, else the world colour;
    no world: black (as Cycles)."""
    if world is None:
        return core_scene.World(color=(0, 0, 0), strength=1.0, film_transparent=film_transparent)
    color, strength = tuple(world.color[:3]), 1.0
    tree = world.node_tree if NODES_ALWAYS or world.use_nodes else None
    if tree is not None:
        outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
        active = [n for n in outputs if n.is_active_output] or outputs
        surface = active[0].inputs.get("Surface") if active else None
        if surface is not None and surface.is_linked:
            node = surface.links[0].from_node
            if node.bl_idname == "ShaderNodeBackground":
                if not node.inputs["Color"].is_linked:
                    color = tuple(node.inputs["Color"].default_value[:3])
                if not node.inputs["Strength"].is_linked:
                    strength = node.inputs["Strength"].default_value
        elif surface is not None:
            color = (0.0, 0.0, 0.0)  # a world output with nothing linked renders black
    return core_scene.World(color=color, strength=strength, film_transparent=film_transparent)
