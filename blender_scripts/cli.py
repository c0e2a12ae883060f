"""Shared command-line handling for the headless scripts in ``blender_scripts/``.

Every script runs two ways with the same options:

    blender -b [scene.blend] -P blender_scripts/render.py -- [options]
    python blender_scripts/render.py [scene.blend] [options]        (PyPI bpy)

Inside the Blender binary only the arguments after Blender's ``--`` belong to the script; with
PyPI bpy they are ``sys.argv[1:]``. :func:`script_argv` picks them, so argparse sees the same list.

Where project code comes from (decision): scripts run the add-on package exactly as Blender
installs it, ``analytic_spheres`` with ``core`` vendored inside (``analytic_spheres.core``), so
extraction, rendering and comparison all use one copy of ``core``. :func:`load_project` takes, in
this order: (1) the Analytic Spheres extension when it is already enabled in the running Blender
(a user's ``blender -b`` with the extension installed); (2) the zip given with ``--extension``
(unpacked into a temporary folder, the user's Blender profile is not touched); (3) the checkout:
``addon/`` plus ``core/`` staged into a temporary folder the same way
``blender_scripts/build_extension.py`` stages the zip. Only (2) and (3) add a temporary folder to
``sys.path``, in the script's process; the add-on itself never edits ``sys.path``.

Failures a user can cause (missing file, bad resolution, unwritable output ...) are raised as
:class:`ScriptError` (or ``ValueError`` from core) and :func:`run_main` turns them into one line on
stderr and exit code 1 (2 for argparse usage errors). Outputs are written through
:func:`atomic_output` (a temporary file in the same folder, ``os.replace`` when complete), so a
failed run never leaves a half-written file behind.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import time
import traceback
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]

#: Blender's own limit for scene.render.resolution_x / resolution_y.
MAX_RESOLUTION = 65536

#: Pass names as Blender's engines write them (4.2 names; see :func:`pass_name` for 5.0).
PASS_NAMES = {"combined": "Combined", "depth": "Depth", "normal": "Normal", "index": "IndexOB"}


def pass_name(key: str, version: tuple | None = None) -> str:
    """The Render Result pass name of ``key`` in this Blender: Cycles 5.0 calls IndexOB
    "Object Index" (its multilayer EXR channel ``Object Index.X``)."""
    if version is None:
        import bpy

        version = bpy.app.version
    if key == "index" and tuple(version) >= (5, 0, 0):
        return "Object Index"
    return PASS_NAMES[key]


#: Float32 channels each pass holds per pixel.
PASS_CHANNELS = {"combined": 4, "depth": 1, "normal": 3, "index": 1}

IMAGE_FORMATS = {".png": "PNG", ".exr": "OPEN_EXR", ".jpg": "JPEG", ".jpeg": "JPEG"}

BLEND_MAGICS = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")  # plain, gzip, zstd


class ScriptError(Exception):
    """A failure the user can fix; its message is printed as the script's one error line."""


# --------------------------------------------------------------------------------------------
# Arguments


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


