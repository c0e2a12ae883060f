"""blender_scripts/sweep.py end to end on a tiny view (real embreex, matplotlib)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

pytest.importorskip("embreex")
pytest.importorskip("matplotlib")

SCRIPT = Path(__file__).resolve().parents[2] / "blender_scripts" / "sweep.py"


def run(*args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_sweep_writes_csv_plot_and_reports(tmp_path):
    out = tmp_path / "sweep"
    done = run("-o", out, "--spheres", 3, "--resolution", "64x36", "--max-segments", 32)
    assert done.returncode == 0, done.stderr
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["segments"]), int(r["rings"])) for r in rows] == [(8, 4), (16, 8), (32, 16)]
    for r in rows:
        assert 0 < float(r["radial_max_rel"]) <= float(r["radial_bound_rel"])
        assert float(r["depth_interior_max_rel"]) <= float(r["depth_interior_bound_rel"])
        assert int(r["radial_violations"]) == 0 and int(r["depth_violations"]) == 0
        assert float(r["mesh_trace_s"]) > 0 and float(r["analytic_trace_s"]) > 0
    errors = [float(r["depth_p95_rel"]) for r in rows]
    assert errors[0] > errors[1] > errors[2]  # finer meshes are closer to the sphere
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    reports = json.loads((out / "sweep.json").read_text())
    assert len(reports["runs"]) == 3 and reports["scene"]["spheres"] == 3


def test_sweep_rejects_bad_options_in_one_line(tmp_path):
    done = run("-o", tmp_path, "--min-segments", 4)
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and "min-segments" in done.stderr
    assert not list(tmp_path.iterdir())
