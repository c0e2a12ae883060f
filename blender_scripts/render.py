"""Render a Blender scene (or the demo) with Analytic Spheres, headless, into image files.

    python blender_scripts/render.py [scene.blend] -o out.png [options]          (PyPI bpy)
    blender -b [scene.blend] -P blender_scripts/render.py -- -o out.png [options]

The job: open the .blend (or build the demo scene), extract the spheres with the add-on's
``extract`` (the same code the add-on runs), render with ``core.render`` through the analytic
backend (``--backend mesh``: the spheres as Blender UV-sphere meshes of each object's own
segments × rings, or ``--tessellation SxR``, through embreex; ``--backend compare``: both plus
the comparison files of compare.py next to the output). With embreex installed, mesh objects
that are not spheres (a ground plane) are traced too (hybrid). Then save through Blender's own
image output: ``.png`` / ``.jpg`` get the scene's view transform like an F12 render, ``.exr`` stays
linear; with ``--passes depth,normal,index`` a ``.exr`` becomes a multilayer EXR holding
Combined, Depth, Normal and IndexOB under Blender's pass names, written by
``render.render(write_still=True)``.
``--frames 1:3`` renders each frame of the range (output name: ``#`` runs become the frame
number, as in Blender; without ``#`` the number is appended), the way a farm splits an animation.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import sys
import threading
import time
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script: make `blender_scripts` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blender_scripts import cli  # noqa: E402

PROG = "render.py"


# --------------------------------------------------------------------------------------------
# The Blender scene


def load_blender_scene(args, *, animate_demo: bool = False):
    """The bpy scene to render: ``args.blend``, the file Blender was started with, or the demo.

    Applies --resolution / --percentage. Raises ScriptError for a missing / non-.blend file and
    for a scene without a camera. Returns (scene, description).
    """
    import bpy

    if getattr(args, "blend", None) is not None:
        path = cli.check_blend_path(args.blend)
        try:
            bpy.ops.wm.open_mainfile(filepath=str(path.resolve()))
        except RuntimeError as error:
            raise cli.ScriptError(f"Blender could not open {path}: {cli.one_line(error)}") from None
        source = str(path)
    elif cli.in_blender_binary() and bpy.data.filepath:
        source = bpy.data.filepath
    else:
        from blender_scripts.demo_scene import build_demo_scene

        build_demo_scene(seed=args.seed, animate=animate_demo)
        source = f"demo scene (seed {args.seed})"
    scene = bpy.context.scene
    if args.resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
    if args.percentage is not None:
        scene.render.resolution_percentage = args.percentage
    if scene.camera is None:
        raise cli.ScriptError(f"scene '{scene.name}' has no camera (set one: Scene ▸ Camera)")
    return scene, source


def render_size(scene) -> tuple[int, int]:
    """(width, height) in px as Blender renders it (resolution × percentage)."""
    r = scene.render
    pct = r.resolution_percentage
    return max(1, r.resolution_x * pct // 100), max(1, r.resolution_y * pct // 100)


def frames_to_render(scene, args) -> list[int]:
    """--frame N, --frames A:B, else the scene's current frame."""
    if getattr(args, "frames", None) is not None:
        return list(range(args.frames[0], args.frames[1] + 1))
    if getattr(args, "frame", None) is not None:
        return [args.frame]
    return [scene.frame_current]


def frame_path(output: Path, frame: int, many: bool) -> Path:
    """Blender's rule: a run of ``#`` becomes the zero-padded frame number; a frame number is
    appended (``name_0001.png``) when rendering several frames into a name without ``#``."""
    name = output.name
    if "#" in name:
        numbered = re.sub(r"#+", lambda m: f"{frame:0{len(m.group())}d}", name, count=1)
        return output.with_name(numbered)
    if many:
        return output.with_name(f"{output.stem}_{frame:04d}{output.suffix}")
    return output


# --------------------------------------------------------------------------------------------
# Extraction and rendering (the project's code, loaded by cli.load_project)


@dataclass
class Extracted:
    """What extraction found: the core scene, the primitive count, skipped object names, time.

    details: "extraction" (the add-on's Extraction), "tessellation" ((segments, rings) per
    primitive, 0 where unknown), "other_backend" (a core.mesh.MeshBackend of the mesh objects
    that are not analytic, for hybrid renders; absent without them or without embreex).
    """

    scene: object
    spheres: int = 0
    skipped: list = field(default_factory=list)
    seconds: float = 0.0
    details: dict = field(default_factory=dict)


