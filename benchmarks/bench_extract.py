"""Extraction speed: 10 k sphere objects and 1 M geometry-nodes instances (PyPI bpy).

    python benchmarks/bench_extract.py [--objects 10000] [--instances 1000000]

Builds the extension zip, installs it into a temporary extension repository, builds each scene
in code and times ``extract`` (best of --repeat), next to the peer measured in the same run:
the bare ``depsgraph.object_instances`` loop that copies every instance's ``matrix_world`` (the
least any per-instance extractor pays).
"""

import argparse
import importlib
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "blender_scripts"))
import build_extension  # noqa: E402

sys.path.pop(0)


def install(tmp: Path):
    """Build and install the zip; returns the add-on's extract module."""
    import bpy

    (zip_path,) = build_extension.build(tmp / "dist", False, [], tmp / "wheels")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    repo_dir = tmp / "extensions"
    repo_dir.mkdir()
    module = "analytic_spheres_bench"
    bpy.context.preferences.extensions.repos.new(
        name=module, module=module, custom_directory=str(repo_dir)
    )
    result = bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo=module, enable_on_install=True
    )
    if result != {"FINISHED"}:
        raise SystemExit("error: could not install the extension zip")
    return importlib.import_module(f"bl_ext.{module}.analytic_spheres.extract")


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return min(times), value


def iterate_instances(depsgraph):
    import numpy as np

    matrices = [np.array(inst.matrix_world) for inst in depsgraph.object_instances]
    return len(matrices)


def camera():
    import bpy

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam


def objects_scene(n: int, linked: bool):
    import bpy

    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
    camera()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.4)
    first = bpy.context.object
    collection = bpy.context.scene.collection
    side = int(n**0.5) + 1
    for i in range(1, n):
        obj = first.copy()
        if not linked:
            obj.data = first.data.copy()
        obj.location = (i % side, i // side, 0)
        collection.objects.link(obj)


def instances_scene(n: int):
    import bpy

    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
    camera()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=0.4)
    ball = bpy.context.object
    ball.hide_render = True
    host = bpy.data.objects.new("Host", bpy.data.meshes.new("Host"))
    bpy.context.scene.collection.objects.link(host)
    modifier = host.modifiers.new("GN", "NODES")
    tree = bpy.data.node_groups.new("instances", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    modifier.node_group = tree
    grid = tree.nodes.new("GeometryNodeMeshGrid")
    side = int(n**0.5)
    grid.inputs["Vertices X"].default_value = side
    grid.inputs["Vertices Y"].default_value = n // side
    grid.inputs["Size X"].default_value = grid.inputs["Size Y"].default_value = float(side)
    on_points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = ball
    output = tree.nodes.new("NodeGroupOutput")
    tree.links.new(grid.outputs["Mesh"], on_points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs[0], output.inputs[0])
    return side * (n // side)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=10_000)
    parser.add_argument("--instances", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    if args.objects < 1 or args.instances < 1 or args.repeat < 1:
        print("error: counts must be >= 1", file=sys.stderr)
        return 2
    import bpy

    with tempfile.TemporaryDirectory() as tmp:
        extract = install(Path(tmp)).extract
        for linked in (True, False):
            objects_scene(args.objects, linked)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            ours, found = best(lambda d=depsgraph: extract(d), args.repeat)
            peer, _ = best(lambda d=depsgraph: iterate_instances(d), args.repeat)
            kind = "linked duplicates" if linked else "unique meshes"
            print(
                f"{args.objects} sphere objects ({kind}): extract {ours:.3f} s "
                f"({found.primitive_count} spheres), instance loop {peer:.3f} s, "
                f"ratio {ours / peer:.2f}"
            )
        n = instances_scene(args.instances)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        ours, found = best(lambda: extract(depsgraph), args.repeat)
        peer, count = best(lambda: iterate_instances(depsgraph), 1)
        print(
            f"{n} geometry-nodes instances: extract {ours:.3f} s ({found.primitive_count} "
            f"spheres, {found.bulk_instances} read in bulk), instance loop {peer:.3f} s "
            f"({count} entries), speed-up {peer / ours:.1f}x"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
