"""core World from a Blender world: its Background colour and strength, or the equirectangular
Environment Texture linked to the Background's Color (through a Mapping node from a Texture
Coordinate node's Generated or Object output, or with the texture's default vector: the ray
direction, as Cycles).

What this reads is what Cycles renders; anything else linked (another texture, a mix, a linked
Strength) renders its socket's default value and says so in the extraction's notes. Images are
read in bulk (``pixels.foreach_get``): float images hold linear scene-referred values already;
8-bit images are converted from their colour space (sRGB through Blender's own
``mathutils.Color.from_srgb_to_scene_linear``; Non-Color and linear spaces as they are). The
image's alpha is ignored.
"""

from __future__ import annotations

import numpy as np
from mathutils import Color, Euler

from ..core import scene as core_scene
from .shader_nodes import NODES_ALWAYS

RAW_SPACES = ("Non-Color", "Linear", "Raw")  # 8-bit colour spaces read as they are (prefixes)


def world_from_blender(world, film_transparent: bool, notes: list | None = None):
    """core World: the Background node's unlinked colour and strength or its environment
    texture, else the world colour; no world: black (as Cycles). notes: a list the warnings
    about what is not rendered are appended to (one line each)."""
    notes = [] if notes is None else notes
    if world is None:
        return core_scene.World(color=(0, 0, 0), strength=1.0, film_transparent=film_transparent)
    color, strength, texture, matrix = tuple(world.color[:3]), 1.0, None, None
    tree = world.node_tree if NODES_ALWAYS or world.use_nodes else None
    if tree is not None:
        outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
        active = [n for n in outputs if n.is_active_output] or outputs
        surface = active[0].inputs.get("Surface") if active else None
        if surface is not None and surface.is_linked:
            node = linked_node(surface)
            if node is not None and node.bl_idname == "ShaderNodeBackground":
                socket = node.inputs["Color"]
                color = tuple(socket.default_value[:3])
                source = linked_node(socket)
                if source is not None:
                    texture, matrix = environment(source, socket, notes)
                if node.inputs["Strength"].is_linked:
                    notes.append(
                        f"World: the Strength of {node.name!r} is linked: its default is used"
                    )
                strength = node.inputs["Strength"].default_value
        elif surface is not None:
            color = (0.0, 0.0, 0.0)  # a world output with nothing linked renders black
    return core_scene.World(
        color=color,
        strength=strength,
        film_transparent=film_transparent,
        texture=texture,
        texture_matrix=matrix,
    )


def linked_node(socket):
    """The node whose output feeds input ``socket`` (through reroutes), None if unlinked."""
    while socket.is_linked:
        node = socket.links[0].from_node
        if node.bl_idname != "NodeReroute":
            return node
        socket = node.inputs[0]
    return None


def linked_output(socket):
    """The output socket feeding input ``socket`` (through reroutes), None if unlinked."""
    while socket.is_linked:
        link = socket.links[0]
        if link.from_node.bl_idname != "NodeReroute":
            return link.from_socket
        socket = link.from_node.inputs[0]
    return None


def environment(node, socket, notes):
    """(texture (H, W, 3) rows from the top, world → texture matrix (3, 3)) of the node linked to
    the Background's Color ``socket``, or (None, None) with a note when it is not an
    equirectangular Environment Texture that can be read."""
    default = "its default colour is used"
    if node.bl_idname != "ShaderNodeTexEnvironment":
        notes.append(f"World: {node.name!r} ({node.bl_idname}) on the Background is not rendered: "
                     f"{default}")  # fmt: skip
        return None, None
    if linked_output(socket).name != "Color":
        notes.append(
            f"World: the Alpha of {node.name!r} on the Background is not rendered: {default}"
        )
        return None, None
    if node.projection != "EQUIRECTANGULAR":
        notes.append(f"World: {node.name!r} uses {node.projection} projection: {default}")
        return None, None
    if node.interpolation != "Linear":
        notes.append(f"World: {node.name!r} interpolates {node.interpolation}: rendered Linear")
    pixels = image_pixels(node.image)
    if pixels is None:
        name = "no image" if node.image is None else f"image {node.image.name!r}"
        notes.append(f"World: {node.name!r} has {name} that can be read: {default}")
        return None, None
    return pixels, vector_matrix(node.inputs["Vector"], notes)


#: The last pixels read per image (name → frozen array): an unchanged image gives the same array
#: again, so the renderer's environment map of it is not rebuilt (the viewport re-extracts the
#: scene on every change).
_LAST_PIXELS: dict = {}


