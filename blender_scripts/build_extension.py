"""Build the Analytic Spheres extension zip with Blender's own extension CLI.

Plain Python (no Blender needed): stages ``addon/`` plus a vendored copy of ``core/`` as the
subpackage ``analytic_spheres/core`` (the add-on imports it relatively, so no top-level ``core``
module ever lands in Blender's Python), then runs ``blender_ext.py build`` and ``validate`` from the
CLI shipped inside PyPI bpy (``<site-packages>/bpy/<ver>/scripts/addons_core/bl_pkg/cli``).

    python blender_scripts/build_extension.py                 # dist/analytic_spheres-<ver>.zip
    python blender_scripts/build_extension.py --with-embreex  # a zip per platform with embreex
    python blender_scripts/build_extension.py --with-embreex --platforms linux-x64

With ``--with-embreex`` the embreex wheels of every platform they exist for on PyPI (linux-x64,
windows-x64, macos-arm64, macos-x64; or those of ``--platforms``) are downloaded with ``pip
download --only-binary=:all: --platform ... --python-version 3.11`` (into ``--wheel-cache``),
listed in the manifest's ``platforms`` and ``wheels`` and built per platform as Blender's
``extension build --split-platforms`` does: ``dist/analytic_spheres-<ver>-embreex-<platform>.zip``,
each with its own platform and wheel only. A platform whose wheel cannot be fetched is named
in a warning line and left out; the others are built. Every zip is validated by Blender's CLI.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ADDON_DIR = REPO / "addon"
CORE_DIR = REPO / "core"
EMBREEX = "embreex==4.4.0.post1"
# Blender platform -> (pip --platform tag, wheel file-name glob) of embreex 4.4.0.post1 (cp311).
EMBREEX_PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", "*manylinux*x86_64*.whl"),
    "windows-x64": ("win_amd64", "*win_amd64.whl"),
    "macos-arm64": ("macosx_13_0_arm64", "*macosx*arm64.whl"),
    "macos-x64": ("macosx_13_0_x86_64", "*macosx*x86_64.whl"),
}
ABSOLUTE_CORE_IMPORT = re.compile(r"^\s*(from\s+core[\s.]|import\s+core\b)", re.MULTILINE)


class BuildError(Exception):
    """A build step failed; the message is one line for the user."""


def find_extension_cli() -> Path:
    """The blender_ext.py shipped inside the installed PyPI bpy (without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("PyPI bpy is not installed in this Python (pip install bpy==5.0.1)")
    for location in spec.submodule_search_locations:
        found = sorted(Path(location).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if found:
            return found[-1]
    raise BuildError(
        "bpy is installed but its extension CLI (bl_pkg/cli/blender_ext.py) is missing"
    )


def read_manifest() -> dict:
    """The add-on's manifest as a dict."""
    with open(ADDON_DIR / "blender_manifest.toml", "rb") as f:
        return tomllib.load(f)


def copy_python_tree(source: Path, target: Path) -> None:
    """Copy a package folder without caches."""
    shutil.copytree(
        source, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache")
    )


def check_relative_imports(core_copy: Path) -> None:
    """Vendored core must import itself relatively (``from .x import``), never ``core.x``."""
    for path in sorted(core_copy.rglob("*.py")):
        if ABSOLUTE_CORE_IMPORT.search(path.read_text(encoding="utf-8")):
            raise BuildError(
                f"core/{path.relative_to(core_copy)} imports 'core' absolutely; "
                "use a relative import so the vendored copy works inside the extension"
            )


def stage(staging: Path, wheels: list[Path], platforms: list[str]) -> Path:
    """Write the package source tree (add-on + vendored core [+ wheels]) under ``staging``."""
    package = staging / "analytic_spheres"
    copy_python_tree(ADDON_DIR, package)
    if (package / "core").exists():
        raise BuildError("addon/core exists; core/ is vendored by the build, remove addon/core")
    copy_python_tree(CORE_DIR, package / "core")
    check_relative_imports(package / "core")
    if wheels:
        (package / "wheels").mkdir()
        for wheel in wheels:
            shutil.copy2(wheel, package / "wheels" / wheel.name)
        manifest = (package / "blender_manifest.toml").read_text(encoding="utf-8")
        wheel_list = ", ".join(f'"./wheels/{w.name}"' for w in wheels)
        platform_list = ", ".join(f'"{p}"' for p in platforms)
        # Top-level keys must come before the first [table] of the TOML file.
        head, sep, tail = manifest.partition("\n[")
        manifest = (
            f"{head.rstrip()}\n\nplatforms = [{platform_list}]\nwheels = [{wheel_list}]\n"
            f"{sep}{tail}"
        )
        (package / "blender_manifest.toml").write_text(manifest, encoding="utf-8")
    return package


def download_embreex(platforms: list[str], cache: Path) -> tuple[dict, list[str]]:
    """({platform: its embreex cp311 wheel}, [platforms whose wheel could not be fetched]):
    pip download per Blender platform, cached in ``cache``."""
    cache.mkdir(parents=True, exist_ok=True)
    wheels, missing = {}, []
    for platform in platforms:
        tag, pattern = EMBREEX_PLATFORMS[platform]
        found = sorted(cache.glob(f"embreex-4.4.0.post1-cp311-cp311-{pattern}"))
        if not found:
            fetched = pip_download(tag, cache)
            found = sorted(cache.glob(f"embreex-4.4.0.post1-cp311-cp311-{pattern}"))
            if not fetched or not found:
                missing.append(platform)
                continue
        wheels[platform] = found[-1]
    return wheels, missing


def pip_download(tag: str, cache: Path) -> bool:
    """``pip download`` the embreex cp311 wheel of pip platform ``tag`` into ``cache``; whether
    pip succeeded."""
    command = [
        sys.executable, "-m", "pip", "download", EMBREEX, "--only-binary=:all:",
        "--platform", tag, "--python-version", "3.11", "--no-deps", "-d", str(cache),
    ]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True).returncode == 0


def warn(line: str) -> None:
    """One ``warning: ...`` line on stderr (the build goes on)."""
    print(f"warning: {line}", file=sys.stderr, flush=True)


def check_split_zip(path: Path, platform: str, wheel: Path) -> None:
    """BuildError unless the zip of ``platform`` declares that platform only, lists its own
    wheel only and bundles it only (Blender's --split-platforms writes the zip's own platforms
    and wheels into the manifest's [build.generated] table, which Blender reads first)."""
    with zipfile.ZipFile(path) as archive:
        names = [n for n in archive.namelist() if n.startswith("wheels/")]
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode("utf-8"))
    own = {**manifest, **manifest.get("build", {}).get("generated", {})}
    declared, listed = own.get("platforms"), own.get("wheels")
    expected = f"wheels/{wheel.name}"
    if declared != [platform] or listed != [f"./{expected}"] or names != [expected]:
        raise BuildError(
            f"{path.name}: expected platform {platform} with {wheel.name} only; got platforms "
            f"{declared}, wheels {listed}, files {names}"
        )


