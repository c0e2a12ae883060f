"""Shared command-line handling for the headless scripts in ``blender_scripts/``.

Every script runs two ways with the same options:

    blender -b [scene.blend] -P blender_scripts/render.py -- [options]
    python blender_scripts/render.py [scene.blend] [options]        (PyPI bpy)

Inside the Blender binary only the arguments after Blender's ``--`` belong to the script; with
PyPI bpy they are ``sys.argv[1:]``. :func:`script_argv` picks them, so argparse sees the same list.

Failures a user can cause (missing file, bad resolution, unwritable output ...) are raised as
:class:`ScriptError` (or ``ValueError`` from core) and :func:`run_main` turns them into one line on
stderr and exit code 1 (2 for argparse usage errors).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
import traceback
from pathlib import Path

#: Blender's own limit for scene.render.resolution_x / resolution_y.
MAX_RESOLUTION = 65536


class ScriptError(Exception):
    """A failure the user can fix; its message is printed as the script's one error line."""


def in_blender_binary() -> bool:
    """True when running inside the Blender executable (``blender -b ... -P script``)."""
    try:
        import bpy
    except ImportError:
        return False
    return bool(bpy.app.binary_path)


def script_argv(argv: list[str] | None = None, *, blender: bool | None = None) -> list[str]:
    """The script's own arguments.

    argv: the full command line (default ``sys.argv``). blender: whether it is the Blender
    binary's command line (default: detected). Blender's: everything after the first ``--`` (none
    without it). Python's: ``argv[1:]``, a leading ``--`` dropped so both spellings work.
    """
    argv = list(sys.argv if argv is None else argv)
    blender = in_blender_binary() if blender is None else blender
    if blender:
        return argv[argv.index("--") + 1 :] if "--" in argv else []
    rest = argv[1:]
    return rest[1:] if rest[:1] == ["--"] else rest


