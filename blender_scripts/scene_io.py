"""The Blender scene a script works on: the .blend it opens (or the demo it builds), its size
and frames, and the add-on's extraction of its render depsgraph."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

from blender_scripts import cli

BLEND_MAGICS = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")  # plain, gzip, zstd


def check_blend_path(path: Path) -> Path:
    """An existing, readable .blend file (by suffix and by its header), else cli.ScriptError."""
    path = Path(path)
    if path.suffix.lower() != ".blend":
        raise cli.ScriptError(f"not a .blend file: {path}")
    if not path.is_file():
        raise cli.ScriptError(f"no such .blend file: {path}")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as error:
        raise cli.ScriptError(f"cannot read {path}: {error.strerror}") from None
    if not head.startswith(BLEND_MAGICS):
        raise cli.ScriptError(f"{path} is not a Blender file (its header is not a .blend header)")
    return path


def scene_tolerance(scene, default: float = 1e-4) -> float:
    """The scene's sphere-detection tolerance (``scene.analytic_spheres.tolerance``), saved in
    the .blend; ``default`` where the add-on's settings are not registered."""
    settings = getattr(scene, "analytic_spheres", None)
    return float(getattr(settings, "tolerance", default))


def blend_already_open() -> bool:
    """Whether Blender was started with a .blend (``blender -b scene.blend -P script``)."""
    import bpy

    return cli.in_blender_binary() and bool(bpy.data.filepath)


def load_blender_scene(args, *, animate_demo: bool = False):
    """The bpy scene to render: ``args.blend``, the file Blender was started with, or the demo.

    Applies --resolution / --percentage. Raises ScriptError for a missing / non-.blend file and
    for a scene without a camera. Returns (scene, description).
    """
    import bpy

    if getattr(args, "blend", None) is not None:
        path = check_blend_path(args.blend)
        try:
            bpy.ops.wm.open_mainfile(filepath=str(path.resolve()))
        except RuntimeError as error:
            raise cli.ScriptError(f"Blender could not open {path}: {cli.one_line(error)}") from None
        source = path.name
    elif blend_already_open():
        source = Path(bpy.data.filepath).name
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


@dataclass
class Extracted:
    """What extraction found: the core scene, the primitive count, skipped object names, time,
    the warning line (no spheres, spheres left out: the add-on's ``Extraction.warning``), the
    spheres left out (dropped: dicts of reason, object, count, spheres) and the line of all
    the render leaves out or approximates (left_out: the add-on's ``render_report``, as F12
    reports it; the warning line with a build that has none).

    details: "extraction" (the add-on's Extraction); with a backend kind, "backend" (what renders
    it: the add-on's ``hybrid.scene_backend``, the exact spheres where that gives none); with
    stand-ins, "tessellations" ((M + K, 2) (segments, rings) per primitive, 0 where unknown)
    and "others" (a core.backends.mesh.MeshBackend of the mesh objects that are not analytic; absent
    without them or without embreex).
    """

    scene: object
    spheres: int = 0
    skipped: list = field(default_factory=list)
    seconds: float = 0.0
    details: dict = field(default_factory=dict)
    warning: str = ""
    dropped: list = field(default_factory=list)
    left_out: str = ""


def extract(
    project, bpy_scene, *, backend: str | None = None, stand_ins: bool = False
) -> Extracted:
    """The add-on's extraction (``extract.extract``) of the scene's RENDER depsgraph, as Cycles'
    F12 sees it: objects hidden only in the viewport are there, objects hidden in renders not.

    The render depsgraph only exists inside a RenderEngine.render call, so a minimal engine runs
    the extraction (and reads every mesh it needs into arrays) there, through
    ``bpy.ops.render.render``. Uses the scene's detection tolerance. Its ExtractionError (a
    ValueError: no camera) becomes the script's error line; a scene without spheres is none
    (``Extracted.warning`` says so).
    backend: "ANALYTIC" or "MESH" (the analytic objects' own triangles; a ValueError line
    without embreex / mesh spheres): build the render's backend with the add-on's
    ``hybrid.scene_backend``, the other mesh objects traced too where embreex is installed.
    stand_ins: read what UV-sphere stand-ins of the primitives need: each one's tessellation
    and the other mesh objects (``hybrid.other_mesh_backend``, with embreex).
    """
    if not hasattr(project, "extract"):
        raise cli.ScriptError(
            f"this build of the add-on has no extract module ({project.__file__})"
        )
    tolerance = scene_tolerance(bpy_scene)
    hybrid = importlib.import_module(f"{project.__name__}.hybrid")

    def run(depsgraph):
        result = project.extract.extract(depsgraph, tolerance)
        details = {"extraction": result}
        if backend is not None:
            scene_backend = hybrid.scene_backend(result, backend, trace_meshes=True)
            details["scene_backend"] = scene_backend
            details["backend"] = (
                scene_backend.backend
                or project.core.backends.analytic.AnalyticBackend.from_scene(result.scene)
            )
        if stand_ins:
            details["tessellations"] = result.tessellations
            if result.others() and project.core.backends.mesh.embreex_available():
                details["others"] = hybrid.other_mesh_backend(result)
        return result, details

    result, details = in_render_depsgraph(bpy_scene, run)
    try:
        report = importlib.import_module(f"{project.__name__}.render_report")
        left_out = report.left_out_line(result, details.get("scene_backend"))
    except ModuleNotFoundError:  # an older build of the add-on
        left_out = result.warning()
    return Extracted(
        scene=result.scene,
        spheres=result.primitive_count,
        skipped=list(result.skipped),
        seconds=result.seconds,
        details=details,
        warning=result.warning(),
        dropped=[item._asdict() for item in result.dropped],
        left_out=left_out,
    )


def border_region(project, scene):
    """The scene's render border (x0, y0, w, h) in px, rows from the top, as the add-on's engine
    rounds it (``border.border_region``), or None without one."""
    border = importlib.import_module(f"{project.__name__}.border")
    return border.border_region(scene.render, *render_size(scene))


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