def image_pixels(image) -> np.ndarray | None:
    """(H, W, 3) float32 linear RGB of a Blender image, rows from the top, read-only (the same
    array as last time while the pixels are the same); None if it has no pixels (missing file,
    not loadable)."""
    rgb = read_pixels(image)
    if rgb is None:
        return None
    key = image.name_full
    last = _LAST_PIXELS.get(key)
    if last is not None and last.shape == rgb.shape and np.array_equal(last, rgb):
        return last
    rgb.setflags(write=False)
    if len(_LAST_PIXELS) >= 4:
        _LAST_PIXELS.pop(next(iter(_LAST_PIXELS)))
    _LAST_PIXELS[key] = rgb
    return rgb


def read_pixels(image) -> np.ndarray | None:
    """(H, W, 3) float32 linear RGB of a Blender image, rows from the top, a new array; None if it
    has no pixels."""
    if image is None:
        return None
    try:
        w, h = image.size
        channels = image.channels
        if w * h == 0 or channels < 1:
            return None
        flat = np.empty(w * h * channels, np.float32)
        image.pixels.foreach_get(flat)
    except (RuntimeError, ReferenceError, ValueError):
        return None
    rgb = flat.reshape(h, w, channels)[::-1]
    rgb = np.repeat(rgb[..., :1], 3, axis=2) if channels < 3 else rgb[..., :3]
    if not image.is_float:
        rgb = byte_to_linear(rgb, image.colorspace_settings)
    return np.maximum(np.nan_to_num(rgb, nan=0.0, posinf=0.0), 0.0).astype(np.float32)


def byte_to_linear(rgb, colorspace) -> np.ndarray:
    """8-bit image values (..., 3) in [0, 1] → linear scene-referred RGB: sRGB through Blender's
    own conversion (one table of the 256 levels), raw and linear spaces unchanged."""
    name = colorspace.name
    if colorspace.is_data or name.startswith(RAW_SPACES):
        return rgb
    levels = np.arange(256) / 255.0
    table = np.array([tuple(Color((v, v, v)).from_srgb_to_scene_linear()) for v in levels])
    index = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.int64)
    return np.stack([table[index[..., c], c] for c in range(3)], axis=-1).astype(np.float32)


def vector_matrix(socket, notes) -> np.ndarray:
    """(3, 3) world → texture direction map of the Environment Texture's Vector input: identity
    unlinked or from a Texture Coordinate's Generated / Object; a Mapping node's rotation (XYZ
    Euler) and scale as Cycles applies them per vector type; anything else: identity, noted."""
    node = linked_node(socket)
    if node is None or is_direction(socket, notes):
        return np.eye(3)
    if node.bl_idname != "ShaderNodeMapping":
        notes.append(f"World: {node.name!r} on the Environment Texture's Vector is not rendered")
        return np.eye(3)
    if not is_direction(node.inputs["Vector"], notes):
        notes.append(
            f"World: the Vector of {node.name!r} is not a Texture Coordinate: ray direction used"
        )
    values = {}
    for name in ("Location", "Rotation", "Scale"):
        item = node.inputs.get(name)
        if item is None:  # VECTOR and NORMAL types have no Location
            values[name] = np.zeros(3)
            continue
        if item.is_linked:
            notes.append(f"World: the {name} of {node.name!r} is linked: its default is used")
        values[name] = np.array(item.default_value[:3], np.float64)
    kind = node.vector_type
    if kind in ("POINT", "TEXTURE") and np.any(values["Location"] != 0):
        notes.append(f"World: the Location of {node.name!r} does not move a direction: ignored")
    rotation = np.array(Euler(values["Rotation"], "XYZ").to_matrix())
    scale = values["Scale"]
    with np.errstate(divide="ignore"):
        inverse = np.where(scale != 0, 1.0 / np.where(scale != 0, scale, 1.0), 0.0)
    matrix = {
        "POINT": rotation @ np.diag(scale),
        "VECTOR": rotation @ np.diag(scale),
        "TEXTURE": np.diag(inverse) @ rotation.T,
        "NORMAL": rotation @ np.diag(inverse),
    }[kind]
    if not abs(np.linalg.det(matrix)) > 1e-12:
        notes.append(f"World: the Scale of {node.name!r} flattens the directions: unmapped")
        return np.eye(3)
    return matrix


def is_direction(socket, notes) -> bool:
    """Whether input ``socket`` receives the world ray direction: unlinked (an Environment
    Texture's default) or a Texture Coordinate's Generated / Object without an object."""
    output = linked_output(socket)
    if output is None:
        return socket.node.bl_idname == "ShaderNodeTexEnvironment"
    node = output.node
    if node.bl_idname != "ShaderNodeTexCoord":
        return False
    if output.name not in ("Generated", "Object"):
        notes.append(f"World: the {output.name} output of {node.name!r} is not rendered: "
                     "Generated used")  # fmt: skip
    elif output.name == "Object" and node.object is not None:
        notes.append(f"World: the object of {node.name!r} is ignored: Generated used")
    return True
