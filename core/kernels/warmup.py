"""The compiled kernels' first use, ahead of the first render: compiled, or loaded from numba's
cache, by a tiny render through ``core.render`` that takes every compiled path.

``warm_up(on_compile=None) -> WarmUp | None``: once per process (a lock: other threads wait
for the first), where ``loader.kernels()`` is not None. Where numba's cache lacks a kernel (its
index is missing or stale), ``on_compile()`` is called first, so a caller can say why the first
render waits ("compiling kernels, first use": seconds), and the scenes render, compiling every
kernel; the scene renders through the same code as any frame, so a kernel that a render path
calls is warmed without being listed here (the few that only large frames reach are called once
directly, ``call_unrendered``). Where the cache holds every kernel, nothing more
happens: a frame then loads the kernels it calls from the cache (hundredths of a second each,
after numba's one-time set-up).
"""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np

from . import loader

_lock = threading.Lock()
_warmed = []  # non-empty once this process warmed the kernels


@dataclasses.dataclass(frozen=True)
class WarmUp:
    """What ``warm_up`` did: ``compiled`` whether numba compiled any kernel (cache misses)
    rather than loading all from its cache, ``seconds`` the time it took (with numba's
    import)."""

    compiled: bool
    seconds: float


def dispatchers(kern) -> list:
    """The numba functions of the kernel modules of ``kern`` (a loader.Kernels)."""
    found = []
    for entry in dataclasses.fields(kern):
        module = getattr(kern, entry.name)
        for value in vars(module).values():
            if getattr(value, "__module__", None) == module.__name__ and hasattr(value, "stats"):
                found.append(value)
    return found


def cache_misses(kern) -> int:
    """Compilations numba's cache could not spare so far (its cache misses)."""
    return sum(sum(d.stats.cache_misses.values()) for d in dispatchers(kern))


def cached(dispatcher) -> bool:
    """Whether numba's cache holds a current version of ``dispatcher`` (False if unsure)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - no cache, or another numba: assume it compiles
        return False


def will_compile() -> bool:
    """Whether ``warm_up`` would compile: the kernels are in use, not warmed in this process,
    and numba's cache lacks one of them."""
    kern = loader.kernels()
    if kern is None or _warmed:
        return False
    return not all(cached(d) for d in dispatchers(kern))


def warm_up(on_compile=None) -> WarmUp | None:
    """Compile or load the kernels (see the module docstring); None where the kernels are not
    in use or this process warmed them already."""
    start = time.perf_counter()
    kern = loader.kernels()
    if kern is None:
        return None
    with _lock:
        if _warmed:
            return None
        _warmed.append(True)
        if all(cached(d) for d in dispatchers(kern)):
            # nothing to compile: each kernel loads from the cache on its first call, and a
            # frame loads only the kernels it calls (rendering the scenes here would load all)
            return WarmUp(False, time.perf_counter() - start)
        if on_compile is not None:
            on_compile()
        before = cache_misses(kern)
        for scene, passes in zip(warm_scenes(), WARM_PASSES, strict=True):
            render_quietly(scene, passes)
        call_unrendered(kern)
        return WarmUp(cache_misses(kern) > before, time.perf_counter() - start)


def call_unrendered(kern) -> None:
    """Compile the kernels a tiny frame never reaches, with the argument types renders give
    them: the Z-order of many rays and its sort (core.kernels.grid_traverse.ray_order, from
    thousands of rays on), a lens's camera rays (the warm scenes have no depth of field)."""
    keys = np.empty(1, np.int64)
    kern.grid.morton_keys(0, 1, np.zeros((1, 3)), np.zeros(3), np.ones(3), keys)
    kern.grid.key_order(keys, np.empty(1, np.int64))
    rays = (np.empty((1, 3)), np.empty((1, 3)), np.empty(1), np.empty(1))  # a lens's
    frame, optics = np.ones(13), np.ones(22)
    kern.lens.lens_rays(0, 1, 1, frame, optics, np.zeros(2), np.uint64(1), *rays)


#: The passes each warm scene renders: the AO pass keeps the diffuse and the glossy scenes'
#: shading in numpy (the Lambert tiles' kernel does not make it), whose world light takes its
#: own kernels (the BSDF-sampled rays: the grid's).
WARM_PASSES = (("combined", "ao"), ("combined", "ao"), ("combined",))


def render_quietly(scene, passes=("combined",)) -> None:
    from ..render import render
    from ..scene import RenderSettings

    settings = RenderSettings(samples=1, light_samples=1, ao_samples=1, passes=passes)
    render(scene, settings, workers=1)


def warm_scenes():
    """The 16x16 px scenes of the warm-up: enough spheres for the kept cube maps and grids
    (more than core.backends.analytic.POINT_MAP_SPHERES and core.trace.intersect.SMALL_SCENE),
    lit by a point light with shadows, a point light with a radius and the world, seen by a
    perspective camera (orthographic cameras call the same compiled functions: tested); once
    diffuse with the AO pass (numpy shading: the world's light and AO through the world
    kernel), once glossy Principled (its BSDF-sampled rays through the grid kernel); then
    diffuse under the hard point light alone (the Lambert tiles' kernel)."""
    from ..materials import DIFFUSE, PRINCIPLED, Materials
    from ..scene import Camera, PointLight, Scene, Spheres, World

    rng = np.random.default_rng(0)
    count = 96
    spheres = Spheres(
        rng.uniform(-2, 2, (count, 3)),
        rng.uniform(0.1, 0.4, count),
        rng.random((count, 3)),
    )
    glossy = Materials(kind=[PRINCIPLED], roughness=0.3)
    eye = np.eye(4)
    eye[:3, 3] = (0.0, 0.0, 8.0)
    lights = [
        PointLight(_at(2.0, 3.0, 5.0), energy=500.0),
        PointLight(_at(-3.0, 1.0, 4.0), energy=300.0, radius=0.5),
    ]
    world = World((0.2, 0.2, 0.2))
    camera = Camera(eye, resolution_x=16, resolution_y=16)
    for materials in (Materials(kind=[DIFFUSE]), glossy):
        yield Scene(camera, spheres, lights=lights, world=world, materials=materials)
    # a hard point light alone and a black world (the Lambert tiles' kernel)
    yield Scene(camera, spheres, lights=lights[:1], world=World((0.0, 0.0, 0.0)))


def _at(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def reset() -> None:
    """Let the next ``warm_up`` run again (tests)."""
    with _lock:
        _warmed.clear()
