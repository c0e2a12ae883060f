"""Shared by every test folder: tests/ itself on sys.path for the helpers kept here (exr.py, the
OpenEXR reader), and the markers: a test marked ``bpy`` or ``embreex`` (pyproject.toml) is
skipped, with the reason, where that module cannot be imported; ``-m "not cycles"`` leaves out
the renders against Cycles. Each folder's conftest.py adds its own fixtures."""

import importlib.util
import sys
from pathlib import Path

import pytest

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)

#: marker -> the module it needs
NEEDS = {"bpy": "bpy", "embreex": "embreex"}


def pytest_collection_modifyitems(config, items):
    missing = {m: module for m, module in NEEDS.items() if importlib.util.find_spec(module) is None}
    for item in items:
        for marker, module in missing.items():
            if item.get_closest_marker(marker) is not None:
                item.add_marker(pytest.mark.skip(reason=f"needs {module}, which is not installed"))