def extract(
    project, bpy_scene, *, with_meshes: bool = False, hybrid: bool = False, real_meshes=False
) -> Extracted:
    """The add-on's extraction (``extract.extract``) of the scene's RENDER depsgraph, as Cycles'
    F12 sees it: objects hidden only in the viewport are there, objects hidden in renders not.

    The render depsgraph only exists inside a RenderEngine.render call, so a minimal engine runs
    the extraction (and reads every mesh it needs into arrays) there, through
    ``bpy.ops.render.render``. Uses the scene's detection tolerance. Its ExtractionError (a
    ValueError: no camera, no spheres) becomes the script's error line.
    with_meshes: also find each primitive's UV-sphere tessellation (compare.tessellation_of).
    real_meshes: also read the analytic objects' own triangles into the add-on's Mesh backend
    (``details["mesh_backend"]``; a ValueError line without embreex / mesh spheres).
    hybrid: also trace the mesh objects that are not analytic (the add-on's
    ``hybrid.other_mesh_backend`` of ``Extraction.others()``, embreex; built inside the render).
    """
    if not hasattr(project, "extract"):
        raise cli.ScriptError(
            f"this build of the add-on has no extract module ({project.__file__})"
        )
    tolerance = cli.scene_tolerance(bpy_scene)
    hybrid_module = importlib.import_module(f"{project.__name__}.hybrid") if hybrid else None
    mesh_module = importlib.import_module(f"{project.__name__}.mesh_backend")

    def run(depsgraph):
        result = project.extract.extract(depsgraph, tolerance)
        details = {"extraction": result}
        if with_meshes:
            from blender_scripts import compare

            details["tessellation"] = compare.tessellation_of(result)
        if real_meshes:
            details["mesh_backend"] = mesh_module.mesh_backend(result)
        if hybrid and result.others() and project.core.mesh.embreex_available():
            details["other_backend"] = hybrid_module.other_mesh_backend(result)
        return result, details

    result, details = in_render_depsgraph(bpy_scene, run)
    return Extracted(
        scene=result.scene,
        spheres=result.primitive_count,
        skipped=list(result.skipped),
        seconds=result.seconds,
        details=details,
    )


def _depsgraph_engine(call: dict):
    """A RenderEngine whose render(depsgraph) runs ``call["fn"](depsgraph)`` once and keeps its
    result (or exception) in ``call``; it draws nothing."""
    import bpy

    class RenderDepsgraph(bpy.types.RenderEngine):
        bl_idname = "ANALYTIC_SPHERES_SCRIPT_EXTRACT"  # <= 31 chars (RE_MAXNAME)
        bl_label = "Analytic Spheres (script extraction)"

        bl_use_postprocess = False

        def render(self, depsgraph):
            if "result" in call or "error" in call:
                return
            try:
                call["result"] = call["fn"](depsgraph)
            except Exception as error:  # re-raised in the script, outside Blender's render
                call["error"] = error

    return RenderDepsgraph


def in_render_depsgraph(scene, fn):
    """``fn(depsgraph)`` on the scene's render depsgraph of its current frame and active view
    layer (evaluated objects live only during the call: read what is needed into arrays)."""
    import bpy

    call = {"fn": fn}
    engine_class = _depsgraph_engine(call)
    bpy.utils.register_class(engine_class)
    saved = scene.render.engine
    view_layer = bpy.context.view_layer or scene.view_layers[0]
    try:
        scene.render.engine = engine_class.bl_idname
        if scene.render.engine != engine_class.bl_idname:
            raise cli.ScriptError("Blender refused the scripts' extraction engine")
        bpy.ops.render.render(scene=scene.name, layer=view_layer.name)
    finally:
        scene.render.engine = saved
        bpy.utils.unregister_class(engine_class)
    if "error" in call:
        raise call["error"]
    if "result" not in call:
        raise cli.ScriptError(f"Blender did not render scene '{scene.name}' (no view layer?)")
    return call["result"]


