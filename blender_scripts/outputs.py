"""The scripts' output files: checked before any work starts, then written whole or not at all.

:func:`atomic_output` writes one file through a temporary name in the same folder and
``os.replace`` once complete; :func:`staged_outputs` makes several files appear together at the
end, or none of them on a failure.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from pathlib import Path

from blender_scripts.cli import ScriptError

IMAGE_FORMATS = {".png": "PNG", ".exr": "OPEN_EXR", ".jpg": "JPEG", ".jpeg": "JPEG"}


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
