"""compare.py (the README's demo command) end to end on a small demo render."""

from __future__ import annotations

import json

import pytest

pytestmark = [pytest.mark.bpy, pytest.mark.embreex]

pytest.importorskip("bpy")
pytest.importorskip("embreex")


def test_demo_comparison_writes_images_report_and_summary(script, tmp_path):
    out = tmp_path / "demo"
    result = script(
        "compare.py", "--output-dir", out, "--resolution", "96x54", "--tessellation", "8x4"
    )
    assert result.returncode == 0, result.stderr
    from blender_scripts.compare import OUTPUT_FILES

    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)
    report = json.loads((out / "report.json").read_text())
    from core.compare.report import REPORT_FIELDS

    for section, fields in REPORT_FIELDS.items():
        for name in fields:
            assert name in report[section], (section, name)
    assert report["spheres_found"] == 336
    assert report["depth_error"]["bound_violations"] == 0
    assert report["radial"]["violations"] == 0
    assert 0.5 < report["silhouette"]["iou"] < 1.0  # 8x4 meshes are visibly smaller
    for word in ("spheres found: 336", "IoU", "depth error", "normal error"):
        assert word in result.stdout
