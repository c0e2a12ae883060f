"""One material's surface as Cycles picks it: the active Material Output's Surface shader read
into a ShaderReading (core.materials kind, where each parameter comes from, warnings).

Supported shaders: Principled BSDF, Diffuse BSDF, Glossy BSDF, Emission. The rest are rendered as
their closest supported part, with a warning naming the material: Glass BSDF as a dielectric
reflection (Principled, black base), Mix / Add Shader as the shader of the larger weight (Add:
the first), any other shader as a Diffuse BSDF of its Color input. Inputs may come from an
*Attribute* node (Geometry, Instancer, Object), *Color Attribute*, *Object Info* Color / Alpha,
or an RGB / Value node; any other link uses the socket's own value, with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy

from ..core import materials as core_materials

# Blender 5.0 always uses nodes for materials and worlds (use_nodes is deprecated there).
NODES_ALWAYS = bpy.app.version >= (5, 0, 0)

#: The parameters a reading resolves, with their widths (base colour goes to the primitives).
PARAMETERS = {
    "base_color": 3,
    "metallic": 1,
    "roughness": 1,
    "ior": 1,
    "specular_ior_level": 1,
    "specular_tint": 3,
    "emission_color": 3,
    "emission_strength": 1,
}

_PRINCIPLED_SOCKETS = {
    "base_color": "Base Color",
    "metallic": "Metallic",
    "roughness": "Roughness",
    "ior": "IOR",
    "specular_ior_level": "Specular IOR Level",
    "specular_tint": "Specular Tint",
    "emission_color": "Emission Color",
    "emission_strength": "Emission Strength",
}

# Principled features not rendered: (socket, the value at which it is off, name).
_PRINCIPLED_UNSUPPORTED = (
    ("Transmission Weight", 0.0, "transmission"),
    ("Coat Weight", 0.0, "coat"),
    ("Sheen Weight", 0.0, "sheen"),
    ("Subsurface Weight", 0.0, "subsurface"),
    ("Diffuse Roughness", 0.0, "diffuse roughness"),
)

_ATTRIBUTE_TYPES = {"GEOMETRY", "INSTANCER", "OBJECT"}


@dataclass(frozen=True)
class InputSource:
    """Where one parameter's value comes from. kind: "CONSTANT" (``value``), "GEOMETRY" (an
    attribute of the element's geometry named ``name``; '' for a Color Attribute node's default
    colour attribute), "INSTANCER" (of its instancer: geometry-nodes instance attributes),
    "OBJECT" (a property of its object) or "OBJECT_COLOR" (Object Info); output: the node output
    read ("Color", "Vector", "Fac", "Alpha"); value: floats (3 for colours, 1 else), the socket's
    own value (used for CONSTANT); color: whether the parameter is a colour."""

    kind: str
    value: tuple
    name: str = ""
    output: str = "Color"
    color: bool = True


@dataclass
class ShaderReading:
    """A material's surface: kind (core.materials DIFFUSE / PRINCIPLED / GLOSSY / EMISSION),
    inputs (PARAMETERS key -> InputSource), distribution (index into core.materials
    DISTRIBUTIONS), name (the material's), warnings (one line each, naming the material)."""

    kind: int
    inputs: dict
    distribution: int = core_materials.DEFAULTS["distribution"]
    name: str = ""
    warnings: list = field(default_factory=list)


def constant(value, is_color: bool) -> InputSource:
    """A fixed value: 3 floats for a colour, else 1."""
    floats = tuple(float(v) for v in (value if is_color else (value,)))
    return InputSource("CONSTANT", floats, color=is_color)


def default_inputs(base_color=(0.8, 0.8, 0.8)) -> dict:
    """Every parameter at core.materials' defaults, this base colour, no emission."""
    d = core_materials.DEFAULTS
    return {
        "base_color": constant(base_color, True),
        "metallic": constant(d["metallic"], False),
        "roughness": constant(d["roughness"], False),
        "ior": constant(d["ior"], False),
        "specular_ior_level": constant(d["specular_ior_level"], False),
        "specular_tint": constant(d["specular_tint"], True),
        "emission_color": constant((0.0, 0.0, 0.0), True),
        "emission_strength": constant(0.0, False),
    }


def diffuse_reading(base_color=(0.8, 0.8, 0.8), name: str = "") -> ShaderReading:
    """A Diffuse BSDF of a constant colour (Cycles' surface without material: grey)."""
    return ShaderReading(core_materials.DIFFUSE, default_inputs(base_color), name=name)


def _socket_value(socket, is_color: bool) -> tuple:
    value = socket.default_value
    return tuple(float(v) for v in value[:3]) if is_color else (float(value),)


def _linked_from(socket):
    """(node, output socket) linked into ``socket``, through reroutes; None when unlinked (a
    muted link counts as none, as in Cycles)."""
    links = [link for link in socket.links if not link.is_muted] if socket.is_linked else []
    if not links:
        return None
    node, out = links[0].from_node, links[0].from_socket
    while node.bl_idname == "NodeReroute":
        links = [link for link in node.inputs[0].links if not link.is_muted]
        if not links:
            return None
        node, out = links[0].from_node, links[0].from_socket
    return node, out


def _output_name(name: str) -> str:
    return "Fac" if name == "Factor" else name  # Blender 5.0 calls the Attribute node's Fac Factor


def input_source(socket, reading: ShaderReading, is_color: bool) -> InputSource:
    """The InputSource of a shader input socket; unsupported links warn once per node."""
    own = _socket_value(socket, is_color)
    found = _linked_from(socket)
    if found is None:
        return InputSource("CONSTANT", own, color=is_color)
    node, out = found
    kind = node.bl_idname
    output = _output_name(out.name)
    if kind == "ShaderNodeAttribute" and node.attribute_type in _ATTRIBUTE_TYPES:
        return InputSource(node.attribute_type, own, node.attribute_name, output, is_color)
    if kind == "ShaderNodeVertexColor":
        return InputSource("GEOMETRY", own, node.layer_name, output, is_color)
    if kind == "ShaderNodeObjectInfo" and output in {"Color", "Alpha"}:
        return InputSource("OBJECT_COLOR", own, "", output, is_color)
    if kind in {"ShaderNodeRGB", "ShaderNodeValue"}:
        value = out.default_value
        if kind == "ShaderNodeRGB":
            rgb = tuple(float(v) for v in value[:3])
            value = rgb if is_color else (0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2],)
        else:
            value = (float(value),) * (3 if is_color else 1)
        return InputSource("CONSTANT", tuple(value), color=is_color)
    reading.warnings.append(
        f"material '{reading.name}': {socket.name} comes from '{node.name}' ({node.bl_label}), "
        "which is not rendered: its own value is used"
    )
    return InputSource("CONSTANT", own, color=is_color)