def render_settings(project, args, bpy_scene):
    """core.scene.RenderSettings as the add-on's engine makes them: the add-on's one settings
    function (``settings_from_scene``: the scene's Analytic Spheres settings saved in
    the .blend when the add-on registered them, Cycles' pixel filter and the seed of the scene's
    current frame) with the script's --samples and passes. Call it after ``frame_set``: an
    animated seed changes with the frame."""
    import dataclasses

    passes = tuple(FRAME_ATTRIBUTES[p] for p in getattr(args, "passes", ["combined"]))
    render_settings = importlib.import_module(f"{project.__name__}.render_settings")
    settings = render_settings.settings_from_scene(bpy_scene, passes=passes)
    return dataclasses.replace(settings, samples=args.samples)


def make_backend(project, extracted: Extracted, kind: str, tessellation=None):
    """The backend for --backend analytic / mesh (mesh: one clear line without embreex).

    analytic: exact spheres; mesh: the analytic objects' own triangles as the add-on's Mesh
    backend traces them (``mesh_backend.mesh_backend``, read by :func:`extract` with
    ``real_meshes``), or, with ``tessellation`` (SxR), every sphere as that UV sphere
    (compare.build_backends). Both with the scene's other meshes (hybrid) when extraction read
    them (embreex installed).
    """
    core = project.core
    if kind == "mesh" and (tessellation is not None or "mesh_backend" not in extracted.details):
        from blender_scripts import compare

        return compare.build_backends(project, extracted, tessellation).mesh
    if kind == "mesh":
        primary = extracted.details["mesh_backend"]
    else:
        primary = core.analytic.AnalyticBackend.from_scene(extracted.scene)
    others = extracted.details.get("other_backend")
    return primary if others is None else core.combined.CombinedBackend(primary, others)


def render_frame(project, extracted: Extracted, settings, backend, args, label: str):
    """core.render of the extracted scene through ``backend``: (Frame, seconds).

    With ``args.dask`` (a scheduler address, or ``local:N`` for a local cluster of N worker
    processes) the tiles go to Dask workers through ``client.get_executor()``; the analytic
    backend is rebuilt there from the pickled scene (embreex scenes cannot be pickled).
    """
    progress = cli.Progress(label, quiet=args.quiet)
    address = getattr(args, "dask", None)
    start = time.perf_counter()
    if address is None:
        frame = project.core.render(
            extracted.scene, settings, progress=progress, workers=args.workers, backend=backend
        )
        return frame, time.perf_counter() - start
    if not isinstance(backend, project.core.analytic.AnalyticBackend):
        raise cli.ScriptError(
            "--dask renders the analytic backend only (embreex cannot be pickled)"
        )
    timeout = getattr(args, "dask_timeout", DASK_TIMEOUT)
    with dask_executor(address, args.workers) as executor:
        start = time.perf_counter()
        bounded = BoundedExecutor(executor, timeout)
        try:
            frame = project.core.render(
                extracted.scene, settings, progress=progress, executor=bounded
            )
        except DaskStalled as error:
            raise cli.ScriptError(str(error)) from None
        except Exception as error:  # a worker's failure (unpickling, import): one line
            raise cli.ScriptError(
                f"a Dask worker failed to render a tile: {type(error).__name__}: "
                f"{cli.one_line(error)}"
            ) from None
        finally:
            bounded.close()
    return frame, time.perf_counter() - start


#: Seconds --dask waits for the next tile before giving up (a worker that died or hangs).
DASK_TIMEOUT = 120.0


class DaskStalled(Exception):
    """No tile came back from the Dask workers within the timeout."""


class BoundedExecutor(Executor):
    """An executor wrapping another one so that waiting on its futures ends: when no task has
    finished for ``timeout`` seconds, every pending future fails with DaskStalled (a dead or
    hanging worker would otherwise keep ``concurrent.futures.wait`` blocked forever)."""

    def __init__(self, inner, timeout: float):
        self.inner = inner
        self.timeout = float(timeout)
        self.pending: set = set()
        self.lock = threading.RLock()  # cancelling inner may call _finish at once
        self.last = time.monotonic()
        self.closed = threading.Event()
        self.watchdog = threading.Thread(target=self._watch, daemon=True)
        self.watchdog.start()

    def submit(self, fn, /, *args, **kwargs):
        inner = self.inner.submit(fn, *args, **kwargs)
        outer = _LinkedFuture(inner)
        with self.lock:
            self.pending.add(outer)
            self.last = time.monotonic() if len(self.pending) == 1 else self.last
        inner.add_done_callback(lambda done: self._finish(outer, done))
        return outer

    def _finish(self, outer, inner) -> None:
        with self.lock:
            self.pending.discard(outer)
            self.last = time.monotonic()
            if outer.done():
                return
            if inner.cancelled():
                outer.cancel()
            elif inner.exception() is not None:
                outer.set_exception(inner.exception())
            else:
                outer.set_result(inner.result())

    def _watch(self) -> None:
        while not self.closed.wait(min(1.0, self.timeout / 4)):
            with self.lock:
                if not self.pending or time.monotonic() - self.last < self.timeout:
                    continue
                stalled, self.pending = self.pending, set()
            error = DaskStalled(
                f"no tile came back from the Dask workers in {self.timeout:g} s "
                "(a worker died or cannot load the scene; see the worker logs)"
            )
            for outer in stalled:
                with contextlib.suppress(Exception):
                    outer.set_exception(error)
                    outer.inner.cancel()

    def close(self) -> None:
        self.closed.set()

    def shutdown(self, wait=True, *, cancel_futures=False):
        self.close()


