"""Fixtures of the script tests."""

from __future__ import annotations

import pytest
from script_helpers import run_script


@pytest.fixture
def script():
    """run_script(name, *args) -> CompletedProcess: a blender_scripts/ entry point, run with the
    Python running the tests."""
    return run_script
