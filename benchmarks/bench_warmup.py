"""The compiled kernels' start: the cold compile and a warm cache's extra cost on a first frame.

    python benchmarks/bench_warmup.py            # 3 fresh processes per case
    python benchmarks/bench_warmup.py --runs 5 --spheres 100000

Each run is a fresh Python process with ``NUMBA_CACHE_DIR`` set to a temporary folder: the
first finds it empty (numba compiles every kernel: the cold case), the later ones find the
kernels there (the warm case). A process times ``import numba``, ``core.kernels.warmup.
warm_up()`` (the kernels' modules; on a cold cache its 16x16 renders compile them all), then the
same frame twice (bench_render.py's scene at 640x360); the extra start of its first frame is
import + warm-up + (first frame - second frame). The peer: the same warm process without the
warm-up, where the first frame pays the import and the cache load itself.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

RUN = """
import json, sys, time
sys.path[:0] = [{root!r}, {benchmarks!r}]
from bench_render import core_scene
import dataclasses
from core.render import render
from core.scene import RenderSettings
scene = core_scene({spheres})
camera = dataclasses.replace(scene.camera, resolution_x=640, resolution_y=360)
scene = dataclasses.replace(scene, camera=camera)
settings = RenderSettings(passes=("combined",))
out = {{}}
start = time.perf_counter()
import numba
out["import_numba"] = time.perf_counter() - start
if {warm}:
    from core.kernels.warmup import warm_up
    start = time.perf_counter()
    done = warm_up()
    out["warm_up"] = time.perf_counter() - start
    out["compiled"] = done.compiled
frames = []
for _ in range(2):
    start = time.perf_counter()
    render(scene, settings)
    frames.append(time.perf_counter() - start)
out["first_frame"], out["second_frame"] = frames
out["extra_start"] = out["import_numba"] + out.get("warm_up", 0.0) + frames[0] - frames[1]
print(json.dumps(out))
"""


def run(cache: str, spheres: int, warm: bool) -> dict:
    code = RUN.format(
        root=ROOT, benchmarks=os.path.join(ROOT, "benchmarks"), spheres=spheres, warm=warm
    )
    environ = {**os.environ, "NUMBA_CACHE_DIR": cache}
    environ.pop("ANALYTIC_SPHERES_KERNELS", None)
    done = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(done.stderr)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="warm processes per case")
    parser.add_argument("--spheres", type=int, default=1000)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        cold = run(cache, args.spheres, True)
        warm = [run(cache, args.spheres, True) for _ in range(args.runs)]
        lazy = [run(cache, args.spheres, False) for _ in range(args.runs)]

    def median(runs, key):
        return round(statistics.median(r[key] for r in runs), 3)

    keys = ("import_numba", "warm_up", "first_frame", "second_frame", "extra_start")
    report = {
        "spheres": args.spheres,
        "cold": {k: round(v, 3) if isinstance(v, float) else v for k, v in cold.items()},
        "warm (median)": {k: median(warm, k) for k in keys},
        "warm, compiled": [r["compiled"] for r in warm],
        "warm without warm-up (median)": {k: median(lazy, k) for k in keys if k != "warm_up"},
        "warm extra start, each run": [round(r["extra_start"], 3) for r in warm],
        "target: warm extra start < 0.5 s in every run": all(r["extra_start"] < 0.5 for r in warm),
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
