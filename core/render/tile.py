"""One tile of a render: camera rays through its pixels, their hits, shading and passes.

``render_tile(scene, settings, tile, backend, workers, spheres) -> TileResult`` is a top-level
function (picklable, so process pools and Dask executors can run it); ``core.render`` schedules
tiles over a frame. Every sample is seeded by its global pixel index and the settings' seed,
never by the tile or thread, so a frame's pixels do not depend on how it was cut or scheduled.
Only the passes ``settings.passes`` asks for are computed (core.passes lists them). A camera
with depth of field (core.render.lens) traces each sample's rays from its own lens points, through
the backend's general ``nearest``; the lens sample and the pixel-filter sample of a sample are
independent, as Cycles draws them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import passes as registry
from ..backends.analytic import AnalyticBackend
from ..backends.protocol import Surface
from ..frame import Frame, PassImages
from ..kernels.lambert_shading import lambert_shading
from ..lights import is_delta
from ..materials import DIFFUSE
from ..scene import RenderSettings, Scene
from ..trace.products import dot
from .bsdf import SurfaceBsdf
from .camera import View, ray_grid, view
from .environment import missed_background
from .lens import camera_lens, lens_reach, lens_sample_set, sample_rays
from .sampling import filter_offsets
from .shading import direct_lighting, false_color, shadow_offset
from .world_light import ambient_occlusion, lights_surfaces

#: The data passes taken from a pixel's first sample (not anti-aliased), as Cycles takes them:
#: key → f(hits, hit, surface) → the values at the rays ``hit`` (K,) that hit something.
FIRST_SAMPLE_PASSES = {
    "depth": lambda hits, hit, surf: np.take(hits.t, hit),
    "index_ob": lambda hits, hit, surf: surf.pass_index,
    "sphere_id": lambda hits, hit, surf: surf.object_id,
}


@dataclass(frozen=True)
class Tile:
    """The pixel block [x0, x0 + width) × [y0, y0 + height), y from the top."""

    x0: int
    y0: int
    width: int
    height: int


@dataclass
class TileResult(PassImages):
    """A rendered tile: ``passes`` maps each key of settings.passes (core.passes) to an array
    shaped like the Frame's pass, cropped to the tile (height, width[, channels]). placed: the
    passes are already in the frame that render_tile was given (views of it, or copies)."""

    tile: Tile
    passes: dict[str, np.ndarray] = field(default_factory=dict)
    placed: bool = False


#: The passes the Lambert kernel writes straight into a frame.
KERNEL_PASSES = frozenset(("combined", "normal", *FIRST_SAMPLE_PASSES))


def place(frame: Frame, r: TileResult) -> None:
    """Copy a tile's passes into the frame (the passes both carry)."""
    t = r.tile
    rows, cols = slice(t.y0, t.y0 + t.height), slice(t.x0, t.x0 + t.width)
    for key, image in r.passes.items():
        target = frame.passes.get(key)
        if target is not None:
            target[rows, cols] = image