def _read(node, reading: ShaderReading, sockets: dict) -> None:
    """Fill reading.inputs from ``node``'s sockets: PARAMETERS key -> socket name."""
    for key, socket_name in sockets.items():
        socket = node.inputs.get(socket_name)
        if socket is not None:
            reading.inputs[key] = input_source(socket, reading, PARAMETERS[key] == 3)


def _distribution(node, reading: ShaderReading) -> int:
    name = getattr(node, "distribution", "MULTI_GGX")
    if name not in core_materials.DISTRIBUTIONS:
        reading.warnings.append(
            f"material '{reading.name}': {name} distribution rendered as GGX ({node.name})"
        )
        name = "GGX"
    return core_materials.DISTRIBUTIONS.index(name)


def _unsupported_value(node, socket_name: str, off: float) -> bool:
    socket = node.inputs.get(socket_name)
    if socket is None:
        return False
    return socket.is_linked or abs(float(socket.default_value) - off) > 0


def _principled(node, reading: ShaderReading) -> None:
    reading.kind = core_materials.PRINCIPLED
    _read(node, reading, _PRINCIPLED_SOCKETS)
    reading.distribution = _distribution(node, reading)
    features = [name for socket, off, name in _PRINCIPLED_UNSUPPORTED
                if _unsupported_value(node, socket, off)]  # fmt: skip
    alpha = node.inputs.get("Alpha")
    if alpha is not None and (alpha.is_linked or alpha.default_value < 1.0):
        features.append("alpha")
    if features:
        reading.warnings.append(
            f"material '{reading.name}': {', '.join(features)} not rendered (Principled BSDF)"
        )


def _shader_inputs(node) -> list:
    return [s for s in node.inputs if s.type == "SHADER"]


