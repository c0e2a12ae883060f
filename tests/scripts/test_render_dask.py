"""render.py --dask: the tiles rendered by Dask worker processes give the local render's pixels,
and a worker that cannot load the scene ends the script with one line, not a hang."""

from __future__ import annotations

import time

import numpy as np
import pytest
from exr import read_exr
from script_helpers import make_sphere_blend

pytestmark = pytest.mark.bpy

pytest.importorskip("bpy")
pytest.importorskip("dask.distributed")


#: A Dask worker preload that makes ``analytic_spheres`` unimportable in the worker, as in a
#: worker process that has no Blender (the reviewer's ``No module named '_bpy'``).
BLOCKING_PRELOAD = """
import sys


class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "analytic_spheres":
            raise ModuleNotFoundError("No module named '_bpy'", name="_bpy")
        return None


sys.meta_path.insert(0, Block())
"""


def test_dask_local_cluster_render_equals_local_render(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "ball.blend", resolution=(17, 13))
    local, dask = tmp_path / "local.exr", tmp_path / "dask.exr"
    passes = ("--passes", "depth,index")
    result = script("render.py", blend, "-o", local, *passes, "--quiet")
    assert result.returncode == 0, result.stderr
    result = script("render.py", blend, "-o", dask, *passes, "--dask", "local:1", timeout=120)
    assert result.returncode == 0, result.stderr
    a, b = read_exr(local), read_exr(dask)
    assert sorted(a) == sorted(b)
    assert (a["ViewLayer.Depth.Z"] < 1e9).sum() > 20  # the sphere is in the picture
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_dask_worker_that_cannot_load_the_scene_ends_with_one_line(script, tmp_path):
    blend = make_sphere_blend(tmp_path / "ball.blend", resolution=(9, 9))
    preload = tmp_path / "block_preload.py"
    preload.write_text(BLOCKING_PRELOAD)
    out = tmp_path / "never.png"
    start = time.monotonic()
    result = script(
        "render.py",
        blend,
        "-o",
        out,
        "--dask",
        "local:1",
        "--dask-timeout",
        "4",
        timeout=90,
        env={"DASK_DISTRIBUTED__WORKER__PRELOAD": f'["{preload}"]'},
    )
    assert time.monotonic() - start < 80
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("render.py: error: ") and "Dask" in last, result.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.blend", "block_preload.py"]