def run_cli(cli: Path, *args: str) -> str:
    """Run Blender's extension CLI with this Python; its output on success, BuildError else."""
    result = subprocess.run([sys.executable, str(cli), *args], capture_output=True, text=True)
    output = (result.stdout + result.stderr).strip()
    if result.returncode != 0:
        last = output.splitlines()[-1] if output else f"exit code {result.returncode}"
        raise BuildError(f"blender_ext {args[0]} failed: {last}")
    return output


def build(
    output_dir: Path, with_embreex: bool, platforms: list[str], wheel_cache: Path
) -> list[Path]:
    """Build (and validate) the extension zip(s); returns their paths."""
    cli = find_extension_cli()
    manifest = read_manifest()
    version = manifest["version"]
    output_dir.mkdir(parents=True, exist_ok=True)
    wheels = {}
    if with_embreex:
        wheels, missing = download_embreex(platforms, wheel_cache)
        for platform in missing:
            tag = EMBREEX_PLATFORMS[platform][0]
            warn(f"no embreex wheel could be fetched for {platform} ({tag}): its zip is not built")
        if not wheels:
            raise BuildError("no embreex wheel could be fetched for any platform asked for")
        platforms = list(wheels)
    with tempfile.TemporaryDirectory(prefix="analytic_spheres_build_") as tmp:
        package = stage(Path(tmp), list(wheels.values()), platforms if with_embreex else [])
        if with_embreex:
            # --split-platforms appends "-<platform>" (with "_" for "-") to the file name.
            target = Path(tmp) / "out"
            target.mkdir()
            run_cli(
                cli, "build", "--source-dir", str(package), "--output-dir", str(target),
                "--split-platforms",
            )  # fmt: skip
            zips = []
            for platform, wheel in wheels.items():
                tag = platform.replace("-", "_")  # as --split-platforms names its zips
                built = target / f"{manifest['id']}-{version}-{tag}.zip"
                if not built.is_file():
                    raise BuildError(f"blender_ext build wrote no zip for {platform}")
                check_split_zip(built, platform, wheel)
                final = output_dir / f"{manifest['id']}-{version}-embreex-{tag}.zip"
                shutil.move(built, final)
                zips.append(final)
        else:
            final = output_dir / f"{manifest['id']}-{version}.zip"
            run_cli(cli, "build", "--source-dir", str(package), "--output-filepath", str(final))
            zips = [final]
    for path in zips:
        run_cli(cli, "validate", str(path))
    return zips


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=REPO / "dist")
    parser.add_argument(
        "--with-embreex", action="store_true", help="bundle the embreex wheel (manifest wheels)"
    )
    parser.add_argument(
        "--platforms",
        default="all",
        help=f"with --with-embreex: comma-separated, or 'all' (the default: "
        f"{', '.join(EMBREEX_PLATFORMS)})",
    )
    parser.add_argument("--wheel-cache", type=Path, default=REPO / "build" / "wheels")
    args = parser.parse_args(argv)
    platforms = list(EMBREEX_PLATFORMS) if args.platforms == "all" else args.platforms.split(",")
    unknown = [p for p in platforms if p not in EMBREEX_PLATFORMS]
    if unknown:
        print(f"error: unknown platform {unknown[0]!r}", file=sys.stderr)
        return 2
    try:
        zips = build(args.output_dir, args.with_embreex, platforms, args.wheel_cache)
    except (BuildError, OSError, KeyError, tomllib.TOMLDecodeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for path in zips:
        print(f"built and validated {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
