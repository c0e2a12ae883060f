"""sweep.py refuses, in one line and before writing anything, a sweep it cannot finish: too many
triangles for the memory, or no matplotlib for sweep.png."""

from __future__ import annotations

import pytest
from script_helpers import run_script

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]


def test_too_large_max_segments_is_one_line_before_anything_is_written(tmp_path):
    out = tmp_path / "sweep"
    result = run_script(
        "sweep.py", "-o", out, "--spheres", "1000", "--max-segments", "1000000", timeout=60
    )
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sweep.py: error: --max-segments"), lines
    assert "GiB" in lines[0]
    assert not out.exists()


def test_missing_matplotlib_is_one_line_before_anything_is_written(tmp_path):
    shadow = tmp_path / "no_matplotlib" / "matplotlib"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('matplotlib is not installed')\n")
    out = tmp_path / "sweep"
    result = run_script("sweep.py", "-o", out, timeout=60, env={"PYTHONPATH": str(shadow.parent)})
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert lines == ["sweep.py: error: sweep.py draws sweep.png with matplotlib: "
                     "pip install matplotlib"], lines  # fmt: skip
    assert not out.exists()