def render_tile(
    scene: Scene,
    settings: RenderSettings,
    tile: Tile,
    backend=None,
    workers=1,
    spheres=None,
    on_sample=None,
    sample_range=None,
    frame=None,
):
    """Render one tile (a top-level function, so executors can pickle it) → TileResult.
    spheres: the tile's candidate sphere indices (``tile_spheres``) for camera-ray culling with an
    analytic backend; None traces all. on_sample(done), if given, is called before each sample
    with the number of samples done (the scheduler's progress; it may raise to stop the tile).
    sample_range (start, stop): only those samples of the ``settings.samples`` sequence, their
    mean in the passes (the data passes from sample ``start``); None: all of them. frame: the
    core.frame.Frame (of the whole view) to write the tile into, from this thread (the
    result is then ``placed``); None: the result holds the tile's own passes alone."""
    backend = AnalyticBackend.from_scene(scene) if backend is None else backend
    camera_backend = backend
    if spheres is not None and backend.capabilities.restrictable:
        camera_backend = backend.restricted(spheres)
    v = view(scene.camera)
    w, h = tile.width, tile.height
    n = w * h
    offsets = filter_offsets(
        settings.samples, settings.filter_type, settings.filter_width, settings.seed
    )
    k = len(offsets)
    start, stop = (0, k) if sample_range is None else (int(x) for x in sample_range)
    if not 0 <= start < stop <= k:
        raise ValueError(f"sample_range {sample_range} is not within the {k} samples")
    count = stop - start  # the samples this call renders (k: the sequence's length, the seeds)
    world = scene.world.color * scene.world.strength
    transparent = scene.world.film_transparent
    background = (0.0,) * 4 if transparent else (*world, 1.0)  # Combined where nothing is hit
    sky = None  # a textured background: the world along each missed ray, summed over samples
    textured = scene.world.texture is not None and not transparent
    lens = camera_lens(scene.camera)
    want_ao = "ao" in settings.passes
    plain = bool(np.all(scene.materials.kind == DIFFUSE))  # Lambert only: no view directions
    emits = bool(np.any(scene.materials.emissive()))
    fused = None  # Lambert, Principled and Glossy pixels shaded into the passes by one kernel
    if not textured and not want_ao and not emits:
        if settings.shading == "SHADED":  # (it checks the materials)
            fused = lambert_shading(scene, settings, backend)
    if fused is not None and count == 1 and frame is not None and lens is None:
        if on_sample is not None:
            on_sample(0)
        placed = fused_into_frame(
            fused,
            camera_backend,
            v,
            tile,
            frame,
            offsets[start],
            background,
            workers,
            (tile.x0, tile.y0, v.width, k, start),
        )
        if placed is not None:
            return placed
    combined = np.empty((n, 4), dtype=np.float32)
    want_normal = "normal" in settings.passes
    if count == 1:  # one sample: colours and normals go straight into the float32 passes
        for c, value in enumerate(background):
            combined[:, c] = value  # column fills: numpy broadcasts rows of 3 slowly
        normal = np.zeros((n, 3), np.float32) if want_normal else None
    else:  # sums over the samples, averaged at the end
        rgb = np.zeros((n, 3))
        covered = np.zeros(n)  # samples that hit something
        sky = np.zeros((n, 3)) if textured else None
        normal = np.zeros((n, 3)) if want_normal else None
    data = {  # only the passes asked for are computed (F12 renders Combined alone by default)
        key: np.full(n, registry.by_key(key).background, registry.by_key(key).dtype)
        for key in FIRST_SAMPLE_PASSES
        if key in settings.passes
    }
    depth_range = scene_depth_range(scene, v) if settings.shading == "DEPTH" else None
    if lens is not None:
        lens_set = lens_sample_set(k, settings.seed)
    ao = np.zeros(n) if want_ao else None  # sums over the samples
    sampled = lights_surfaces(scene.world, settings) or not all(is_delta(li) for li in scene.lights)
    for s in range(start, stop):
        offset = offsets[s]
        if on_sample is not None:
            on_sample(s - start)
        if lens is None:
            grid = ray_grid(v, tile.x0, tile.y0, w, h, offset)
            if fused is not None and fused.shade(
                camera_backend, grid, v, combined, normal, data if s == start else {},
                background, workers, (tile.x0, tile.y0, v.width, k, s),
                None if count == 1 else (rgb, covered, normal),
            ):  # fmt: skip
                continue  # the kernel wrote the passes (or added to the sums)
            hits = camera_hits(camera_backend, grid, v, workers)
        else:
            o, d, t_min, t_max = sample_rays(
                v, lens, tile.x0, tile.y0, w, h, offset, lens_set, s, settings.seed
            )
            if fused is not None:  # the kernel makes the hit record itself
                near = lens_near(camera_backend, v, lens)
                t, prim = camera_backend.nearest_primitives(o, d, t_min, t_max, workers, near)
                if fused.shade_hits(
                    t, prim, o, d, w, combined, normal, data if s == start else {}, background,
                    workers, (tile.x0, tile.y0, v.width, k, s),
                    None if count == 1 else (rgb, covered, normal),
                ):  # fmt: skip
                    continue  # the kernel wrote the passes (or added to the sums)
            hits = lens_hits(camera_backend, v, lens, o, d, t_min, t_max, workers)
        if textured:
            rays = dict(grid=grid) if lens is None else dict(directions=d)
            missed, background = missed_background(scene.world, hits, **rays)
            if count == 1:
                scatter_columns(combined, missed, background)
            else:
                sky[missed] += background
        hit, position, nrm = hits.at_hits()
        if len(hit) == 0:
            continue
        receivers = np.take(hits.primitive, hit)  # the primitive under each hit
        surf = hit_surface(backend, hits, hit, receivers)
        if lens is None:
            nrm = facing_normals(nrm, position, grid)
        else:
            nrm = facing_directions(nrm, np.take(d, hit, axis=0))
        keys = None  # seeds of the samples of lights with extent, the world and AO, if any
        if ao is not None or (settings.shading == "SHADED" and sampled):
            keys = sample_keys(hit, tile, v.width, k, s)
        scale = surf.scale if surf.scale is not None else np.linalg.norm(position, axis=1)
        if ao is not None:
            lift = shadow_offset(scale, None, backend.capabilities.shadow_epsilon)
            ao[hit] += ambient_occlusion(backend, settings, position, nrm, lift, keys, workers)
        if settings.shading == "SHADED":
            wo = None
            if not plain:
                wo = view_directions(position, grid) if lens is None else -unit(d[hit])
            bsdf = SurfaceBsdf(scene.materials, surf.materials(), surf.color, nrm, wo)
            color = direct_lighting(
                backend,
                scene,
                settings,
                position,
                nrm,
                surf.color,
                scale,
                keys,
                workers,
                receivers,
                bsdf,
            )
            if emits:
                color += bsdf.emission
        else:
            color = false_color(settings.shading, nrm, hits.t[hit], surf.object_id, depth_range)
        if s == start:  # data passes from the first sample, as Cycles
            for key, image in data.items():
                image[hit] = FIRST_SAMPLE_PASSES[key](hits, hit, surf)
        if count == 1:
            scatter_columns(combined, hit, color)
            if transparent:
                combined[hit, 3] = 1.0
            if normal is not None:
                scatter_columns(normal, hit, nrm)
        elif s == start:  # the accumulators are still zero
            scatter_columns(rgb, hit, color)
            covered[hit] = 1.0
            if normal is not None:
                scatter_columns(normal, hit, nrm)
        else:
            rgb[hit] += color
            covered[hit] += 1.0
            if normal is not None:
                normal[hit] += nrm
    if count > 1:
        if transparent:
            combined[:, :3] = rgb / count
            combined[:, 3] = covered / count
        elif sky is not None:
            combined[:, :3] = (rgb + sky) / count
            combined[:, 3] = 1.0
        else:
            combined[:, :3] = (rgb + (count - covered)[:, None] * world) / count
            combined[:, 3] = 1.0
        if normal is not None:
            normal = (normal / count).astype(np.float32)
    images = {"combined": combined, **data}
    if ao is not None:  # the unoccluded fraction times the pixel's coverage, as Cycles
        images["ao"] = np.repeat((ao / count).astype(np.float32)[:, None], 3, axis=1)
    if normal is not None:
        images["normal"] = normal
    result = TileResult(
        tile, {key: images[key].reshape(registry.by_key(key).shape(h, w)) for key in images}
    )
    if frame is not None:
        place(frame, result)
        result.placed = True
    return result