def pass_list(text: str) -> list[str]:
    """argparse type: comma-separated pass names -> canonical keys, Combined always first."""
    keys = ["combined"]
    aliases = {"z": "depth", "indexob": "index", "object_index": "index", "objectindex": "index"}
    for item in filter(None, (part.strip().lower() for part in text.split(","))):
        key = aliases.get(item, item)
        if key not in PASS_NAMES:
            raise argparse.ArgumentTypeError(
                f"unknown pass {item!r}; choose from {', '.join(PASS_NAMES)}"
            )
        if key not in keys:
            keys.append(key)
    return keys


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2 (argparse's convention for usage errors)
        self.exit(2, f"{self.prog}: error: {message}\n")


def make_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The options every script shares; scripts add their own to the returned parser."""
    parser = _Parser(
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


# --------------------------------------------------------------------------------------------
# Checks of user input


def check_blend_path(path: Path) -> Path:
    """An existing, readable .blend file (by suffix and by its header), else ScriptError."""
    path = Path(path)
    if path.suffix.lower() != ".blend":
        raise ScriptError(f"not a .blend file: {path}")
    if not path.is_file():
        raise ScriptError(f"no such .blend file: {path}")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as error:
        raise ScriptError(f"cannot read {path}: {error.strerror}") from None
    if not head.startswith(BLEND_MAGICS):
        raise ScriptError(f"{path} is not a Blender file (its header is not a .blend header)")
    return path


def check_output_path(path: Path, suffixes: dict[str, str] | None = None) -> Path:
    """An output file path whose folder exists and takes new files, else ScriptError.

    suffixes: allowed file-name endings (lower case) -> anything; None allows all. The check writes
    and removes a temporary file in the folder (``os.access`` says yes to root for everything).
    """
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ScriptError(f"output {path} must end in one of {', '.join(sorted(suffixes))}")
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ScriptError(f"output {path} is a folder, expected a file name")
    check_writable_folder(folder)
    return path


def check_output_folder(folder: Path) -> Path:
    """An output folder that exists and takes files, or whose parent does (created later by
    :func:`make_folder`, once the inputs are known to be good)."""
    folder = Path(folder)
    if folder.exists() or not folder.parent.is_dir():
        return check_writable_folder(folder)
    check_writable_folder(folder.parent)
    return folder


def make_folder(folder: Path) -> Path:
    """Create ``folder`` (its parent exists) unless it is there."""
    try:
        Path(folder).mkdir(exist_ok=True)
    except OSError as error:
        raise ScriptError(f"cannot create output folder {folder}: {error.strerror}") from None
    return Path(folder)


def check_writable_folder(folder: Path) -> Path:
    """A folder that exists and takes new files."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ScriptError(f"output folder {folder} does not exist")
    try:
        fd, probe = _temp_name(folder / "probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise ScriptError(f"cannot write to {folder}: {error.strerror}") from None
    return folder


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


def check_memory(width: int, height: int, passes: list[str], copies: int = 1) -> int:
    """Raise ScriptError when width×height images of ``passes`` cannot fit in memory.

    Counts, per pixel, the float32 channels of the passes twice (our Frame and Blender's Render
    Result / image buffer) plus an RGBA float image for saving, ``copies`` times (2 for a
    comparison). Returns the estimate in bytes.
    """
    channels = sum(PASS_CHANNELS[p] for p in passes)
    needed = int(width) * int(height) * (channels * 4 * 2 + 16) * copies
    free = available_memory()
    if needed > free:
        raise ScriptError(
            f"resolution {width}x{height} needs about {needed / 2**30:.1f} GiB, more than the "
            f"{free / 2**30:.1f} GiB of memory available"
        )
    return needed


# --------------------------------------------------------------------------------------------
# Writing files without leaving half-written ones


def _temp_name(path: Path) -> tuple[int, str]:
    import tempfile

    return tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)


@contextlib.contextmanager
def atomic_output(path: Path):
    """Yield a temporary path next to ``path``; on success it replaces ``path`` (os.replace).

    The temporary path does not exist yet when yielded. On any exception it is removed and
    ``path`` is left as it was. The temporary file keeps the suffix of ``path`` so Blender picks
    the same image format from it.
    """
    path = Path(path)
    fd, temp = _temp_name(path)
    os.close(fd)
    os.unlink(temp)  # a fresh name: writers that back up existing files (Blender) make no backup
    try:
        yield Path(temp)
        if not os.path.exists(temp) or os.path.getsize(temp) == 0:
            raise ScriptError(f"nothing was written for {path}")
        os.replace(temp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)


class StagedOutputs:
    """Several output files written all or none: :meth:`path` gives, for each target, a path in a
    temporary folder made next to the targets; :meth:`commit` moves them all into place; on
    failure :meth:`discard` removes what was written (the targets stay as they were)."""

    def __init__(self, folder: Path):
        import tempfile

        self.temp = Path(tempfile.mkdtemp(prefix=".analytic_spheres.", suffix=".part", dir=folder))
        self.moves: list[tuple[Path, Path]] = []

    def path(self, target: Path) -> Path:
        staged = self.temp / f"{len(self.moves)}_{Path(target).name}"
        self.moves.append((staged, Path(target)))
        return staged

    def commit(self) -> None:
        import shutil

        for staged, target in self.moves:
            if staged.exists():
                shutil.move(str(staged), str(target))
        self.discard()

    def discard(self) -> None:
        import shutil

        shutil.rmtree(self.temp, ignore_errors=True)


@contextlib.contextmanager
def staged_outputs(folder: Path):
    """``with staged_outputs(folder) as stage: write(stage.path(target)) ...``: every target
    appears at the end of the block, or (on any exception) none of them does."""
    stage = StagedOutputs(folder)
    try:
        yield stage
        stage.commit()
    finally:
        stage.discard()


def write_json(path: Path, data) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_output(Path(path)) as temp:
        temp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value):
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        raise TypeError(repr(value)) from None
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


