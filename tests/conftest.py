"""Shared by every test folder: tests/ itself on sys.path for the helpers kept here (exr.py, the
OpenEXR reader). Each folder's conftest.py adds its own fixtures."""

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