def fused_into_frame(fused, camera_backend, v, tile, frame, offset, background, workers, keys):
    """The tile's one sample, pixel-filter ``offset``, shaded by ``fused``
    (core.kernels.lambert_shading.LambertShading) straight into ``frame``'s passes (no copies
    of the tile's): its TileResult, placed, its passes views of the frame; None where the kernel
    declines or the frame has a pass the kernel does not write. background: Combined's RGBA
    where nothing is hit; keys: the sample's (core.kernels.lambert_shading.LambertShading)."""
    passes = frame.passes
    if "combined" not in passes or not set(passes) <= KERNEL_PASSES:
        return None
    if not all(image.flags.c_contiguous for image in passes.values()):
        return None
    count = frame.width * frame.height
    flat = {key: image.reshape(count, -1) if image.ndim == 3 else image.reshape(count)
            for key, image in passes.items()}  # fmt: skip
    data = {key: flat[key] for key in FIRST_SAMPLE_PASSES if key in flat}
    grid = ray_grid(v, tile.x0, tile.y0, tile.width, tile.height, offset)
    layout = (tile.y0 * frame.width + tile.x0, frame.width)
    if not fused.shade(
        camera_backend, grid, v, flat["combined"], flat.get("normal"), data, background,
        workers, keys, layout=layout,
    ):  # fmt: skip
        return None
    rows, cols = slice(tile.y0, tile.y0 + tile.height), slice(tile.x0, tile.x0 + tile.width)
    return TileResult(tile, {key: image[rows, cols] for key, image in passes.items()}, True)


def sample_keys(hit, tile: Tile, frame_width: int, samples: int, sample: int) -> np.ndarray:
    """(K,) uint64 identities of sample ``sample`` of ``samples`` at the tile's pixels ``hit``
    (K,) (row-major indices within the tile): (global pixel index) × samples + sample, so light
    and AO samples never depend on the tile. uint64 throughout: numpy turns uint64 + int64 into
    float64, exact only below 2**53."""
    y, x = np.divmod(np.asarray(hit), tile.width)
    row, col = (y + tile.y0).astype(np.uint64), (x + tile.x0).astype(np.uint64)
    pixel = row * np.uint64(frame_width) + col
    return pixel * np.uint64(samples) + np.uint64(sample)


def scatter_columns(target, rows, values) -> None:
    """target[rows, :C] = values (K, C), one column at a time: numpy scatters (K, 3) rows,
    with a dtype cast, several times slower than three (K,) columns."""
    for c in range(values.shape[1]):
        target[rows, c] = values[:, c]


