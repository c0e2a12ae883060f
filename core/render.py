"""The render call: a core.scene.Scene → a core.frame.Frame, tile by tile.

``render(scene, settings=None, progress=None, cancel=None, workers=None, executor=None,
backend=None, on_tile=None, store=True) -> Frame | None``

* Tiles of ``settings.tile_size``² pixels are rendered independently by the top-level function
  ``render_tile`` (picklable, so process pools and Dask executors can run it) and written into the
  frame as they finish; at most 2 × workers tiles are in flight, so memory is the frame plus
  O(tiles in flight × tile pixels). ``on_tile`` + ``store=False`` drop the frame too: a 16k × 16k
  render then needs only the tiles in flight (the caller writes each tile out).
* ``workers``: threads over tiles (None: all cores, 1: in this thread). ``executor``: any
  ``concurrent.futures.Executor`` instead (e.g. ``dask.distributed.Client(...).get_executor()``);
  each task gets (scene, settings, tile, backend) — a backend that cannot be pickled only works
  with thread executors; backend None is rebuilt in the worker from the scene. Every task
  carries the whole scene (pickled per tile by process / Dask executors).
* The add-on's modal operator drives the same ``render_tile`` itself (``tiles`` + ``place``), so
  interactive and scripted renders are the same pixels.
* Pixels are identical for any worker count or executor: every sample is seeded by its global
  pixel index and the settings' seed, never by the tile or thread.
* ``progress(fraction)`` is called (in the caller's thread) after each finished tile, fraction in
  (0, 1]. ``cancel()`` is polled before each tile is handed out and after each finishes; when it
  returns True, no further tile starts, unstarted tiles are dropped and ``RenderCancelled`` is
  raised once running tiles return (a few tiles at most) — no partial frame escapes.
* ``backend``: anything with the Backend protocol (TEAM.md): ``nearest``, ``occluded``, optional
  ``nearest_grid`` (camera fast path) and ``surface`` (colours / pass index / id; without it hits
  are Blender's default grey). None: the analytic spheres + ellipsoids of the scene.
* Culling (analytic backend): the spheres are binned once per frame by their conservative screen
  rectangles (``tile_spheres``), so each tile's camera rays meet only its candidates, and each
  tile's shadow rays only the spheres in the capsule towards the light (core.shading); the
  intersection code itself is core.intersect / core.bundle. Culling changes no pixel (tested).
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import FIRST_COMPLETED, Executor, ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np

from .analytic import AnalyticBackend, Surface, default_surface
from .camera import View, ray_grid, screen_bounds, view
from .frame import BACKGROUND_DEPTH, Frame
from .lights import is_delta
from .parallel import default_workers
from .products import dot
from .sampling import filter_offsets, filter_support
from .scene import RenderSettings, Scene
from .shading import direct_lighting, false_color, shadow_ball


class RenderCancelled(Exception):
    """Raised by ``render`` when ``cancel()`` returned True; the frame is discarded."""


@dataclass(frozen=True)
class Tile:
    """The pixel block [x0, x0 + width) × [y0, y0 + height), y from the top."""

    x0: int
    y0: int
    width: int
    height: int


@dataclass
class TileResult:
    """A rendered tile: arrays shaped like the Frame's passes, cropped to the tile; None for the
    passes that settings.passes leaves out."""

    tile: Tile
    combined: np.ndarray
    depth: np.ndarray | None
    normal: np.ndarray | None
    index_ob: np.ndarray | None
    sphere_id: np.ndarray | None


def tiles(width: int, height: int, size: int) -> list[Tile]:
    """Row-major tiles of at most size × size covering the frame."""
    return [
        Tile(x, y, min(size, width - x), min(size, height - y))
        for y in range(0, height, size)
        for x in range(0, width, size)
    ]


def render(
    scene: Scene,
    settings: RenderSettings | None = None,
    progress=None,
    cancel=None,
    workers=None,
    executor: Executor | None = None,
    backend=None,
    on_tile=None,
    store: bool = True,
) -> Frame | None:
    """Render ``scene`` (see the module docstring). Raises RenderCancelled, or ValueError for bad
    arguments. on_tile(TileResult), if given, is called in the caller's thread with every finished
    tile (e.g. to fill a Blender Render Result tile by tile); store=False keeps no frame (returns
    None), so memory is only the tiles in flight, whatever the resolution."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene: expected a core.scene.Scene; got {type(scene).__name__}")
    settings = RenderSettings() if settings is None else settings
    if not isinstance(settings, RenderSettings):
        raise ValueError(f"settings: expected a RenderSettings; got {type(settings).__name__}")
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError("executor: expected a concurrent.futures.Executor")
    if not store and on_tile is None:
        raise ValueError("store=False needs on_tile (otherwise nothing is kept)")
    v = view(scene.camera)
    # every pixel of the frame is written by its tile (no partial frame is ever returned)
    frame = Frame.allocate(v.width, v.height, settings.passes, filled=False) if store else None
    jobs = deque(tiles(v.width, v.height, settings.tile_size))
    total = len(jobs)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    cancelled = (lambda: False) if cancel is None else cancel
    done = 0
    analytic = backend is None or isinstance(backend, AnalyticBackend)
    culled = tile_spheres(scene, settings, list(jobs)) if analytic else None
    jobs = deque(zip(jobs, culled if culled is not None else [None] * total, strict=True))

    def deliver(result: TileResult) -> None:
        nonlocal done
        if frame is not None:
            place(frame, result)
        if on_tile is not None:
            on_tile(result)
        done += 1
        if progress is not None:
            progress(done / total)

    if executor is None and workers == 1:
        local = AnalyticBackend.from_scene(scene) if backend is None else backend
        prepare_backend(local, scene, settings, v, 1)
        while jobs:
            if cancelled():
                raise RenderCancelled("render cancelled")
            tile, spheres = jobs.popleft()
            deliver(render_tile(scene, settings, tile, local, 1, spheres))
        return frame

    own_pool = executor is None
    pool = ThreadPoolExecutor(max_workers=workers) if own_pool else executor
    if backend is None and own_pool:
        backend = AnalyticBackend.from_scene(scene)  # threads share one
    if own_pool:
        prepare_backend(backend, scene, settings, v, workers)
    window = 2 * workers if own_pool else max(2 * workers, 8)
    running = set()
    stop = False
    try:
        while jobs or running:
            while jobs and len(running) < window and not stop:
                if cancelled():
                    stop = True
                    break
                tile, spheres = jobs.popleft()
                running.add(pool.submit(render_tile, scene, settings, tile, backend, 1, spheres))
            if stop:
                jobs.clear()
                if not running:
                    break
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                result = future.result()
                if not stop:
                    deliver(result)
            if not stop and cancelled():
                stop = True
    finally:
        for future in running:
            future.cancel()
        if own_pool:
            pool.shutdown(wait=True, cancel_futures=True)
    if stop:
        raise RenderCancelled("render cancelled")
    return frame


