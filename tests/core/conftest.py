"""The core's tests (no Blender): tests/core on sys.path for the references kept here
(reference.py: exact roots and error bounds; mesh_arrays.py: numpy meshes), which the test
folders below it share."""

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