# --------------------------------------------------------------------------------------------
# Progress and the main wrapper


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


PACKAGE = "analytic_spheres"
_staged: list = []  # temporary folders holding staged packages, kept for the process's lifetime


def enabled_extension_module() -> str | None:
    """The module name of an enabled Analytic Spheres add-on in this Blender, else None."""
    try:
        import bpy
    except ImportError:
        return None
    for name in bpy.context.preferences.addons.keys():
        if name == PACKAGE or name.endswith("." + PACKAGE):
            return name
    return None


#: The package's modules the scripts use, imported by :func:`load_project` (extract may be absent
#: in an old build: the scripts then say so when they need it).
SUBMODULES = (
    "core.scene",
    "core.frame",
    "core.render",
    "core.analytic",
    "core.mesh",
    "core.uvsphere",
    "core.compare",
    "core.comparison",
    "core.heatmap",
)


def import_submodules(package) -> None:
    """Import the modules of SUBMODULES (and ``extract``, ``colors`` when present)."""
    import importlib

    for name in SUBMODULES:
        importlib.import_module(f"{package.__name__}.{name}")
    for name in ("extract", "colors"):
        try:
            importlib.import_module(f"{package.__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{package.__name__}.{name}":
                raise


def _import_staged(folder: Path, source: str):
    import importlib

    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    module = importlib.import_module(PACKAGE)
    if Path(module.__file__).resolve().parent != (folder / PACKAGE).resolve():
        raise ScriptError(f"another '{PACKAGE}' package is already imported: {module.__file__}")
    module.SCRIPT_SOURCE = source
    import_submodules(module)
    register_package(module)
    return module


def register_package(module) -> None:
    """Run the staged package's ``register()`` once (its scene settings and the per-object
    Always / Never override then read what the .blend saved) and ``unregister()`` at exit."""
    import atexit

    if getattr(module, "SCRIPT_REGISTERED", False) or not hasattr(module, "register"):
        return
    module.register()
    module.SCRIPT_REGISTERED = True
    atexit.register(unregister_package, module)  # Blender 4.2 crashes at exit with it registered


def unregister_package(module) -> None:
    """Undo :func:`register_package` (once; later calls do nothing)."""
    if not getattr(module, "SCRIPT_REGISTERED", False):
        return
    module.SCRIPT_REGISTERED = False
    with contextlib.suppress(Exception):  # Blender may already be shutting down
        module.unregister()


def scene_tolerance(scene, default: float = 1e-4) -> float:
    """The scene's sphere-detection tolerance (``scene.analytic_spheres.tolerance``), saved in
    the .blend; ``default`` where the add-on's settings are not registered."""
    settings = getattr(scene, "analytic_spheres", None)
    return float(getattr(settings, "tolerance", default))


def load_project(extension_zip: Path | None = None):
    """The ``analytic_spheres`` package the scripts run (see the module docstring).

    Returns the imported package; ``package.SCRIPT_SOURCE`` says where it came from.
    """
    import importlib
    import shutil
    import tempfile
    import zipfile

    name = enabled_extension_module()
    if name is not None and extension_zip is None:
        module = importlib.import_module(name)
        module.SCRIPT_SOURCE = f"enabled extension {name}"
        import_submodules(module)
        return module
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    temp = tempfile.TemporaryDirectory(prefix="analytic_spheres_")
    _staged.append(temp)
    folder = Path(temp.name)
    package = folder / PACKAGE
    if extension_zip is not None:
        extension_zip = Path(extension_zip)
        if not extension_zip.is_file():
            raise ScriptError(f"no such extension zip: {extension_zip}")
        try:
            with zipfile.ZipFile(extension_zip) as archive:
                archive.extractall(package)
        except zipfile.BadZipFile:
            raise ScriptError(f"{extension_zip} is not a zip file") from None
        inner = [p.parent for p in package.glob("*/blender_manifest.toml")]
        if not (package / "blender_manifest.toml").exists() and len(inner) == 1:
            inner[0].rename(folder / "unpacked")
            shutil.rmtree(package)
            (folder / "unpacked").rename(package)
        if not (package / "__init__.py").exists():
            raise ScriptError(f"{extension_zip} does not hold the {PACKAGE} add-on")
        return _import_staged(folder, f"extension zip {extension_zip}")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(REPO_ROOT / "addon", package, ignore=ignore)
    shutil.copytree(REPO_ROOT / "core", package / "core", ignore=ignore, dirs_exist_ok=True)
    return _import_staged(folder, f"checkout {REPO_ROOT}")