def _follow(node, reading: ShaderReading, depth: int = 0) -> None:
    """Read the shader ``node`` (and what it stands for) into ``reading``."""
    kind = node.bl_idname
    name = reading.name
    if kind == "ShaderNodeBsdfPrincipled":
        _principled(node, reading)
    elif kind == "ShaderNodeBsdfDiffuse":
        reading.kind = core_materials.DIFFUSE
        _read(node, reading, {"base_color": "Color"})
        if _unsupported_value(node, "Roughness", 0.0):
            reading.warnings.append(
                f"material '{name}': Oren-Nayar roughness not rendered (Diffuse BSDF)"
            )
    elif kind in {"ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic"}:
        reading.kind = core_materials.GLOSSY
        _read(node, reading, {"base_color": "Color", "roughness": "Roughness"})
        reading.distribution = _distribution(node, reading)
        if _unsupported_value(node, "Anisotropy", 0.0):
            reading.warnings.append(f"material '{name}': anisotropy not rendered (Glossy BSDF)")
    elif kind == "ShaderNodeEmission":
        reading.kind = core_materials.EMISSION
        _read(node, reading, {"emission_color": "Color", "emission_strength": "Strength"})
    elif kind == "ShaderNodeBsdfGlass":
        reading.kind = core_materials.PRINCIPLED
        _read(node, reading, {"specular_tint": "Color", "roughness": "Roughness", "ior": "IOR"})
        reading.inputs["base_color"] = constant((0.0, 0.0, 0.0), True)
        reading.distribution = _distribution(node, reading)
        reading.warnings.append(
            f"material '{name}': refraction not rendered (Glass BSDF as its reflection)"
        )
    elif kind in {"ShaderNodeMixShader", "ShaderNodeAddShader"} and depth < 16:
        shaders = _shader_inputs(node)
        pick = 0
        if kind == "ShaderNodeMixShader":
            fac = node.inputs[0]
            pick = 1 if (not fac.is_linked and fac.default_value > 0.5) else 0
        label = "Mix Shader" if kind == "ShaderNodeMixShader" else "Add Shader"
        reading.warnings.append(
            f"material '{name}': only one shader of '{node.name}' rendered ({label})"
        )
        found = _linked_from(shaders[pick]) if len(shaders) > pick else None
        if found is None:
            reading.kind = core_materials.EMISSION  # an unlinked shader input adds nothing
            reading.inputs["emission_strength"] = constant(0.0, False)
            return
        _follow(found[0], reading, depth + 1)
    else:
        reading.kind = core_materials.DIFFUSE
        color = node.inputs.get("Color")
        if color is not None and color.type == "RGBA":
            reading.inputs["base_color"] = input_source(color, reading, True)
        reading.warnings.append(
            f"material '{name}': {node.bl_label} not rendered: drawn as a Diffuse BSDF"
        )


def _surface_node(tree):
    """The node linked into the active Cycles Material Output's Surface, False when that
    output has nothing linked, None when the tree has no output."""
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    if not outputs:
        return None
    targets = [n for n in outputs if n.target in {"ALL", "CYCLES"}] or outputs
    active = [n for n in targets if n.is_active_output]
    output = (active or targets)[0]
    surface = output.inputs.get("Surface")
    found = _linked_from(surface) if surface is not None else None
    return False if found is None else found[0]


def read_material(material) -> ShaderReading:
    """The ShaderReading of a bpy Material (None: Cycles' grey default surface). A material
    without nodes is a Diffuse BSDF of its viewport colour; a Material Output with nothing linked
    renders black (an Emission of strength 0)."""
    if material is None:
        return diffuse_reading()
    name = material.name
    tree = material.node_tree if NODES_ALWAYS or material.use_nodes else None
    if tree is None:
        return diffuse_reading(tuple(material.diffuse_color[:3]), name)
    reading = ShaderReading(core_materials.DIFFUSE, default_inputs(), name=name)
    node = _surface_node(tree)
    if node is None:
        return diffuse_reading(tuple(material.diffuse_color[:3]), name)
    if node is False:
        reading.kind = core_materials.EMISSION
        reading.inputs["base_color"] = constant((0.0, 0.0, 0.0), True)
        return reading
    _follow(node, reading)
    return reading