def prepare_backend(backend, scene: Scene, settings: RenderSettings, v: View, workers) -> None:
    """Let an analytic backend build what every tile will share (its kept cube maps: the
    camera's, and those of the point, spot and area lights, whose shadow rays are traced from
    the light: core.shading.shadow_ball)."""
    if not isinstance(backend, AnalyticBackend):
        return
    lights = []
    if settings.shadows and settings.shading == "SHADED":
        lights = [
            ball
            for light in scene.lights
            if light.cast_shadow and (ball := shadow_ball(light)) is not None
        ]
    eye = ray_grid(v, 0, 0, 1, 1).origin
    backend.prepare_frame(eye, not v.ortho, lights, workers)


def place(frame: Frame, r: TileResult) -> None:
    """Copy a tile's passes into the frame."""
    t = r.tile
    rows, cols = slice(t.y0, t.y0 + t.height), slice(t.x0, t.x0 + t.width)
    frame.combined[rows, cols] = r.combined
    for name in ("depth", "normal", "index_ob", "sphere_id"):
        target = getattr(frame, name)
        if target is not None and getattr(r, name) is not None:
            target[rows, cols] = getattr(r, name)


def tile_spheres(scene: Scene, settings: RenderSettings, tile_list: list[Tile]):
    """Per tile (as listed by ``tiles``), the sorted indices of the spheres whose silhouette may
    reach the tile's camera rays (conservative screen rectangles, core.camera.screen_bounds,
    widened by the pixel filter); None when that would not pay (pathologically many pairs)."""
    from .binning import bin_boxes, cell_range

    v = view(scene.camera)
    size = settings.tile_size
    s = scene.spheres
    ntx, nty = -(-v.width // size), -(-v.height // size)
    if len(s) == 0:
        return [np.zeros(0, np.int64)] * len(tile_list)
    x0, x1, y0, y1, everywhere, hidden = screen_bounds(v, s.centers, s.radii)
    # the farthest sub-pixel sample offset of the pixel filter, and then some
    margin = filter_support(settings.filter_type, settings.filter_width) + 1.0
    with np.errstate(invalid="ignore"):
        keep = ~hidden & ~everywhere & (x1 >= -margin) & (x0 <= v.width + margin)
        keep &= (y1 >= -margin) & (y0 <= v.height + margin)
    idx = np.flatnonzero(keep)
    tx0, tx1, _ = cell_range(x0[idx] - margin, x1[idx] + margin, 0.0, size, ntx)
    ty0, ty1, _ = cell_range(y0[idx] - margin, y1[idx] + margin, 0.0, size, nty)
    binned = bin_boxes(idx, (tx0, ty0), (tx1, ty1), (ntx, nty), max_pairs=8 * len(s) + (1 << 22))
    if binned is None:
        return None
    members, starts = binned
    always = np.flatnonzero(everywhere)
    result = []
    for t in tile_list:
        k = (t.y0 // size) * ntx + t.x0 // size
        own = members[starts[k] : starts[k + 1]]
        result.append(np.union1d(own, always) if len(always) else own)
    return result


def render_tile(
    scene: Scene, settings: RenderSettings, tile: Tile, backend=None, workers=1, spheres=None
):
    """Render one tile (a top-level function, so executors can pickle it) → TileResult.
    spheres: the tile's candidate sphere indices (``tile_spheres``) for camera-ray culling with an
    analytic backend; None traces all."""
    backend = AnalyticBackend.from_scene(scene) if backend is None else backend
    camera_backend = backend
    if spheres is not None and callable(getattr(backend, "restricted", None)):
        camera_backend = backend.restricted(spheres)
    v = view(scene.camera)
    w, h = tile.width, tile.height
    n = w * h
    offsets = filter_offsets(
        settings.samples, settings.filter_type, settings.filter_width, settings.seed
    )
    k = len(offsets)
    world = scene.world.color * scene.world.strength
    transparent = scene.world.film_transparent
    combined = np.empty((n, 4), dtype=np.float32)
    want_normal = "normal" in settings.passes
    if k == 1:  # one sample: colours and normals go straight into the float32 passes
        for c, value in enumerate((0.0,) * 4 if transparent else (*world, 1.0)):
            combined[:, c] = value  # column fills: numpy broadcasts rows of 3 slowly
        normal = np.zeros((n, 3), np.float32) if want_normal else None
    else:  # sums over the samples, averaged at the end
        rgb = np.zeros((n, 3))
        covered = np.zeros(n)  # samples that hit something
        normal = np.zeros((n, 3)) if want_normal else None
    wanted = settings.passes  # only these are computed (F12 renders Combined alone by default)
    depth = np.full(n, BACKGROUND_DEPTH, dtype=np.float32) if "depth" in wanted else None
    index_ob = np.zeros(n, dtype=np.float32) if "index_ob" in wanted else None
    sphere_id = np.full(n, -1, dtype=np.int32) if "sphere_id" in wanted else None
    depth_range = scene_depth_range(scene, v) if settings.shading == "DEPTH" else None
    for s, offset in enumerate(offsets):
        grid = ray_grid(v, tile.x0, tile.y0, w, h, offset)
        hits = camera_hits(camera_backend, grid, v, workers)
        hit, position, nrm = hits.at_hits()
        if len(hit) == 0:
            continue
        receivers = np.take(hits.primitive, hit)  # the primitive under each hit
        surf = hit_surface(backend, hits, hit, receivers)
        nrm = facing_normals(nrm, position, grid)
        if settings.shading == "SHADED":
            keys = None  # seeds of the samples of lights with extent and of AO, if any
            if settings.ambient_occlusion or not all(is_delta(li) for li in scene.lights):
                y, x = np.divmod(hit, w)
                pixel = (y + tile.y0).astype(np.uint64) * np.uint64(v.width) + (x + tile.x0)
                keys = pixel * np.uint64(k) + np.uint64(s)  # a sample's identity, not its tile's
            if surf.scale is not None:
                scale = surf.scale
            else:
                scale = np.linalg.norm(position, axis=1)
            color = direct_lighting(
                backend, scene, settings, position, nrm, surf.color, scale, keys, workers, receivers
            )
        else:
            color = false_color(settings.shading, nrm, hits.t[hit], surf.object_id, depth_range)
        if s == 0:  # data passes from the first sample, as Cycles
            if depth is not None:
                depth[hit] = np.take(hits.t, hit)
            if index_ob is not None:
                index_ob[hit] = surf.pass_index
            if sphere_id is not None:
                sphere_id[hit] = surf.object_id
        if k == 1:
            scatter_columns(combined, hit, color)
            if transparent:
                combined[hit, 3] = 1.0
            if normal is not None:
                scatter_columns(normal, hit, nrm)
        elif s == 0:  # the accumulators are still zero
            scatter_columns(rgb, hit, color)
            covered[hit] = 1.0
            if normal is not None:
                scatter_columns(normal, hit, nrm)
        else:
            rgb[hit] += color
            covered[hit] += 1.0
            if normal is not None:
                normal[hit] += nrm
    if k > 1:
        if transparent:
            combined[:, :3] = rgb / k
            combined[:, 3] = covered / k
        else:
            combined[:, :3] = (rgb + (k - covered)[:, None] * world) / k
            combined[:, 3] = 1.0
        if normal is not None:
            normal = (normal / k).astype(np.float32)
    return TileResult(
        tile=tile,
        combined=combined.reshape(h, w, 4),
        depth=None if depth is None else depth.reshape(h, w),
        normal=None if normal is None else normal.reshape(h, w, 3),
        index_ob=None if index_ob is None else index_ob.reshape(h, w),
        sphere_id=None if sphere_id is None else sphere_id.reshape(h, w),
    )


def scatter_columns(target, rows, values) -> None:
    """target[rows, :C] = values (K, C), one column at a time: numpy scatters (K, 3) rows,
    with a dtype cast, several times slower than three (K,) columns."""
    for c in range(values.shape[1]):
        target[rows, c] = values[:, c]


def hit_surface(backend, hits, hit, primitive):
    """The Surface (core.analytic) of the hits ``hit`` (K,) (indices of rays that hit) on
    ``primitive`` (K,): the backend's ``surface_at`` of those primitives where it has one, else
    its ``surface`` (or the default grey) taken at them."""
    if hasattr(backend, "surface_at"):
        return backend.surface_at(primitive)
    surf = backend.surface(hits) if hasattr(backend, "surface") else default_surface(hits)
    return Surface(
        color=np.take(surf.color, hit, axis=0),
        pass_index=np.take(surf.pass_index, hit),
        object_id=np.take(surf.object_id, hit),
        scale=None if surf.scale is None else np.take(surf.scale, hit),
    )


def facing_normals(normals, positions, grid) -> np.ndarray:
    """Normals (K, 3) at hit points (K, 3) of ``grid``'s rays, flipped to face the camera where a
    ray sees a surface from inside (camera in a sphere, or a sphere cut open by clip_start), as
    Cycles shades back faces."""
    if not (np.any(grid.origin_dx) or np.any(grid.origin_dy)):  # pinhole: d ∝ p - origin
        o = grid.origin  # column by column: (K, 3) x (3,) broadcasts are numpy's slow case
        back = sum(normals[:, k] * (positions[:, k] - o[k]) for k in range(3)) > 0
    else:  # orthographic: one direction
        back = dot(normals, grid.direction) > 0
    if back.any():
        normals = normals.copy()
        normals[back] *= -1
    return normals


def camera_hits(backend, grid, v: View, workers):
    """Nearest hits of a camera grid (flattened row-major), clipped to the camera's range."""
    if hasattr(backend, "nearest_grid"):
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
