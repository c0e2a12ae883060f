"""The main job: analytic vs mesh render of a scene (default: the demo), heatmaps and a report.

    python blender_scripts/compare.py [scene.blend] --output-dir out/demo [options]   (PyPI bpy)
    blender -b [scene.blend] -P blender_scripts/compare.py -- --output-dir out/demo [options]

Steps: build / open the scene, extract it with the add-on's ``extract``, mesh every primitive as
a UV sphere (``--tessellation 32x16`` meshes every sphere as that UV sphere, the default uses each
object's own segments × rings; point clouds and ico spheres: 32×16), then core.compare.comparison:
render the scene with ``core.render`` through the analytic backend and again through the
embreex mesh backend, and compare what both see of the spheres through the camera. Writes into
the output folder, each file atomically, through Blender's image saving:

    analytic.png  mesh.png                      the two renders (scene view transform)
    depth_error.png  normal_error.png  silhouette.png   heatmaps with their colour scale
    report.json                                 core.compare.report's report + timings + counts

The report's per-pixel figures trace the spheres alone (no ellipsoids, no ground), so every
pixel compares one sphere with its own mesh; the two images show the whole scene. Mesh objects
that are not analytic (the demo's ground plane, override Never) are traced through embreex in
both renders (the add-on's ``hybrid.other_mesh_backend``); without embreex the job stops with
one line saying what to install. A short summary is printed at the end.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `blender_scripts` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blender_scripts import cli, image_output, outputs, project, scene_io  # noqa: E402
from blender_scripts.compare_scene import run_comparison, summary_lines  # noqa: E402
from blender_scripts.rendering import render_settings  # noqa: E402

PROG = "compare.py"
OUTPUT_FILES = (
    "analytic.png",
    "mesh.png",
    "depth_error.png",
    "normal_error.png",
    "silhouette.png",
    "report.json",
)


def make_parser():
    parser = cli.make_parser(
        PROG, "Render a scene analytically and as meshes, compare them, write heatmaps + report."
    )
    parser.add_argument(
        "--output-dir",
        type=Path,
        required=True,
        help="folder for the images and report.json (created if its parent exists)",
    )
    parser.add_argument(
        "--tessellation",
        type=cli.resolution,
        metavar="SxR",
        help="mesh every sphere as a UV sphere of S segments x R rings (default: the scene's own)",
    )
    parser.add_argument("--smooth", action="store_true", help="smooth-shade the meshes")
    parser.add_argument("--frame", type=int, help="the frame to render (default: current)")
    parser.add_argument(
        "--extension", type=Path, metavar="ZIP", help="run the code of this built extension zip"
    )
    return parser


def main(argv=None) -> int:
    args = cli.parse_args(make_parser(), argv)
    out = outputs.check_output_folder(args.output_dir)
    if args.report is not None:
        outputs.check_output_path(args.report, {".json": "JSON"})
    # the add-on first: a .blend saved with its engine then opens without Blender's error line
    package = project.load_project(args.extension)
    scene, source = scene_io.load_blender_scene(args)
    if args.frame is not None:
        scene.frame_set(args.frame)
    width, height = scene_io.render_size(scene)
    every_pass = [spec for spec in package.core.passes.PASSES if spec.option is not None]
    cli.check_memory(width, height, every_pass, copies=3)
    if not package.core.backends.mesh.embreex_available():
        raise cli.ScriptError(package.core.backends.mesh.INSTALL_HINT)
    cli.say(f"{PROG}: {source}, {width}x{height}, {args.samples} sample(s)", quiet=args.quiet)
    extracted = scene_io.extract(package, scene, stand_ins=True)
    cli.warn(PROG, extracted.left_out)
    settings = render_settings(package, args, scene)
    result = run_comparison(package, extracted, settings, args)
    report = {
        **result.report,
        "source": source,
        "spheres_found": extracted.spheres,
        "skipped_objects": extracted.skipped,
        "samples": args.samples,
        "bpy_version": _bpy_version(),
        "code": package.SCRIPT_SOURCE,
    }
    # The six files (and --report) are written into a temporary folder next to the output
    # folder and moved into place together at the end: a failure leaves none of them.
    analytic, mesh = result.frames
    with outputs.staged_outputs(out if out.is_dir() else out.parent) as stage:
        image_output.save_rgba(package, analytic.combined, stage.path(out / "analytic.png"), scene)
        image_output.save_rgba(package, mesh.combined, stage.path(out / "mesh.png"), scene)
        for name, image in result.heatmaps.items():
            image_output.save_display_rgba(package, image, stage.path(out / f"{name}.png"))
        outputs.write_json(stage.path(out / "report.json"), report)
        if args.report is not None:
            outputs.write_json(stage.path(args.report), report)
        outputs.make_folder(out)
    for line in summary_lines(result.report, extracted, width, height):
        cli.say(line, quiet=args.quiet)
    cli.say(f"wrote {', '.join(OUTPUT_FILES)} to {out}", quiet=args.quiet)
    return 0


def _bpy_version() -> str:
    import bpy

    return bpy.app.version_string


if __name__ == "__main__":
    cli.run_main(main, PROG)