class _LinkedFuture(Future):
    """A future settled from ``inner``; cancelling it cancels ``inner``."""

    def __init__(self, inner):
        super().__init__()
        self.inner = inner

    def cancel(self) -> bool:
        self.inner.cancel()
        return super().cancel()


@contextlib.contextmanager
def dask_executor(address: str, workers: int | None):
    """A concurrent.futures executor on a Dask cluster: ``local:N`` starts a LocalCluster of N
    processes here, anything else is a scheduler address (``tcp://host:8786``)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise cli.ScriptError("--dask needs dask: pip install 'dask[distributed]'") from None
    cluster = None
    if address.startswith("local:"):
        try:
            n = int(address.split(":", 1)[1])
        except ValueError:
            raise cli.ScriptError(f"--dask local:N needs a number; got {address!r}") from None
        if n < 1:
            raise cli.ScriptError(f"--dask local:N needs at least 1 worker; got {address!r}")
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, dashboard_address=None)
        except Exception as error:
            raise cli.ScriptError(
                f"cannot start a local Dask cluster: {cli.one_line(error)}"
            ) from None
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=10)
        except OSError as error:
            raise cli.ScriptError(f"cannot reach the Dask scheduler {address}: {error}") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --------------------------------------------------------------------------------------------
# Saving through Blender's image output


#: cli pass keys -> core.frame.Frame attributes / core.scene.RenderSettings.passes names.
FRAME_ATTRIBUTES = {
    "combined": "combined",
    "depth": "depth",
    "normal": "normal",
    "index": "index_ob",
}


def frame_passes(frame) -> dict[str, np.ndarray]:
    """A core Frame's passes: {key of cli.PASS_NAMES: (H, W, C) float32, rows top-first}."""
    out = {}
    for key, attr in FRAME_ATTRIBUTES.items():
        image = getattr(frame, attr, None)
        if image is not None:
            image = np.asarray(image, np.float32)
            out[key] = image[..., None] if image.ndim == 2 else image
    return out


def _set_format(scene, path: Path, multilayer: bool) -> None:
    settings = scene.render.image_settings
    fmt = cli.IMAGE_FORMATS[path.suffix.lower()]
    if multilayer:
        if hasattr(settings, "media_type"):  # Blender 5.0
            settings.media_type = "MULTI_LAYER_IMAGE"
        settings.file_format = "OPEN_EXR_MULTILAYER"
    else:
        if hasattr(settings, "media_type"):
            settings.media_type = "IMAGE"
        settings.file_format = fmt
    if fmt == "OPEN_EXR":
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
        settings.color_mode = "RGBA"
    elif fmt == "PNG":
        settings.color_depth = "8"
        settings.color_mode = "RGBA"
    else:
        settings.color_mode = "RGB"


def save_rgba(rgba, path: Path, scene) -> None:
    """Save a linear RGBA (H, W, 4) float image (rows top-first) with Blender's render output.

    Image.save_render applies the scene's view transform for PNG / JPEG (as an F12 render saved
    from Blender) and keeps EXR linear. Atomic: a temporary file, then os.replace.
    """
    import bpy

    rgba = np.asarray(rgba, dtype=np.float32)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new(
        f"Analytic Spheres {path.stem}", w, h, alpha=True, float_buffer=True
    )
    try:
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
        _set_format(scene, path, multilayer=False)
        with cli.atomic_output(path) as temp:
            image.save_render(str(temp), scene=scene)
    finally:
        bpy.data.images.remove(image)


