"""Camera tiles through one compiled kernel: their hits lit, shadowed and written into passes.

The commonest frames, a pinhole, orthographic or depth-of-field camera on Diffuse, Principled
and Glossy spheres (any mix, a material row per sphere) lit by point and spot lights (without
size, or with a radius: Cycles' disk), area lights, suns of any angle and a uniform world, take
a dozen numpy passes per pixel and sample after the camera trace (hit record, facing normals,
light samples, shadow rays, the world's samples and rays, shading, scatters into the passes).
``LambertShading.shade`` (a pixel grid, traced by the camera kernel) and ``shade_hits`` (a
lens's rays and their nearest hits) do them in core.kernels.lambert_shading_kernel, pixel by
pixel, with the numpy code's arithmetic in its order and the same sample keys: Lambert passes
equal the numpy path's (colours within rounding of the float32 cast, everything else bit for
bit); a BSDF (core.kernels.bsdf_kernel), evaluated at each light sample's direction and
sampled for the world's light, is core.render.bsdf's within rounding (colours within 1e-6).

``lambert_shading(scene, settings, backend)`` returns the LambertShading of a frame, or None
where it does not apply and core.render.tile's numpy path runs: no kernel loaded
(core.kernels.loader), a backend other than spheres alone (core.backends.analytic without
ellipsoids), a point or spot light emitting as a sphere or the lights of emissive spheres, a
world lighting the surfaces through an environment texture, a sphere whose material is an
Emission BSDF, shadows of point, spot or area lights on fewer spheres than the kept cube maps
need (core.backends.analytic.POINT_MAP_SPHERES), data outside core.trace.roots.safe_range. The
caller checks what the frame asks for (surfaces without emission, no AO pass, no textured
background); with several samples per pixel each sample's hits are added into the tile's sums.
Per tile, ``shade`` declines (False) where the camera kernel does.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np

from .. import lights as lt
from .. import passes as registry
from ..backends.analytic import AnalyticBackend
from ..materials import DIFFUSE, GLOSSY, PRINCIPLED
from ..render.environment import environment_map, uniform_radiance
from ..render.sampling import splitmix64, stratified
from ..render.world_light import LOBE_STREAM, WORLD_STREAM, lights_surfaces
from ..scene import AreaLight, PointLight, SpotLight, SunLight
from ..trace.roots import safe_range
from ..trace.threads import default_workers, ray_chunks, run_chunks
from . import loader
from .arrays import plain
from .bsdf_tables import KIND, albedo_tables, row_constants
from .grid_traverse import sphere_constants

CHUNKS_PER_WORKER = 4  # pixel chunks per worker (load balance: shadowed pixels cost more)
MIN_CHUNK = 1 << 13  # pixels per kernel call, at least
#: What, beside the matrix, power and colour, tells two lights apart.
SHAPE_FIELDS = (
    "radius", "soft_falloff", "spot_size", "spot_blend", "shape", "size", "size_y", "spread",
    "angle",
)  # fmt: skip
DATA_PASSES = ("depth", "index_ob", "sphere_id")  # the data passes the kernel writes, in order
MISS_VALUES = tuple(float(registry.by_key(key).background) for key in DATA_PASSES)

_kept = weakref.WeakKeyDictionary()  # backend -> {lights key: LambertShading or None}, a frame's
# (and {("kinds", the kinds' bytes): the kinds its spheres' materials have})
_kept_lock = threading.Lock()
#: the columns of core.materials.Materials that the kernel's BSDF reads (a frame's plan keys)
MATERIAL_COLUMNS = ("kind", "metallic", "roughness", "ior", "specular_ior_level", "specular_tint")
MATERIAL_COLUMNS += ("distribution",)


@dataclass(frozen=True)
class LightTables:
    """The lights of a frame as core.kernels.lambert_shading_kernel.shade_rows takes them:
    lights (L, 12), shadowed (L,), and the kept cube maps of the shadowed lights stacked:
    rotation (L, 3, 3), turn (L,), faces (L, 6, 7), cell_base (L,), row_base (L,), start,
    items, next_bound, rows and free (L, M); the grid the shadowed suns' rays walk (the
    backend's kept grid of all spheres, empty without them): grid (lo, cell, res, cell_start,
    cell_items, big, miss_l2, scene); for the lights with a radius their samples' stratified
    sets base (L, S, 2) and the splitmix64 of their streams, hashes (L,) uint64."""

    lights: np.ndarray
    shadowed: np.ndarray
    rotation: np.ndarray
    turn: np.ndarray
    faces: np.ndarray
    cell_base: np.ndarray
    row_base: np.ndarray
    start: np.ndarray
    items: np.ndarray
    next_bound: np.ndarray
    rows: np.ndarray
    free: np.ndarray
    grid: tuple
    base: np.ndarray
    hashes: np.ndarray


@dataclass(frozen=True)
class WorldLight:
    """A uniform world's light as the kernel takes it: radiance (3,), the stratified sample set
    base (S, 2) (S = 0: the world lights nothing), splitmix64 of its stream (uint64) and of the
    stream that picks BSDF lobes (uint64)."""

    radiance: np.ndarray
    base: np.ndarray
    stream_hash: np.uint64
    lobe_hash: np.uint64


@dataclass(frozen=True)
class LambertShading:
    """A frame's Lambert shading in the compiled kernel (see the module). spheres: the
    backend's per-sphere arrays the kernel reads (centres, radii, colours, scales, pass indices,
    object ids); not the backend itself, which keys the kept plans weakly and must not be kept
    alive by them. surfaces: the spheres' material rows, the rows' BSDF constants and the
    albedo tables (core.kernels.bsdf_tables), the rows of length 0 where every sphere is
    Lambert; layered (M,) bool: the spheres with a BSDF (None where every sphere is
    Lambert)."""

    kern: object
    spheres: tuple
    surfaces: tuple
    layered: np.ndarray | None
    tables: LightTables
    world: WorldLight
    epsilon: float

    def shade(
        self, camera_backend, grid, v, combined, normal, data, background, workers, keys,
        sums=None, layout=None,
    ) -> bool:  # fmt: skip
        """Trace a pinhole or orthographic ``grid``'s camera rays (the tile's, through
        ``camera_backend``: the frame's backend or its restricted view; clip range of the
        core.render.camera.View ``v``) and write every pixel's passes (``write``). False
        (nothing written) where the camera kernel does not apply."""
        pinhole = grid.pinhole
        if not pinhole and (np.any(grid.direction_dx) or np.any(grid.direction_dy)):
            return False  # neither pinhole nor orthographic
        traced = camera_backend.compiled_grid(grid, v.clip_start, v.clip_end, workers=workers)
        if traced is None:
            return False
        t, prim = traced
        camera = (grid.vectors(), bool(pinhole), NO_RAYS, int(grid.width))
        return self.write(t, prim, camera, combined, normal, data, background, workers, keys,
                          sums, layout)  # fmt: skip

    def shade_hits(
        self, t, prim, origins, directions, width, combined, normal, data, background, workers,
        keys, sums=None,
    ) -> bool:  # fmt: skip
        """Shade the nearest hits t (N,), prim (N,) (the analytic backend's
        ``nearest_primitives``) of a tile's own camera rays, origins and directions (N, 3) (a
        lens's: ray k is pixel k of the tile, ``width`` a row) and write every pixel's passes
        (``write``)."""
        own = np.empty((len(t), 6))
        own[:, :3], own[:, 3:] = origins, directions
        camera = (np.zeros((6, 3)), False, own, int(width))
        t, prim = plain(t, np.float64), plain(prim, np.int64)
        return self.write(t, prim, camera, combined, normal, data, background, workers, keys,
                          sums)  # fmt: skip

    def write(
        self, t, prim, camera, combined, normal, data, background, workers, keys, sums=None,
        layout=None,
    ) -> bool:  # fmt: skip
        """The passes of the tile's camera hits t (N,) float64, prim (N,) int64 (-1: a miss)
        of the rays ``camera`` (grid vectors (6, 3), pinhole, own rays (N, 6) or of length 0,
        row width): combined (P, 4), normal (P, 3) or None, data {key: (P,)} of "depth",
        "index_ob", "sphere_id" (those asked for), misses with their backgrounds
        (``background``: Combined's RGBA). layout (base, stride): the tile's pixel (row, col)
        is row base + row·stride + col of those passes (the frame's, flattened); None: the
        tile's own passes (0, its width). keys: (x0, y0, frame width, samples per pixel, this
        sample): where the tile lies and which sample this is (the world's sample keys). sums:
        (rgb (N, 3), covered (N,), normal (N, 3) or None) float64, the tile's own, for one
        sample of several: the hits are added into them instead (combined and normal unused,
        misses left as they are). False where the kernel failed (nothing written)."""
        rays, pinhole, own, width = camera
        tab = self.tables
        none_f, none_i = np.zeros(0, np.float32), np.zeros(0, np.int32)
        rgb, covered, normal_sum = np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3))
        if sums is not None:
            rgb, covered, normal_sum = sums
            combined, normal = np.zeros((0, 4), np.float32), None
            normal_sum = np.zeros((0, 3)) if normal_sum is None else normal_sum
        out = (
            combined,
            np.zeros((0, 3), np.float32) if normal is None else normal,
            data.get("depth", none_f),
            data.get("index_ob", none_f),
            data.get("sphere_id", none_i),
            rgb,
            covered,
            normal_sum,
        )
        base, stride = (0, width) if layout is None else (int(x) for x in layout)
        miss = np.array([*background, *MISS_VALUES], np.float64)  # what misses get
        arrays = self.spheres
        world = self.world
        key_info = np.array(keys, np.int64)
        world_bsdf = False  # numpy's world light takes BSDF samples if any hit has a BSDF
        if len(world.base) and self.layered is not None:
            world_bsdf = bool(np.any(self.layered[prim[prim >= 0]]))
        n = len(t)
        n_workers = default_workers() if workers is None else int(workers)
        parts = max(1, min(CHUNKS_PER_WORKER * n_workers, n // MIN_CHUNK))

        def run(part: slice):
            self.kern.lambert.shade_rows(
                part.start, part.stop, width, rays, pinhole, own, t, prim, *arrays,
                *self.surfaces,
                tab.lights, tab.shadowed, self.epsilon, tab.rotation, tab.turn, tab.faces,
                tab.cell_base, tab.row_base, tab.start, tab.items, tab.next_bound, tab.rows,
                tab.free, *tab.grid, world.radiance, world.base, world.stream_hash,
                world.lobe_hash, world_bsdf, key_info,
                tab.base, tab.hashes, base, stride, miss, *out,
            )  # fmt: skip

        try:
            run_chunks(run, ray_chunks(n, -(-n // parts)), n_workers)
        except Exception as exc:  # a kernel that fails to compile: numpy from now on
            loader.disable(f"a kernel failed ({type(exc).__name__}: {exc})")
            return False  # (it failed before writing: nopython code raises nothing later)
        return True


NO_RAYS = np.zeros((0, 6))  # the grid's rays, not a tile's own


def lambert_shading(scene, settings, backend) -> LambertShading | None:
    """The frame's LambertShading, or None where it does not apply (see the module); decided once
    per backend and lights (every tile of a frame asks)."""
    kern = loader.kernels()
    if kern is None or type(backend) is not AnalyticBackend or backend.k or not backend.m:
        return None
    lights = scene.lights
    if not all(_taken(li) for li in lights):
        return None
    world = scene.world
    lit_by_world = lights_surfaces(world, settings)
    if lit_by_world and environment_map(world) is not None:  # a map: sampled with the BSDF
        return None
    materials = scene.materials
    kinds = used_kinds(backend, materials)
    lambert = kinds <= {DIFFUSE}
    if not kinds <= {DIFFUSE, PRINCIPLED, GLOSSY}:  # Emission BSDFs
        return None
    shadowed = [bool(settings.shadows and li.cast_shadow) for li in lights]
    key = tuple(
        (type(li), tuple(li.matrix_world.ravel()), li.power, tuple(li.color), li.normalize, s)
        + tuple(getattr(li, name, None) for name in SHAPE_FIELDS)
        for li, s in zip(lights, shadowed, strict=True)
    )
    key += (settings.light_samples, settings.seed)
    if not lambert:
        key += tuple(np.asarray(getattr(materials, name)).tobytes() for name in MATERIAL_COLUMNS)
    if lit_by_world:
        key += (tuple(uniform_radiance(world)), settings.world_samples, settings.seed)
    with _kept_lock:
        per_backend = _kept.setdefault(backend, {})
        if key not in per_backend:
            light = world_light(world, settings) if lit_by_world else NO_WORLD
            rows = None if lambert else row_constants(materials)
            per_backend[key] = _plan(kern, backend, lights, shadowed, light, settings, rows)
        return per_backend[key]


def used_kinds(backend, materials) -> frozenset:
    """The kinds (core.materials) of the materials ``backend``'s spheres use, found once per
    backend and table of kinds (every tile asks; a million spheres take milliseconds)."""
    key = ("kinds", materials.kind.tobytes())
    with _kept_lock:
        kinds = _kept.setdefault(backend, {}).get(key)
    if kinds is None:
        rows = np.flatnonzero(np.bincount(backend.material, minlength=len(materials.kind)))
        kinds = frozenset(int(k) for k in np.take(materials.kind, rows))
        with _kept_lock:
            _kept[backend][key] = kinds
    return kinds


def world_light(world, settings) -> WorldLight:
    """The WorldLight of a uniform world that lights surfaces: the samples
    core.render.world_light.unoccluded_fraction draws (its stream, seed and count)."""
    seed, stream = settings.seed, WORLD_STREAM
    base = plain(stratified(settings.world_samples, seed * 1000003 + stream), np.float64)
    stream_hash = splitmix64(np.uint64((seed * 7 + stream) & 0xFFFFFFFFFFFFFFFF))
    lobe_hash = splitmix64(np.uint64((seed * 7 + LOBE_STREAM) & 0xFFFFFFFFFFFFFFFF))
    radiance = plain(uniform_radiance(world), np.float64)
    return WorldLight(radiance, base, np.uint64(stream_hash), np.uint64(lobe_hash))


NO_WORLD = WorldLight(np.zeros(3), np.zeros((0, 2)), np.uint64(0), np.uint64(0))


def _plan(kern, backend, lights, shadowed, world, settings, rows) -> LambertShading | None:
    """lambert_shading past the checks of the frame's kinds of lights, world and materials;
    rows: core.kernels.bsdf_tables.row_constants of the frame's materials, None where every
    sphere is Lambert."""
    if any(s and type(li) is not SunLight for li, s in zip(lights, shadowed, strict=True)):
        if not backend.point_maps:  # too few spheres for the kept cube maps
            return None
    s = backend.spheres
    arrays = (s.centers, s.radii, backend.colors, backend.scale)
    if any(np.asarray(a).dtype != np.float64 for a in arrays):
        return None
    if _leaves_safe_range(s.centers, s.radii, lights):
        return None
    tables = light_tables(backend, lights, shadowed, settings, walks=len(world.base) > 0)
    b = backend
    spheres = tuple(
        plain(a) for a in (s.centers, s.radii, b.colors, b.scale, b.pass_index, b.object_id)
    )
    epsilon = float(backend.capabilities.shadow_epsilon)
    layered = None
    if rows is None:
        material, rows = np.zeros(0, np.int64), np.zeros((0, 0))
    else:
        material = b.material
        layered = np.take(rows[:, KIND], material) != 0
    surfaces = (plain(material, np.int64), plain(rows, np.float64), *albedo_tables())
    return LambertShading(kern, spheres, surfaces, layered, tables, world, epsilon)


def _taken(light) -> bool:
    """A point or spot light (without size, or with a radius and soft falloff: Cycles' disk), an
    area light or a sun (not a sphere-emitting point or spot light, nor the spheres of emissive
    materials)."""
    if type(light) in (PointLight, SpotLight):
        return light.radius == 0 or light.soft_falloff
    return type(light) in (AreaLight, SunLight)


def _leaves_safe_range(centers, radii, lights) -> bool:
    """Whether the shadow rays' numpy set-up would switch to its scaled formulas
    (core.trace.rays.prepare), with a margin: the kernel has only the unscaled ones (a point
    light's rays start at it, a sun's at the spheres)."""
    r_lo, big = safe_range(np.float64)
    points = [li for li in lights if type(li) is not SunLight]
    reach = max((float(np.abs(li.position).max()) + lt.extent(li) for li in points), default=0.0)
    extent = float(np.abs(centers).max() + radii.max())
    return bool(radii.min() < r_lo * (1 + 1e-6) or (extent + reach) * (1 + 1e-6) > big)


def light_tables(backend, lights, shadowed, settings, walks=False) -> LightTables:
    """LightTables of ``lights`` (shadowed (L,): which trace shadow rays, through ``backend``'s
    kept cube map around each point light, or its kept grid for suns; see LightTables), with
    settings.light_samples samples of each light with a radius. One shadowed light's map is
    used as it is; several are stacked (copies). walks: rays other than the suns' walk the kept
    grid (the world's), so its tables are needed."""
    count = len(lights)
    kern = loader.kernels()
    kinds, columns = kern.lambert, kern.light_samples
    table = np.zeros((count, columns.COLUMNS))
    samples = settings.light_samples
    base = np.zeros((count, samples, 2))
    hashes = np.zeros(count, np.uint64)
    rotation = np.tile(np.eye(3), (count, 1, 1))
    turn = np.zeros(count, np.bool_)
    faces = np.full((count, 6, 7), np.nan)  # no face grids: no cells
    cell_base = np.zeros(count, np.int64)
    row_base = np.zeros(count, np.int64)
    free = [np.zeros(backend.m, np.bool_)] * count
    maps = []  # (KernelTables, cell base, row base) of the shadowed lights' maps
    cells = rows = 0
    for i, (li, traced) in enumerate(zip(lights, shadowed, strict=True)):
        table[i, 4:7] = li.color * li.power  # core.lights.radiant_scale
        if type(li) is SunLight:  # core.lights' sun: the direction towards it
            table[i, :3] = -li.direction
            table[i, 8] = kinds.SUN
            if li.angle > 0:  # directions in its cone
                table[i, 8] = kinds.CONE
                table[i, columns.AREA_COLUMN : columns.AREA_COLUMN + 8] = sun_row(li)
                base[i], hashes[i] = light_samples(i, settings)
            continue
        position = np.asarray(li.position, np.float64)
        table[i, :3] = position
        table[i, 7] = float(np.linalg.norm(position))  # core.render.shading.shadow_offset's
        _, reach = lt.sample_ball(li)
        if type(li) is SpotLight:
            table[i, columns.SPOT_COLUMN : columns.COLUMNS] = spot_row(li)
        if type(li) is AreaLight:
            row = area_row(li)
            if row is None:  # of area 0: it lights nothing, as Cycles
                table[i, 8] = kinds.DARK
                continue
            table[i, 8], table[i, 11] = kinds.AREA, reach
            table[i, columns.AREA_COLUMN : columns.SPOT_COLUMN] = row
        elif li.radius == 0:
            inv_area = 0.25 if li.normalize else 1.0  # core.lights: a point light of radius 0
            table[i, 3] = inv_area / np.pi
        else:  # core.lights' disk, and core.render.shading.soft_irradiance's samples
            r = li.radius
            inv_area = 1.0 / (4 * np.pi * r * r) if li.normalize else 1.0
            table[i, 8:12] = kinds.DISK, r, inv_area / np.pi, reach
        if reach > 0:
            base[i], hashes[i] = light_samples(i, settings)
        if not traced:
            continue
        cube = backend.point_map(li.position, reach)
        tables = cube.kernel_tables()
        rotation[i], turn[i], faces[i] = tables.rotation, tables.turn, tables.faces
        cell_base[i], row_base[i] = cells, rows
        cells += len(tables.start) - 1
        rows += len(tables.rows)
        if reach == 0:
            free[i] = cube.unshadowed()
        maps.append(tables)
    if len(maps) == 1:  # the map's own tables, no copies
        one = maps[0]
        start, items, next_bound, map_rows = one.start, one.items, one.next_bound, one.rows
    elif maps:
        offsets = np.cumsum([0] + [len(m.items) for m in maps])
        starts = [m.start[:-1] + offset for m, offset in zip(maps, offsets, strict=False)]
        start = np.concatenate([*starts, offsets[-1:]])
        items = np.concatenate([m.items for m in maps])
        next_bound = np.concatenate([m.next_bound for m in maps])
        map_rows = np.concatenate([m.rows for m in maps])
    else:  # no shadow rays: empty tables
        start, items = np.zeros(1, np.int64), np.zeros(0, np.int32)
        next_bound, map_rows = np.zeros(0), np.zeros((0, 5))
    if count == 1:  # one light: a view, no copy
        free = free[0][None]
    else:
        free = np.stack(free) if count else np.zeros((0, backend.m), np.bool_)
    walks = walks or any(s and type(li) is SunLight for li, s in zip(lights, shadowed, strict=True))
    return LightTables(
        table, np.array(shadowed, np.bool_), rotation, turn, faces, cell_base, row_base,
        plain(start, np.int64), plain(items, np.int32), plain(next_bound, np.float64),
        plain(map_rows, np.float64), plain(free, np.bool_), sun_grid(backend if walks else None),
        base, hashes,
    )  # fmt: skip


def light_samples(index: int, settings):
    """(base (S, 2), stream hash) of the lights' ``index``-th's samples, as
    core.render.shading.soft_irradiance draws them: its stratified set of settings.light_samples
    and the splitmix64 of its stream (each point's rotation of the set is hashed from it)."""
    base = stratified(settings.light_samples, settings.seed * 1000003 + index)
    stream = np.uint64((settings.seed * 7 + 1 + index) & 0xFFFFFFFFFFFFFFFF)
    return base, splitmix64(stream)


def area_row(light: AreaLight):
    """An area light's numbers for core.kernels.light_samples_kernel.area_sample (its module
    lists them), computed as core.lights computes them; None for a light of area 0."""
    axis_u, len_u, axis_v, len_v, area = lt.area_extent(light)
    if area == 0:
        return None
    inv_area = 1.0 / area if light.normalize else 1.0
    round_shape = float(light.shape in ("DISK", "ELLIPSE"))
    half = 0.5 * light.spread
    mode, tan_half, norm = 2.0, 0.0, 0.0  # core.lights.spread_attenuation's cases
    if light.spread >= np.pi:
        mode = 0.0
    elif half == 0:
        mode = 1.0
    else:
        tan_half = float(np.tan(half))
        norm = 1.0 / (tan_half - half) if half > 0.05 else 3.0 / half**3
    return np.array(
        [len_u, *axis_u, len_v, *axis_v, *light.direction, round_shape, inv_area / np.pi, area,
         mode, tan_half, norm],
        np.float64,
    )  # fmt: skip


def sun_row(light: SunLight) -> np.ndarray:
    """A sun's cone for core.kernels.light_samples_kernel.sun_sample: the basis e1, e2 of the
    direction towards it, the cosine of its half angle, its weight per unit cos θ, as
    core.lights._sun and cone_directions compute them."""
    to_sun = -light.direction
    half = light.angle / 2
    area = np.pi * np.sin(half) ** 2
    radiance = 1.0 / area if light.normalize else 1.0
    omc = lt.one_minus_cos(np.sin(half) ** 2)
    e1, e2 = (e[0] for e in lt.orthonormal_basis(to_sun[None]))
    return np.array([*e1, *e2, 1.0 - omc, radiance * 2 * np.pi * omc], np.float64)


def spot_row(light: SpotLight) -> np.ndarray:
    """A spot's numbers for core.kernels.light_samples_kernel.spot_cone: 1, its frame
    (core.lights.spot_frame, row-major), cos(spot_size/2) and spot_blend."""
    frame = lt.spot_frame(light).ravel()
    return np.array([1.0, *frame, np.cos(light.spot_size / 2), light.spot_blend], np.float64)


def sun_grid(backend) -> tuple:
    """(lo, cell, res, cell_start, cell_items, big, miss_l2, scene) of ``backend``'s kept grid
    of all spheres, as core.kernels.grid_kernel.walk takes them; an empty grid for None."""
    if backend is None:
        empty = np.zeros(0, np.int64)
        one = np.ones(3)
        return np.zeros(3), one, np.ones(3, np.int64), np.zeros(2, np.int64), empty, empty, one, 0.0
    grid = backend.kept_grid()
    centers, radii = plain(backend.spheres.centers), plain(backend.spheres.radii)
    miss_l2, scene = sphere_constants(grid, centers, radii)
    return (
        plain(grid.lo, np.float64), plain(grid.cell, np.float64), plain(grid.res, np.int64),
        plain(grid.cell_start, np.int64), plain(grid.cell_items, np.int64),
        plain(grid.big, np.int64), plain(miss_l2, np.float64), float(scene),
    )  # fmt: skip
