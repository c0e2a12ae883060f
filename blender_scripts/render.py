"""Render a Blender scene (or the demo) with Analytic Spheres, headless, into image files.

    python blender_scripts/render.py [scene.blend] -o out.png [options]          (PyPI bpy)
    blender -b [scene.blend] -P blender_scripts/render.py -- -o out.png [options]

The job: open the .blend (or build the demo scene), extract the spheres with the add-on's
``extract`` (the same code the add-on runs), render with ``core.render`` through the backend the
add-on's engine would use (``hybrid.scene_backend``: the analytic spheres, or with ``--backend
mesh`` the objects' own triangles through embreex; with embreex installed, mesh objects that are
not spheres, a ground plane, are traced too). ``--backend mesh --tessellation SxR`` meshes every
sphere as that UV sphere instead; ``--backend compare`` renders both and writes the comparison
files of compare.py next to the output. Then save through Blender's own image output
(image_output.py): ``.png`` / ``.jpg`` get the scene's view transform like an F12 render,
``.exr`` stays linear; with ``--passes depth,normal,index,ao`` a ``.exr`` becomes a multilayer EXR
holding Combined, Depth, Normal, the object index and AO under Blender's pass names.
``--frames 1:3`` renders each frame of the range (output name: ``#`` runs become the frame
number, as in Blender; without ``#`` the number is appended), the way a farm splits an animation.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `blender_scripts` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blender_scripts import cli, compare_scene, image_output, outputs, project, scene_io  # noqa: E402
from blender_scripts.dask_executor import DASK_TIMEOUT  # noqa: E402
from blender_scripts.rendering import render_frame, render_settings  # noqa: E402

PROG = "render.py"


def make_backend(package, extracted, kind: str, tessellation=None):
    """The backend for --backend analytic / mesh: the one extraction built (the add-on's
    ``hybrid.scene_backend``, see scene_io.extract), or with ``tessellation`` (SxR) every sphere
    as that UV sphere (compare_scene.stand_in_backend)."""
    if kind == "mesh" and tessellation is not None:
        return compare_scene.stand_in_backend(package, extracted, tessellation)
    return extracted.details["backend"]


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
        help="extra passes for a multilayer .exr: depth, normal, index, ao (Combined is always "
        "there)",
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
    parser = make_parser()
    args = cli.parse_args(parser, argv)
    if not args.dask_timeout > 0:
        raise cli.ScriptError(f"--dask-timeout must be positive; got {args.dask_timeout:g}")
    if args.backend == "compare" and args.frames is not None:
        raise cli.ScriptError("--backend compare renders one frame; use --frame")
    output = outputs.check_output_path(args.output, outputs.IMAGE_FORMATS)
    if args.passes != ["combined"] and output.suffix.lower() != ".exr":
        raise cli.ScriptError("extra passes need a multilayer .exr output")
    if args.report is not None:
        outputs.check_output_path(args.report, {".json": "JSON"})

    # the add-on first: a .blend saved with its engine then opens without Blender's error line
    package = project.load_project(args.extension)
    scene, source = scene_io.load_blender_scene(args, animate_demo=args.animate_demo)
    width, height = scene_io.render_size(scene)
    passes = cli.pass_specs(parser, args.passes, package.core.passes)
    # compare: the analytic and the mesh frames plus the comparison's images (as compare.py)
    cli.check_memory(width, height, passes, copies=3 if args.backend == "compare" else 1)
    frames = scene_io.frames_to_render(scene, args)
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
        "code": package.SCRIPT_SOURCE,
        "frames": [],
    }
    if args.backend == "compare":
        return compare_job(package, scene, args, passes, output, report)
    stand_ins = args.backend == "mesh" and args.tessellation is not None
    # All frames (and the report) appear together at the end, or none on a failure.
    said = cli.OnceUnchanged()
    with outputs.staged_outputs(output.parent) as stage:
        for frame_number in frames:
            scene.frame_set(frame_number)
            settings = render_settings(package, args, scene)  # per frame: an animated seed
            extracted = scene_io.extract(
                package,
                scene,
                backend=None if stand_ins else args.backend.upper(),
                stand_ins=stand_ins,
            )
            if said(extracted.left_out):  # once, and again when it changes
                cli.warn(PROG, f"frame {frame_number}: {extracted.left_out}")
            backend = make_backend(package, extracted, args.backend, args.tessellation)
            frame, seconds = render_frame(
                package, extracted.scene, settings, backend, args, f"render frame {frame_number}"
            )
            path = outputs.frame_path(output, frame_number, len(frames) > 1)
            start = time.perf_counter()
            region = scene_io.border_region(package, scene)
            image_output.save_frame(package, frame, stage.path(path), scene, passes, region)
            save_seconds = time.perf_counter() - start
            rays = width * height * args.samples
            cli.say(
                f"frame {frame_number}: {extracted.spheres} spheres, extract "
                f"{extracted.seconds:.2f} s, render {seconds:.2f} s "
                f"({cli.per_second(rays, seconds, 'camera rays')}) -> {path}",
                quiet=args.quiet,
            )
            report["frames"].append(
                {
                    "frame": frame_number,
                    "output": str(path),
                    "spheres": extracted.spheres,
                    "skipped": extracted.skipped,
                    "skipped_spheres": extracted.dropped,
                    "extract_s": extracted.seconds,
                    "render_s": seconds,
                    "save_s": save_seconds,
                }
            )
        if args.report is not None:
            outputs.write_json(stage.path(args.report), report)
    return 0


def compare_job(package, scene, args, passes, output: Path, report: dict) -> int:
    """--backend compare: the analytic render to ``output`` (with its passes), the mesh render to
    ``<stem>_mesh<suffix>``, heatmaps to ``<stem>_<heatmap>.png``, the report to --report or
    ``<stem>_report.json``."""
    if args.frame is not None:
        scene.frame_set(args.frame)
    settings = render_settings(package, args, scene)
    extracted = scene_io.extract(package, scene, stand_ins=True)
    cli.warn(PROG, extracted.left_out)
    result = compare_scene.run_comparison(package, extracted, settings, args)
    region = scene_io.border_region(package, scene)
    analytic, mesh = result.frames
    with outputs.staged_outputs(output.parent) as stage:  # all files, or none on a failure
        image_output.save_frame(package, analytic, stage.path(output), scene, passes, region)
        mesh_path = output.with_name(f"{output.stem}_mesh{output.suffix}")
        image_output.save_frame(package, mesh, stage.path(mesh_path), scene, passes, region)
        for name, image in result.heatmaps.items():
            heatmap = output.with_name(f"{output.stem}_{name}.png")
            image_output.save_display_rgba(package, image, stage.path(heatmap))
        report.update(result.report)
        report["spheres_found"] = extracted.spheres
        report["skipped_objects"] = extracted.skipped
        report_path = args.report or output.with_name(f"{output.stem}_report.json")
        outputs.write_json(stage.path(report_path), report)
    width, height = scene_io.render_size(scene)
    for line in compare_scene.summary_lines(result.report, extracted, width, height):
        cli.say(line, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    cli.run_main(main, PROG)