def save_display_rgba(rgba, path: Path) -> None:
    """Save an RGBA (H, W, 4) image whose values are already display (sRGB) values in [0, 1]
    (heatmaps, legends) as an 8-bit PNG through Blender's image saving, unchanged."""
    import bpy

    rgba = np.clip(np.asarray(rgba, dtype=np.float32), 0.0, 1.0)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new(f"Analytic Spheres {path.stem}", w, h, alpha=True)
    try:
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
        image.file_format = "PNG"
        with cli.atomic_output(path) as temp:
            image.filepath_raw = str(temp)
            image.save()
    finally:
        bpy.data.images.remove(image)


_pending: dict = {}  # passes the writer engine copies into its Render Result
_pending_region: dict = {}  # "region": the render border (None: full frame); "error"


def _writer_engine():
    """A minimal RenderEngine that copies an already rendered Frame into Blender's Render Result,
    so ``render.render(write_still=True)`` writes it as a multilayer EXR with standard passes."""
    import bpy

    class FrameWriter(bpy.types.RenderEngine):
        bl_idname = "ANALYTIC_SPHERES_SCRIPT_WRITER"
        bl_label = "Analytic Spheres (script output)"

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)

        def update_render_passes(self, scene=None, renderlayer=None):
            self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
            for key, (channels, chan_id, kind) in _PASS_LAYOUT.items():
                if key in _pending:
                    name = cli.pass_name(key)
                    self.register_pass(scene, renderlayer, name, channels, chan_id, kind)

        def render(self, depsgraph):
            scene = depsgraph.scene
            region = _pending_region.get("region")
            w, h = render_size(scene) if region is None else region[2:]
            result = self.begin_result(0, 0, w, h, layer=depsgraph.view_layer.name)
            if (result.resolution_x, result.resolution_y) != (w, h):
                self.end_result(result, cancel=True)
                _pending_region["error"] = (
                    f"Blender's render result is {result.resolution_x}x{result.resolution_y}, "
                    f"the frame {w}x{h}"
                )
                return
            layer = result.layers[0]
            for key, image in _pending.items():
                target = layer.passes.find_by_name(cli.pass_name(key), "")
                if target is None:
                    continue
                data = np.asarray(image, np.float32).reshape(h, w, -1)[::-1]
                target.rect.foreach_set(np.ascontiguousarray(data).ravel())
            self.end_result(result)

    return FrameWriter


_PASS_LAYOUT = {
    "depth": (1, "Z", "VALUE"),
    "normal": (3, "XYZ", "VECTOR"),
    "index": (1, "X", "VALUE"),
}


def save_multilayer(passes: dict[str, np.ndarray], path: Path, scene, region=None) -> None:
    """Write Combined + the other passes into a multilayer EXR via render.render(write_still).
    region: the render border the passes cover (border_region), None for the full frame."""
    import bpy

    engine_class = _writer_engine()
    bpy.utils.register_class(engine_class)
    view_layer = scene.view_layers[0] if not bpy.context.view_layer else bpy.context.view_layer
    saved = (scene.render.engine, scene.render.filepath, scene.render.use_file_extension)
    uses = (view_layer.use_pass_z, view_layer.use_pass_normal, view_layer.use_pass_object_index)
    _pending.clear()
    _pending.update(passes)
    _pending_region.clear()
    _pending_region["region"] = region
    try:
        view_layer.use_pass_z = "depth" in passes
        view_layer.use_pass_normal = "normal" in passes
        view_layer.use_pass_object_index = "index" in passes
        scene.render.engine = engine_class.bl_idname
        _set_format(scene, path, multilayer=True)
        scene.render.use_file_extension = False
        with cli.atomic_output(path) as temp:
            scene.render.filepath = str(temp)
            bpy.ops.render.render(write_still=True, scene=scene.name)
            if "error" in _pending_region:
                raise cli.ScriptError(f"cannot write {path}: {_pending_region['error']}")
    finally:
        scene.render.engine, scene.render.filepath, scene.render.use_file_extension = saved
        (view_layer.use_pass_z, view_layer.use_pass_normal, view_layer.use_pass_object_index) = uses
        _pending.clear()
        _pending_region.clear()
        bpy.utils.unregister_class(engine_class)


