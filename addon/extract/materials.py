"""Which material each element gets, as Cycles resolves it, and the scene's material table.

An element (sphere, ellipsoid, triangle) belongs to an object instance whose *binding* says
where its materials come from: the object (slots linked to the object, its colour and
properties), the datablocks holding its elements (their material lists, concatenated: a
geometry with a mesh and a point cloud) and its instancer. The element's slot (a face's or
point's ``material_index``, clamped like Blender's) picks one material of that list; the
material's shader (shader_nodes.read_material) gives each parameter, constant or per element
(attributes, Object Info). The base colour goes to the primitives; everything else becomes a row
of core.materials.Materials, identical parameter sets sharing one row (row 0: Cycles' grey
surface without material).

Without any material (an empty or empty-slot list) an element is what Cycles shows there: its
default grey diffuse surface (the object's viewport colour and a point cloud's colour attributes
do not count, as in Cycles).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core import materials as core_materials
from . import attribute_values, shader_nodes
from .shader_nodes import InputSource, ShaderReading

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Cycles' colour -> number conversion (Rec. 709)
_CONSTANT_KINDS = {"CONSTANT", "OBJECT", "OBJECT_COLOR"}  # one value per binding
_COLUMNS = 12  # kind, metallic, roughness, ior, specular level, tint (3), emission (3), distr.


@dataclass(frozen=True)
class Binding:
    """Where an instance's materials come from: obj (the original object), parts (the datablocks
    whose material lists are concatenated, in the order of the elements' slot offsets),
    instancer (the original instancer object, or None)."""

    obj: object
    parts: tuple
    instancer: object = None


def binding_key(obj, parts: tuple, instancer=None) -> tuple:
    """The pointers that tell one binding (obj, parts, instancer) from another."""
    return (
        obj.as_pointer() if obj is not None else 0,
        tuple(p.as_pointer() for p in parts),
        instancer.as_pointer() if instancer is not None else 0,
    )


def material_list(obj, data) -> list:
    """The materials of ``data`` as ``obj`` renders them, one per slot (None: empty slot): a
    slot linked to the object overrides the data's material."""
    materials = list(getattr(data, "materials", None) or [])
    slots = getattr(obj, "material_slots", None) or ()
    for i, slot in enumerate(slots):
        if i < len(materials) and slot.link == "OBJECT":
            materials[i] = slot.material
    return materials


def slot_count(data) -> int:
    """How many slots an element of ``data`` may pick from (at least 1: the empty one)."""
    return max(len(getattr(data, "materials", None) or ()), 1)


def clamped_slots(indices: np.ndarray, data) -> np.ndarray:
    """material_index values clamped to data's slots, as Blender does."""
    return np.clip(np.asarray(indices, np.int64), 0, slot_count(data) - 1)


def _convert(raw: np.ndarray, source: InputSource) -> np.ndarray:
    """(m, 3) or (m, 1) parameter values from (m, 4) RGBA rows of an attribute / colour."""
    if source.output == "Alpha":
        value = raw[:, 3:4]
    elif source.output == "Fac":
        value = raw[:, :3].mean(axis=1, keepdims=True)
    else:
        value = raw[:, :3]
    if source.color:
        return np.repeat(value, 3, axis=1) if value.shape[1] == 1 else value
    if value.shape[1] == 3:
        weights = LUMINANCE if source.output == "Color" else np.full(3, 1.0 / 3.0)
        return (value @ weights)[:, None]
    return value


def _row(reading: ShaderReading, values: dict) -> np.ndarray:
    """(m, _COLUMNS) parameter rows of a reading, values: PARAMETERS key -> (m, w) arrays."""
    m = len(values["metallic"])
    rows = np.empty((m, _COLUMNS))
    rows[:, 0] = reading.kind
    rows[:, 1] = values["metallic"][:, 0]
    rows[:, 2] = values["roughness"][:, 0]
    rows[:, 3] = values["ior"][:, 0]
    rows[:, 4] = values["specular_ior_level"][:, 0]
    rows[:, 5:8] = values["specular_tint"]
    rows[:, 8:11] = values["emission_color"] * values["emission_strength"]
    rows[:, 11] = reading.distribution
    return rows


