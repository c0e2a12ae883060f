"""The passes a render can carry: one table that the frame, the tiles, the render engine, the
scripts' ``--passes`` option and the EXR writer all read.

Each pass is one ``PassSpec``: its key (``RenderSettings.passes`` and ``Frame`` use it), the
name the scripts' ``--passes`` option takes, its channels, how Blender registers it
(``RenderEngine.register_pass``: channel ids and type), its name in each Blender version, the
view layer's switch that asks for it, and the value where nothing is hit. Adding a pass is one
entry here plus the code in ``core.render`` that computes it.

Blender's pass names are spelled here and nowhere else: Blender 4.x calls the object index
pass "IndexOB", 5.0 "Object Index" (its multilayer EXR channel ``Object Index.X``), and the
ambient occlusion pass "AO" in 4.x, "Ambient Occlusion" in 5.0 (``Ambient Occlusion.R``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PassSpec:
    """One pass. key: the Frame / settings name; option: the scripts' ``--passes`` name (None:
    not offered there); channels per pixel; channel_ids and kind: Blender's ``register_pass``
    chan_id and type; blender_names: ((first Blender version, name), ...) in version order
    (empty: no Blender pass); view_layer_switch: the ViewLayer property that enables it (None:
    always rendered); background: the value where nothing is hit; dtype of the Frame array;
    traced: the pass traces rays of its own (costly), so only renders that ask for it carry it
    (not in DEFAULT_KEYS)."""

    key: str
    option: str | None
    channels: int
    channel_ids: str
    kind: str
    blender_names: tuple[tuple[tuple[int, int, int], str], ...]
    view_layer_switch: str | None
    background: float
    dtype: type = np.float32
    traced: bool = False

    @property
    def in_blender(self) -> bool:
        """Whether Blender has this pass (a Render Result / EXR carries it)."""
        return bool(self.blender_names)

    def shape(self, height: int, width: int) -> tuple[int, ...]:
        """The Frame array's shape: (H, W) for one channel, (H, W, C) otherwise."""
        return (height, width) if self.channels == 1 else (height, width, self.channels)


_ANY = (0, 0, 0)

PASSES: tuple[PassSpec, ...] = (
    # linear scene-referred RGBA, alpha = coverage; background: the world (or 0 when transparent)
    PassSpec("combined", "combined", 4, "RGBA", "COLOR", ((_ANY, "Combined"),), None, 0.0),
    # distance along the camera's view axis; 1e10 where nothing is hit, as Cycles writes it
    PassSpec("depth", "depth", 1, "Z", "VALUE", ((_ANY, "Depth"),), "use_pass_z", 1e10),
    # world-space unit normal, averaged over samples
    PassSpec("normal", "normal", 3, "XYZ", "VECTOR", ((_ANY, "Normal"),), "use_pass_normal", 0.0),
    # the object's pass index
    PassSpec(
        "index_ob",
        "index",
        1,
        "X",
        "VALUE",
        ((_ANY, "IndexOB"), ((5, 0, 0), "Object Index")),
        "use_pass_object_index",
        0.0,
    ),
    # the unoccluded fraction of the cosine-weighted hemisphere within the World's AO distance,
    # averaged over the pixel's samples (so times its coverage; 0 where nothing is hit), grey RGB
    PassSpec(
        "ao",
        "ao",
        3,
        "RGB",
        "COLOR",
        ((_ANY, "AO"), ((5, 0, 0), "Ambient Occlusion")),
        "use_pass_ambient_occlusion",
        0.0,
        traced=True,
    ),
    # our instance / sphere id (no Blender pass)
    PassSpec("sphere_id", None, 1, "X", "VALUE", (), None, -1.0, np.int32),
)

KEYS: tuple[str, ...] = tuple(spec.key for spec in PASSES)
#: What a render carries unless told otherwise: every pass that traces no rays of its own.
DEFAULT_KEYS: tuple[str, ...] = tuple(spec.key for spec in PASSES if not spec.traced)
_BY_KEY = {spec.key: spec for spec in PASSES}
_BY_OPTION = {spec.option: spec for spec in PASSES if spec.option is not None}
OPTIONS: tuple[str, ...] = tuple(_BY_OPTION)


def by_key(key: str) -> PassSpec:
    """The pass with Frame / settings key ``key``; ValueError naming the known keys."""
    try:
        return _BY_KEY[key]
    except KeyError:
        raise ValueError(f"unknown pass {key!r}; known: {', '.join(KEYS)}") from None


def by_option(option: str) -> PassSpec:
    """The pass the scripts' ``--passes`` name ``option`` stands for."""
    try:
        return _BY_OPTION[option]
    except KeyError:
        raise ValueError(f"unknown pass {option!r}; choose from {', '.join(OPTIONS)}") from None


def blender_name(spec: PassSpec, version) -> str | None:
    """The pass's name in Blender ``version`` (a (major, minor, patch) tuple), None when
    Blender has no such pass."""
    name = None
    for first, candidate in spec.blender_names:
        if tuple(version) >= first:
            name = candidate
    return name


def by_blender_name(name: str) -> PassSpec | None:
    """The pass Blender calls ``name`` in any version, None for a pass we do not render."""
    for spec in PASSES:
        if any(candidate == name for _, candidate in spec.blender_names):
            return spec
    return None


def enabled(view_layer) -> list[PassSpec]:
    """The passes a Blender view layer asks for: Combined and each data pass whose switch is on
    (``view_layer``: anything with the ``use_pass_*`` attributes)."""
    return [
        spec
        for spec in PASSES
        if spec.in_blender
        and (spec.view_layer_switch is None or getattr(view_layer, spec.view_layer_switch))
    ]