#: What Blender leaves outside a render border (no crop): transparent black, Cycles' background
#: depth 1e10, zero normal and index.
OUTSIDE_BORDER = {"combined": 0.0, "depth": 1e10, "normal": 0.0, "index": 0.0}


def border_region(scene) -> tuple[int, int, int, int] | None:
    """(x0, y0, width, height) in px, rows from the top, of the scene's render border as Blender
    rounds it (the add-on engine's ``border_region``), or None without one."""
    render = scene.render
    if not render.use_border:
        return None
    width, height = render_size(scene)
    x0, x1 = int(render.border_min_x * width), int(render.border_max_x * width)
    y0, y1 = int(render.border_min_y * height), int(render.border_max_y * height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, height - y1, x1 - x0, y1 - y0


def apply_border(images: dict[str, np.ndarray], region, crop: bool) -> dict[str, np.ndarray]:
    """Blender's render border on full-frame passes {key: (H, W, C)}: with ``crop`` the border's
    pixels only, without it the full frame with the outside set to OUTSIDE_BORDER."""
    if region is None:
        return images
    x0, y0, w, h = region
    out = {}
    for key, image in images.items():
        inside = image[y0 : y0 + h, x0 : x0 + w]
        if crop:
            out[key] = np.ascontiguousarray(inside)
        else:
            full = np.full_like(image, OUTSIDE_BORDER.get(key, 0.0))
            full[y0 : y0 + h, x0 : x0 + w] = inside
            out[key] = full
    return out


def save_frame(frame, path: Path, scene, passes: list[str]) -> None:
    """Save a rendered Frame: Combined alone, or a multilayer EXR with the requested passes.
    A render border is applied as Blender does (see :func:`apply_border`)."""
    images = frame_passes(frame)
    region = border_region(scene)
    if passes == ["combined"]:
        combined = apply_border(images, region, scene.render.use_crop_to_border)["combined"]
        save_rgba(combined, path, scene)
        return
    missing = [cli.PASS_NAMES[p] for p in passes if p not in images]
    if missing:
        raise cli.ScriptError(f"the renderer gave no {', '.join(missing)} pass")
    # Blender's Render Result covers the border only; Blender itself crops or pads when saving.
    chosen = apply_border({p: images[p] for p in passes}, region, crop=True)
    save_multilayer(chosen, path, scene, region)


# --------------------------------------------------------------------------------------------
# The command


def make_parser():
    parser = cli.make_parser(
        PROG, "Render a scene's spheres exactly (Analytic Spheres) and save the image."
    )
    parser.add_argument(
        "-o", "--output", type=Path, required=True, help="image to write: .png, .exr or .jpg"
    )
    parser.add_argument(
        "--passes",
        type=cli.pass_list,
        default=["combined"],
        help="extra passes for a multilayer .exr: depth, normal, index (Combined is always there)",
    )
    parser.add_argument(
        "--backend",
        choices=("analytic", "mesh", "compare"),
        default="analytic",
        help="analytic spheres (default), their meshes through embreex, or both compared",
    )
    frames = parser.add_mutually_exclusive_group()
    frames.add_argument("--frame", type=int, help="the frame to render (default: current)")
    frames.add_argument(
        "--frames",
        type=cli.frame_range,
        metavar="START:END",
        help="render every frame of this range (inclusive)",
    )
    parser.add_argument(
        "--tessellation",
        type=cli.resolution,
        metavar="SxR",
        help="--backend mesh: override the objects' own triangles with a UV sphere of S "
        "segments x R rings per sphere",
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="render the tiles on a Dask cluster: a scheduler address, or local:N",
    )
    parser.add_argument(
        "--dask-timeout",
        type=float,
        default=DASK_TIMEOUT,
        metavar="S",
        help="--dask: give up when no tile came back for this many seconds (default 120)",
    )
    parser.add_argument(
        "--animate-demo", action="store_true", help="the demo scene with its 3-frame animation"
    )
    parser.add_argument(
        "--extension",
        type=Path,
        metavar="ZIP",
        help="run the code of this built extension zip instead of the checkout",
    )
    return parser


def main(argv=None) -> int:
    args = cli.parse_args(make_parser(), argv)
    if not args.dask_timeout > 0:
        raise cli.ScriptError(f"--dask-timeout must be positive; got {args.dask_timeout:g}")
    if args.backend == "compare" and args.frames is not None:
        raise cli.ScriptError("--backend compare renders one frame; use --frame")
    output = cli.check_output_path(args.output, cli.IMAGE_FORMATS)
    if args.passes != ["combined"] and output.suffix.lower() != ".exr":
        raise cli.ScriptError("extra passes need a multilayer .exr output")
    if args.report is not None:
        cli.check_output_path(args.report, {".json": "JSON"})

    scene, source = load_blender_scene(args, animate_demo=args.animate_demo)
    width, height = render_size(scene)
    # compare: the analytic and the mesh frames plus the comparison's images (as compare.py)
    cli.check_memory(width, height, args.passes, copies=3 if args.backend == "compare" else 1)
    project = cli.load_project(args.extension)
    frames = frames_to_render(scene, args)
    cli.say(
        f"{PROG}: {source}, {width}x{height}, {args.samples} sample(s), "
        f"{args.backend} backend, frames {frames[0]}..{frames[-1]}",
        quiet=args.quiet,
    )
    report = {
        "source": source,
        "width": width,
        "height": height,
        "samples": args.samples,
        "backend": args.backend,
        "code": project.SCRIPT_SOURCE,
        "frames": [],
    }
    if args.backend == "compare":
        return compare_job(project, scene, args, output, report)
    # All frames (and the report) appear together at the end, or none on a failure.
    with cli.staged_outputs(output.parent) as stage:
        for frame_number in frames:
            scene.frame_set(frame_number)
            settings = render_settings(project, args, scene)  # per frame: an animated seed
            extracted = extract(
                project,
                scene,
                with_meshes=args.backend == "mesh" and args.tessellation is not None,
                real_meshes=args.backend == "mesh" and args.tessellation is None,
                hybrid=project.core.mesh.embreex_available(),
            )
            backend = make_backend(project, extracted, args.backend, args.tessellation)
            frame, seconds = render_frame(
                project, extracted, settings, backend, args, f"render frame {frame_number}"
            )
            path = frame_path(output, frame_number, len(frames) > 1)
            start = time.perf_counter()
            save_frame(frame, stage.path(path), scene, args.passes)
            save_seconds = time.perf_counter() - start
            rays = width * height * args.samples
            cli.say(
                f"frame {frame_number}: {extracted.spheres} spheres, extract "
                f"{extracted.seconds:.2f} s, render {seconds:.2f} s "
                f"({rays / max(seconds, 1e-9) / 1e6:.1f} M camera rays/s) -> {path}",
                quiet=args.quiet,
            )
            report["frames"].append(
                {
                    "frame": frame_number,
                    "output": str(path),
                    "spheres": extracted.spheres,
                    "skipped": extracted.skipped,
                    "extract_s": extracted.seconds,
                    "render_s": seconds,
                    "save_s": save_seconds,
                }
            )
        if args.report is not None:
            cli.write_json(stage.path(args.report), report)
    return 0


def compare_job(project, scene, args, output: Path, report: dict) -> int:
    """--backend compare: the analytic render to ``output`` (with its passes), the mesh render to
    ``<stem>_mesh<suffix>``, heatmaps to ``<stem>_<heatmap>.png``, the report to --report or
    ``<stem>_report.json``."""
    from blender_scripts import compare

    if args.frame is not None:
        scene.frame_set(args.frame)
    settings = render_settings(project, args, scene)
    extracted = extract(project, scene, with_meshes=True, hybrid=True)
    result = compare.run_comparison(project, extracted, settings, args)
    with cli.staged_outputs(output.parent) as stage:  # all files, or none on a failure
        save_frame(result["analytic"], stage.path(output), scene, args.passes)
        mesh_path = output.with_name(f"{output.stem}_mesh{output.suffix}")
        save_frame(result["mesh"], stage.path(mesh_path), scene, args.passes)
        for name, image in result["heatmaps"].items():
            heatmap = output.with_name(f"{output.stem}_{name}.png")
            save_display_rgba(image, stage.path(heatmap))
        report.update(result["report"])
        report["spheres_found"] = extracted.spheres
        report["skipped_objects"] = extracted.skipped
        report_path = args.report or output.with_name(f"{output.stem}_report.json")
        cli.write_json(stage.path(report_path), report)
    width, height = render_size(scene)
    for line in compare.summary_lines(result, extracted, width, height):
        cli.say(line, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    cli.run_main(main, PROG)
