"""Small meshes as core.detect.spherefit.MeshArrays, built with numpy (no Blender): UV spheres with
Blender's face layout, platonic solids, a hemisphere."""

import numpy as np

from core.detect.spherefit import MeshArrays


def polygon_mesh(vertices, face_groups) -> MeshArrays:
    """MeshArrays of vertices (V, 3) and faces given as groups of equal-sided faces, each an
    (F_i, n_i) int array of vertex indices (counter-clockwise seen from outside)."""
    groups = [np.asarray(g, np.int64).reshape(len(g), -1) for g in face_groups if len(g)]
    loop_vertex = np.concatenate([g.ravel() for g in groups])
    loop_next = np.concatenate([np.roll(g, -1, axis=1).ravel() for g in groups])
    loop_total = np.concatenate([np.full(len(g), g.shape[1]) for g in groups])
    loop_start = np.cumsum(loop_total) - loop_total
    pairs = np.sort(np.stack([loop_vertex, loop_next], 1), axis=1)
    edges, loop_edge = np.unique(pairs, axis=0, return_inverse=True)
    return MeshArrays(
        np.asarray(vertices, np.float64),
        edges.astype(np.int32),
        loop_vertex.astype(np.int32),
        loop_edge.reshape(-1).astype(np.int32),
        loop_start.astype(np.int32),
        loop_total.astype(np.int32),
    )


def uv_sphere(segments: int, rings: int, radius=1.0, center=(0, 0, 0)) -> MeshArrays:
    """Blender's UV sphere: 2 poles, rings - 1 rings of ``segments`` vertices, pole triangle
    fans and quads."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack(
        np.broadcast_arrays(
            np.sin(theta)[:, None] * np.sin(phi),
            np.sin(theta)[:, None] * np.cos(phi),
            np.cos(theta)[:, None],
        ),
        axis=-1,
    ).reshape(-1, 3)
    unit = np.concatenate([[[0, 0, 1.0]], ring, [[0, 0, -1.0]]])
    south = len(unit) - 1
    j = np.arange(segments)
    j1 = (j + 1) % segments

    def vid(k, jj):
        return 1 + (k - 1) * segments + jj

    top = np.stack([vid(1, j), np.zeros(segments, np.int64), vid(1, j1)], -1)
    bottom = np.stack([np.full(segments, south), vid(rings - 1, j), vid(rings - 1, j1)], -1)
    k = np.arange(1, rings - 1)[:, None]
    quads = np.stack([vid(k + 1, j), vid(k, j), vid(k, j1), vid(k + 1, j1)], -1).reshape(-1, 4)
    return polygon_mesh(unit * radius + np.asarray(center, float), [top, quads, bottom])


def cube(half=1.0) -> MeshArrays:
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    return polygon_mesh(v, [faces])


def octahedron() -> MeshArrays:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    faces = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    return polygon_mesh(v, [faces])


def icosahedron() -> MeshArrays:
    t = (1 + 5**0.5) / 2
    v = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        float,
    )  # fmt: skip
    faces = [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
        [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
        [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ]  # fmt: skip
    return polygon_mesh(v / np.linalg.norm(v[0]), [faces])


def hemisphere(segments=16, rings=8) -> MeshArrays:
    """The upper half of a UV sphere (rings even): open along the equator."""
    full = uv_sphere(segments, rings)
    keep_vertex = full.vertices[:, 2] > -1e-9
    starts, totals = full.loop_start, full.loop_total
    faces = [full.loop_vertex[s : s + t] for s, t in zip(starts, totals, strict=True)]
    kept = [f for f in faces if keep_vertex[f].all()]
    remap = np.cumsum(keep_vertex) - 1
    tris = [remap[f] for f in kept if len(f) == 3]
    quads = [remap[f] for f in kept if len(f) == 4]
    return polygon_mesh(full.vertices[keep_vertex], [tris, quads])


def merged(*meshes: MeshArrays) -> MeshArrays:
    """Several meshes as one (disjoint components)."""
    offset_v = np.cumsum([0] + [len(m.vertices) for m in meshes])[:-1]
    offset_e = np.cumsum([0] + [len(m.edges) for m in meshes])[:-1]
    offset_l = np.cumsum([0] + [len(m.loop_vertex) for m in meshes])[:-1]
    return MeshArrays(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.edges + o for m, o in zip(meshes, offset_v, strict=True)]),
        np.concatenate([m.loop_vertex + o for m, o in zip(meshes, offset_v, strict=True)]),
        np.concatenate([m.loop_edge + o for m, o in zip(meshes, offset_e, strict=True)]),
        np.concatenate([m.loop_start + o for m, o in zip(meshes, offset_l, strict=True)]),
        np.concatenate([m.loop_total for m in meshes]),
    )