def resolution(text: str) -> tuple[int, int]:
    """argparse type: ``WIDTHxHEIGHT`` -> (width, height), each in 1..65536."""
    match = re.fullmatch(r"\s*(-?\d+)\s*[xX]\s*(-?\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"resolution must look like 640x360; got {text!r}")
    width, height = int(match.group(1)), int(match.group(2))
    for name, value in (("width", width), ("height", height)):
        if not 1 <= value <= MAX_RESOLUTION:
            raise argparse.ArgumentTypeError(
                f"resolution {name} must be between 1 and {MAX_RESOLUTION}; got {value}"
            )
    return width, height


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1; got {value}")
    return value


def natural_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0; got {value}")
    return value


def percentage(text: str) -> int:
    """argparse type: a resolution percentage in 1..1000 (Blender's range up to 32767)."""
    value = positive_int(text)
    if value > 1000:
        raise argparse.ArgumentTypeError(f"percentage must be at most 1000; got {value}")
    return value


def frame_range(text: str) -> tuple[int, int]:
    """argparse type: ``START:END`` (inclusive, as Blender's frame range) -> (start, end)."""
    match = re.fullmatch(r"\s*(-?\d+)\s*[:]\s*(-?\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"frame range must look like 1:3; got {text!r}")
    start, end = int(match.group(1)), int(match.group(2))
    if end < start:
        raise argparse.ArgumentTypeError(f"frame range ends before it starts: {text!r}")
    return start, end


#: Other spellings --passes takes for a pass option of core.passes.
PASS_ALIASES = {"z": "depth", "indexob": "index", "object_index": "index", "objectindex": "index"}


def pass_list(text: str) -> list[str]:
    """argparse type: comma-separated pass names -> their core.passes options (aliases
    resolved, duplicates dropped), Combined always first; :func:`pass_specs` checks them."""
    options = ["combined"]
    for item in filter(None, (part.strip().lower() for part in text.split(","))):
        option = PASS_ALIASES.get(item, item)
        if option not in options:
            options.append(option)
    return options


def pass_specs(parser, options: list[str], registry) -> list:
    """The core.passes specs of --passes options (registry: the project's core.passes); an
    unknown one is a usage error of ``parser`` (one line, exit code 2)."""
    try:
        return [registry.by_option(option) for option in options]
    except ValueError as error:
        parser.error(f"argument --passes: {error}")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message):  # one line, exit code 2 (argparse's convention for usage errors)
        self.exit(2, f"{self.prog}: error: {message}\n")


def make_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The options every script shares; scripts add their own to the returned parser."""
    parser = Parser(
        prog=prog,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            "Run as  python blender_scripts/%(prog)s [scene.blend] [options]  (PyPI bpy)\n"
            "or as   blender -b [scene.blend] -P blender_scripts/%(prog)s -- [options].\n"
            "Without a .blend file the built-in demo scene (demo_scene.py) is used."
        ),
    )
    parser.add_argument(
        "blend", nargs="?", type=Path, help="the .blend file to render (default: the demo scene)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the demo scene when no .blend is given"
    )
    parser.add_argument(
        "--resolution", type=resolution, metavar="WxH", help="override the scene's resolution"
    )
    parser.add_argument(
        "--percentage",
        type=percentage,
        metavar="P",
        help="resolution percentage (default: scene's)",
    )
    parser.add_argument(
        "--samples", type=positive_int, default=1, help="anti-aliasing samples per pixel"
    )
    parser.add_argument(
        "--world-samples",
        type=natural_int,
        metavar="N",
        help="rays per sample gathering the World's light (0: none; default: the scene's "
        "Analytic Spheres setting, 16 without one)",
    )
    parser.add_argument(
        "--workers", type=positive_int, help="threads for the render (default: all cores)"
    )
    parser.add_argument(
        "--report", type=Path, metavar="JSON", help="write timings and figures to this JSON file"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def parse_args(parser: argparse.ArgumentParser, argv: list[str] | None = None):
    """Parse the script's own arguments (see :func:`script_argv`)."""
    return parser.parse_args(script_argv() if argv is None else argv)


def available_memory() -> int:
    """Bytes of memory available to new allocations (MemAvailable; total RAM where unknown)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 1 << 62


def check_memory(width: int, height: int, passes, copies: int = 1) -> int:
    """Raise ScriptError when width×height images of ``passes`` (core.passes specs) cannot fit.

    Counts, per pixel, the float32 channels of the passes twice (our Frame and Blender's Render
    Result / image buffer) plus an RGBA float image for saving, ``copies`` times (2 for a
    comparison). Returns the estimate in bytes.
    """
    channels = sum(spec.channels for spec in passes)
    needed = int(width) * int(height) * (channels * 4 * 2 + 16) * copies
    free = available_memory()
    if needed > free:
        raise ScriptError(
            f"resolution {width}x{height} needs about {needed / 2**30:.1f} GiB, more than the "
            f"{free / 2**30:.1f} GiB of memory available"
        )
    return needed


class Progress:
    """``progress(fraction)`` callback printing ``label: 40% (1.2 s)`` lines, every 10 %."""

    def __init__(self, label: str, *, quiet: bool = False, stream=None, step: float = 0.1):
        self.label = label
        self.quiet = quiet
        self.stream = stream
        self.step = step
        self.start = time.perf_counter()
        self._next = step

    def __call__(self, fraction: float) -> None:
        if self.quiet or fraction + 1e-9 < self._next:
            return
        while self._next <= fraction + 1e-9:
            self._next += self.step
        elapsed = time.perf_counter() - self.start
        self.say(f"{self.label}: {100 * min(fraction, 1.0):3.0f}% ({elapsed:.1f} s)")

    def say(self, line: str) -> None:
        if not self.quiet:
            print(line, file=self.stream or sys.stdout, flush=True)


def say(line: str, *, quiet: bool = False) -> None:
    """Print one progress / summary line (flushed, so logs interleave correctly)."""
    if not quiet:
        print(line, flush=True)


def warn(prog: str, line: str) -> None:
    """Print one ``prog: warning: ...`` line on stderr (the job goes on); nothing for ''."""
    if line:
        print(f"{prog}: warning: {line}", file=sys.stderr, flush=True)


def per_second(count: float, seconds: float, unit: str) -> str:
    """A rate with a unit prefix that keeps its digits: '12.3 M camera rays/s', '456 k ...',
    '7.5 ...'."""
    rate = count / max(seconds, 1e-9)
    prefixes = ((1e9, "G "), (1e6, "M "), (1e3, "k "))
    scale, prefix = next(((s, p) for s, p in prefixes if rate >= s), (1.0, ""))
    value = rate / scale
    return f"{value:.{1 if value < 100 else 0}f} {prefix}{unit}/s"


class OnceUnchanged:
    """``said(line)``: True the first time a non-empty line comes and whenever it changes (a
    warning that holds for every frame of an animation is printed once)."""

    def __init__(self):
        self._last = None

    def __call__(self, line: str) -> bool:
        said = bool(line) and line != self._last
        self._last = line
        return said


def run_main(main, prog: str) -> None:
    """Run ``main()`` and exit: 0 on success, 1 with one ``prog: error: ...`` line on failure.

    ScriptError, ValueError (core's validation), OSError and MemoryError are user-facing; anything
    else is a bug and is also reported in one line (set ANALYTIC_SPHERES_DEBUG=1 for the
    traceback). KeyboardInterrupt exits with 130.
    """
    try:
        code = main()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        code = 130
    except (ScriptError, ValueError) as error:
        print(f"{prog}: error: {one_line(error)}", file=sys.stderr, flush=True)
        code = 1
    except MemoryError:
        print(f"{prog}: error: out of memory (try a smaller resolution)", file=sys.stderr)
        code = 1
    except OSError as error:
        where = f" ({error.filename})" if getattr(error, "filename", None) else ""
        print(f"{prog}: error: {error.strerror or error}{where}", file=sys.stderr, flush=True)
        code = 1
    except Exception as error:  # a bug: still one line unless debugging
        if os.environ.get("ANALYTIC_SPHERES_DEBUG"):
            traceback.print_exc()
        print(
            f"{prog}: error: unexpected {type(error).__name__}: {one_line(error)} "
            "(ANALYTIC_SPHERES_DEBUG=1 shows the traceback)",
            file=sys.stderr,
            flush=True,
        )
        code = 1
    sys.stdout.flush()
    sys.exit(code or 0)


def one_line(error: BaseException) -> str:
    """The first non-empty line of an exception's message."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__