def hit_surface(backend, hits, hit, primitive):
    """The Surface (core.backends.protocol) of the hits ``hit`` (K,) (indices of rays that hit) on
    ``primitive`` (K,): the backend's ``surface_at`` of those primitives where it declares
    ``surface_by_primitive``, else its ``surface`` taken at them."""
    if backend.capabilities.surface_by_primitive:
        return backend.surface_at(primitive)
    surf = backend.surface(hits)
    return Surface(
        color=np.take(surf.color, hit, axis=0),
        pass_index=np.take(surf.pass_index, hit),
        object_id=np.take(surf.object_id, hit),
        scale=None if surf.scale is None else np.take(surf.scale, hit),
        material=None if surf.material is None else np.take(surf.material, hit),
    )


def facing_normals(normals, positions, grid) -> np.ndarray:
    """Normals (K, 3) at hit points (K, 3) of ``grid``'s rays, flipped to face the camera where a
    ray sees a surface from inside (camera in a sphere, or a sphere cut open by clip_start), as
    Cycles shades back faces."""
    if not (np.any(grid.origin_dx) or np.any(grid.origin_dy)):  # pinhole: d ∝ p - origin
        o = grid.origin  # column by column: (K, 3) x (3,) broadcasts are numpy's slow case
        back = sum(normals[:, k] * (positions[:, k] - o[k]) for k in range(3)) > 0
    else:  # orthographic: one direction (summed in the Lambert kernel's order)
        d = grid.direction
        back = sum(normals[:, k] * d[k] for k in range(3)) > 0
    if back.any():
        normals = normals.copy()
        normals[back] *= -1
    return normals


def view_directions(positions, grid) -> np.ndarray:
    """Unit directions (K, 3) from hit points (K, 3) of ``grid``'s rays back towards the
    camera: to its origin (pinhole) or against its one direction (orthographic)."""
    if not (np.any(grid.origin_dx) or np.any(grid.origin_dy)):
        return unit(np.asarray(grid.origin, np.float64) - positions)
    return np.broadcast_to(-unit(np.asarray(grid.direction, np.float64)[None]), positions.shape)


def unit(v) -> np.ndarray:
    """Rows of v (K, 3) scaled to unit length."""
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def facing_directions(normals, directions) -> np.ndarray:
    """Normals (K, 3) flipped to face rays of directions (K, 3) that see them from behind."""
    back = sum(normals[:, k] * directions[:, k] for k in range(3)) > 0
    if back.any():
        normals = normals.copy()
        normals[back] *= -1
    return normals


def lens_hits(backend, v: View, lens, origins, directions, t_min, t_max, workers):
    """Nearest hits of lens rays (N, 3): ``nearest``, told where its rays start (lens_near)."""
    near = lens_near(backend, v, lens)
    if near is not None:
        return backend.nearest(origins, directions, t_min, t_max, workers=workers, near=near)
    return backend.nearest(origins, directions, t_min, t_max, workers=workers)


def lens_near(backend, v: View, lens):
    """The hint (point, reach) that perspective lens rays all start within the aperture around
    the camera's position, for a backend that takes it; None otherwise."""
    if getattr(backend, "near_queries", False) and not v.ortho:
        return v.position, lens_reach(lens)
    return None


def camera_hits(backend, grid, v: View, workers):
    """Nearest hits of a camera grid (flattened row-major), clipped to the camera's range: the
    backend's ``nearest_grid`` where it declares ``camera_grid``, else ``nearest`` of its rays."""
    if backend.capabilities.camera_grid:
        return backend.nearest_grid(grid, v.clip_start, v.clip_end, workers=workers)
    o, d = grid.rays()
    n = len(o)
    return backend.nearest(o, d, np.full(n, v.clip_start), np.full(n, v.clip_end), workers=workers)


def scene_depth_range(scene: Scene, v: View) -> tuple[float, float]:
    """(near, far) depth of the scene's spheres and ellipsoids, within the clip range."""
    fwd = v.forward
    near, far = [], []
    s = scene.spheres
    if len(s):
        z = dot(s.centers - v.position, fwd)
        near.append(np.min(z - s.radii))
        far.append(np.max(z + s.radii))
    e = scene.ellipsoids
    if len(e):
        z = dot(e.matrices[:, :3, 3] - v.position, fwd)
        ext = np.linalg.norm(e.matrices[:, :3, :3], axis=(1, 2))
        near.append(np.min(z - ext))
        far.append(np.max(z + ext))
    if not near:
        return v.clip_start, min(v.clip_end, 1.0 + v.clip_start)
    lo = max(min(near), v.clip_start)
    hi = min(max(far), v.clip_end)
    return lo, max(hi, lo + 1e-9)