def groups(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the distinct keys ascending, the group (n,) of each key) of n integer keys, as
    ``np.unique(keys, return_inverse=True)``: without sorting where the keys are non-negative and
    their range is small (one table over the range), else with np.unique."""
    low, top = int(keys.min()), int(keys.max()) + 1
    if low == top - 1:  # one key (one object of one material): no table either
        return keys[:1].copy(), np.zeros(len(keys), np.int64)
    if low >= 0 and top <= 4 * len(keys) + 1024:
        present = np.zeros(top, bool)
        present[keys] = True
        return np.flatnonzero(present), (np.cumsum(present) - 1)[keys]
    unique, group = np.unique(keys, return_inverse=True)
    return unique, group.reshape(-1)


def _members(group: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(order, bounds): the elements of group g are order[bounds[g] : bounds[g + 1]]."""
    if count == 1:
        return np.arange(len(group)), np.array([0, len(group)])
    order = np.argsort(group, kind="stable")
    return order, np.concatenate([[0], np.cumsum(np.bincount(group, minlength=count))])


def _default_row() -> tuple:
    values = {k: np.array([s.value]) for k, s in shader_nodes.default_inputs().items()}
    return tuple(_row(shader_nodes.diffuse_reading(), values)[0].tolist())


class MaterialResolver:
    """Bindings, shader readings (cached per material), and the material rows found so far.
    warnings: one line per material rendered in part (in order of first use)."""

    def __init__(self):
        self.bindings: list[Binding] = []
        self._binding_ids: dict[tuple, int] = {}
        self._readings: dict[int, ShaderReading] = {}
        self._slot_readings: dict[int, list[ShaderReading]] = {}
        self._rows: dict[tuple, int] = {_default_row(): 0}
        self._constants: dict[tuple, tuple] = {}  # reading of constants -> (colour, row id)
        self._styles: dict[int, tuple] = {}  # id(reading) -> (reading, its constant style)
        self._geometric: dict[int, tuple] = {}  # id(reading) -> (reading, reads geometry)
        # The surface of an element without material: Cycles' grey diffuse (see module doc),
        # one reading for every binding.
        self._no_material = shader_nodes.diffuse_reading()
        self._names: list[str] = [""]
        self.warnings: list[str] = []
        self._warned: set[str] = set()

    def binding(self, obj, parts, instancer=None, key=None) -> int:
        """The id of the binding (obj, parts, instancer), made once per distinct triple; key:
        its ``binding_key`` where the caller has it."""
        parts = tuple(parts)
        if key is None:
            key = binding_key(obj, parts, instancer)
        found = self._binding_ids.get(key)
        if found is None:
            found = self._binding_ids[key] = len(self.bindings)
            self.bindings.append(Binding(obj, parts, instancer))
        return found

    def warn(self, line: str) -> None:
        if line not in self._warned:
            self._warned.add(line)
            self.warnings.append(line)

    def reading(self, material) -> ShaderReading:
        """The ShaderReading of a material, read once."""
        key = material.as_pointer()
        found = self._readings.get(key)
        if found is None:
            found = self._readings[key] = shader_nodes.read_material(material)
        return found

    def slot_readings(self, binding_id: int) -> list[ShaderReading]:
        """One ShaderReading per slot of a binding (its parts' slots concatenated)."""
        found = self._slot_readings.get(binding_id)
        if found is None:
            binding = self.bindings[binding_id]
            found = []
            for part in binding.parts:
                materials = material_list(binding.obj, part) or [None]
                found.extend(
                    self.reading(m) if m is not None else self._no_material for m in materials
                )
            self._slot_readings[binding_id] = found = found or [self._no_material]
        return found

    def reads_instancer(self, binding_id: int) -> bool:
        """Whether a binding's materials read an Instancer attribute (then its instances' rows
        in their instancer's geometry are worth reading one by one)."""
        return any(
            source.kind == "INSTANCER"
            for reading in self.slot_readings(binding_id)
            for source in reading.inputs.values()
        )

    def reads_geometry(self, binding_ids, slots) -> bool:
        """Whether the material of any of these bindings at any of these slots reads an
        attribute of the element's own geometry (the one input that varies per element of an
        instance: a triangle's colour attribute); binding_ids, slots: iterables of ints."""
        slots = list(slots)
        for b in binding_ids:
            readings = self.slot_readings(b)
            for s in slots:
                reading = readings[min(max(s, 0), len(readings) - 1)]
                found = self._geometric.get(id(reading))
                if found is None:
                    reads = any(src.kind == "GEOMETRY" for src in reading.inputs.values())
                    found = self._geometric[id(reading)] = (reading, reads)  # reading kept
                if found[1]:
                    return True
        return False

    def _values(self, source: InputSource, members, binding: Binding, reading, lookups):
        """(m, w) values of one input for the elements ``members`` of one binding."""
        kind = source.kind
        m = len(members)
        if kind == "CONSTANT":
            return np.broadcast_to(np.asarray(source.value, np.float64), (m, len(source.value)))
        if kind == "OBJECT_COLOR":
            raw = np.asarray(binding.obj.color[:4], np.float64)[None]
        elif kind == "OBJECT":
            raw = attribute_values.object_property(binding.obj, source.name)[None]
        elif kind == "GEOMETRY":
            raw = lookups.geometry(source.name)[members]
        else:  # INSTANCER: the instances' attribute, else the instancer's property
            raw = lookups.instancer(source.name)[members].copy()
            missing = np.isnan(raw[:, 0])
            if missing.any():
                own = attribute_values.property_rgba(binding.instancer, source.name)
                if own is None:
                    self.warn(
                        f"material '{reading.name}': instancer attribute '{source.name}' not "
                        "readable here (geometry-nodes instances need Blender 4.5+): zero"
                    )
                    own = np.zeros(4)
                raw[missing] = own
        width = 3 if source.color else 1
        return np.broadcast_to(_convert(np.asarray(raw, np.float64), source), (m, width))

    def _register(self, rows: np.ndarray, name: str) -> np.ndarray:
        """Row ids (m,) of parameter rows (m, _COLUMNS), new rows appended."""
        unique, inverse = np.unique(rows, axis=0, return_inverse=True)
        ids = np.empty(len(unique), np.int64)
        for i, row in enumerate(unique.tolist()):
            key = tuple(row)
            found = self._rows.get(key)
            if found is None:
                found = self._rows[key] = len(self._names)
                self._names.append(name)
            ids[i] = found
        return ids[inverse.reshape(-1)]

    def _constant_style(self, reading) -> tuple | None:
        """(colour (3,), row id) of a reading whose every input is a constant (computed once per
        distinct reading: a thousand objects of one material or none resolve once); None where
        an input varies per element or object. Looked up by the reading itself first, then by
        its content."""
        found = self._styles.get(id(reading))
        if found is not None:
            return found[1]
        style = None
        inputs = reading.inputs
        if all(source.kind == "CONSTANT" for source in inputs.values()):
            key = (reading.kind, reading.distribution, reading.name, tuple(inputs.items()))
            style = self._constants.get(key)
            if style is None:
                one = np.zeros(1, np.int64)
                values = {
                    name: self._values(source, one, None, reading, None)
                    for name, source in inputs.items()
                }
                color = np.maximum(np.nan_to_num(values["base_color"]), 0.0)[0]
                row = self._register(_row(reading, values), reading.name)[0]
                style = self._constants[key] = (color, row)
        self._styles[id(reading)] = (reading, style)  # the reading kept: its id stays its own
        return style

    def resolve(self, bindings, slots, lookups) -> tuple[np.ndarray, np.ndarray]:
        """(colors (n, 3), material rows (n,)) of n elements: bindings (n,) int, slots (n,)
        int; lookups: ElementLookups of the same n elements. One pass per (binding, slot);
        a pair whose material is all constants gets its colour and row once, and its elements
        are filled in one gather with the other such pairs'."""
        bindings = np.asarray(bindings, np.int64)
        slots = np.asarray(slots, np.int64)
        n = len(bindings)
        if n == 0:
            return np.zeros((n, 3)), np.zeros(n, np.int64)
        width = int(slots.max()) + 1
        keys, group = groups(bindings * width + slots)
        count = len(keys)
        group_colors = np.zeros((count, 3))
        group_rows = np.zeros(count, np.int64)
        constant = np.ones(count, bool)  # the pairs of one colour and row
        colors = rows = order = bounds = None  # made when a pair varies per element
        for g, key in enumerate(keys.tolist()):
            b, s = divmod(key, width)
            readings = self.slot_readings(b)
            reading = readings[min(max(s, 0), len(readings) - 1)]
            for line in reading.warnings:
                self.warn(line)
            style = self._constant_style(reading)
            if style is not None:  # the same colour and row for every element
                group_colors[g], group_rows[g] = style
                continue
            constant[g] = False
            if order is None:
                order, bounds = _members(group, count)
                colors, rows = np.zeros((n, 3)), np.zeros(n, np.int64)
            members = order[bounds[g] : bounds[g + 1]]
            binding = self.bindings[b]
            values = {
                key: self._values(source, members, binding, reading, lookups)
                for key, source in reading.inputs.items()
            }
            colors[members] = np.maximum(np.nan_to_num(values["base_color"]), 0.0)
            varying = any(
                source.kind not in _CONSTANT_KINDS
                for key, source in reading.inputs.items()
                if key != "base_color"
            )
            if varying:
                rows[members] = self._register(_row(reading, values), reading.name)
            else:
                first = {key: v[:1] for key, v in values.items()}
                rows[members] = self._register(_row(reading, first), reading.name)[0]
        if colors is None and count == 1:
            return np.tile(group_colors[0], (n, 1)), np.full(n, group_rows[0], np.int64)
        if colors is None:
            return group_colors[group], group_rows[group]
        chosen = constant[group]
        colors[chosen] = group_colors[group[chosen]]
        rows[chosen] = group_rows[group[chosen]]
        return colors, rows

    def materials(self) -> core_materials.Materials:
        """The table of every row registered so far (row 0: the default diffuse)."""
        table = np.array(list(self._rows), np.float64)  # keys in row order
        return core_materials.Materials(
            kind=table[:, 0].astype(np.int64),
            metallic=table[:, 1],
            roughness=table[:, 2],
            ior=table[:, 3],
            specular_ior_level=table[:, 4],
            specular_tint=table[:, 5:8],
            emission=table[:, 8:11],
            distribution=table[:, 11].astype(np.int64),
            names=self._names,
        )


@dataclass
class ElementLookups:
    """Per-element values of n elements, on demand: geometry(name) (n, 4) of the element's
    own geometry attribute, instancer(name) (n, 4) of its instance (NaN rows: not readable from
    the instance; the instancer's property then applies). Results are cached per name."""

    geometry_of: Callable
    instancer_of: Callable

    def __post_init__(self):
        self._cache: dict[tuple, np.ndarray] = {}

    def geometry(self, name: str) -> np.ndarray:
        key = ("GEOMETRY", name)
        if key not in self._cache:
            self._cache[key] = self.geometry_of(name)
        return self._cache[key]

    def instancer(self, name: str) -> np.ndarray:
        key = ("INSTANCER", name)
        if key not in self._cache:
            self._cache[key] = self.instancer_of(name)
        return self._cache[key]
