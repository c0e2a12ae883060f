"""Is this mesh a set of spheres? Bulk numpy tests on a mesh's vertices, edges and faces.

A connected component of a mesh is a sphere when (all in the mesh's local space):

1. all its vertices lie on one sphere: centre and radius fitted (algebraic least squares, then
   radius = mean distance), max |distance - radius| <= tolerance * radius;
2. it is a closed surface: every edge of it is shared by exactly two faces;
3. the surface goes around the centre once: the faces' signed solid angles seen from the centre
   sum to ±4π (a hemisphere, a flat-capped or double-layered patch fail);
4. every face's plane is at least ``MIN_FACE_HEIGHT * radius`` from the centre: the mesh
   approximates the sphere at least as well as an icosahedron (0.795), so a cube (0.577) or an
   octahedron, whose corners also lie on a sphere, is not taken for one.

A mesh is analytic when every component passes (an array modifier's copies are components).
The radius is the one the vertices lie on: the mesh is inscribed in the analytic sphere.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

MIN_FACE_HEIGHT = 0.75
SOLID_ANGLE_TOLERANCE = 1e-3  # relative to 4π


@dataclass
class MeshArrays:
    """A mesh in plain arrays: vertices (V, 3) float64, edges (E, 2) int, loop_vertex (L,) int,
    loop_edge (L,) int, loop_start (F,) int, loop_total (F,) int."""

    vertices: np.ndarray
    edges: np.ndarray
    loop_vertex: np.ndarray
    loop_edge: np.ndarray
    loop_start: np.ndarray
    loop_total: np.ndarray


def content_key(m: MeshArrays) -> tuple:
    """A key equal for meshes with identical geometry and topology (copies of one mesh)."""
    digest = hashlib.blake2b(digest_size=16)
    for array in (m.vertices, m.edges, m.loop_vertex, m.loop_edge, m.loop_start):
        digest.update(np.ascontiguousarray(array).tobytes())
    return (len(m.vertices), len(m.edges), len(m.loop_start), digest.hexdigest())


@dataclass
class SphereFit:
    """Spheres found in one mesh (local space): centers (K, 3), radii (K,); ``reason`` is empty
    when the mesh is analytic, else a short explanation why not (then K may be 0); labels (V,)
    int: the sphere of each vertex (-1: none), None where not known."""

    centers: np.ndarray
    radii: np.ndarray
    reason: str = ""
    labels: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return not self.reason and len(self.radii) > 0


def connected_components(n_vertices: int, edges: np.ndarray) -> np.ndarray:
    """(V,) int component label per vertex (0..K-1, in order of first vertex): hook-and-shortcut
    label propagation over edges (E, 2), O(log) rounds of vectorised work."""
    parent = np.arange(n_vertices)
    if len(edges):
        a, b = edges[:, 0].astype(np.int64), edges[:, 1].astype(np.int64)
        while True:
            pa, pb = parent[a], parent[b]
            differ = pa != pb
            if not differ.any():
                break
            lo, hi = np.minimum(pa[differ], pb[differ]), np.maximum(pa[differ], pb[differ])
            np.minimum.at(parent, hi, lo)
            while True:  # shortcut: point every vertex at its root
                grand = parent[parent]
                if np.array_equal(grand, parent):
                    break
                parent = grand
    _, labels = np.unique(parent, return_inverse=True)
    return labels.reshape(-1)


def fit_spheres(points: np.ndarray, labels: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares sphere per label: points (V, 3), labels (V,) in 0..k-1 ->
    centers (k, 3), radii (k,) (mean distance to the centre). Coordinates are taken relative to
    each group's mean so that far-off meshes keep their precision."""
    counts = np.bincount(labels, minlength=k).astype(np.float64)
    mean = np.stack([np.bincount(labels, points[:, i], k) for i in range(3)], 1)
    mean /= np.maximum(counts, 1)[:, None]
    p = points - mean[labels]
    # |p|^2 = 2 c.p + s with s = r^2 - |c|^2: normal equations of [2p, 1] x = |p|^2.
    design = np.concatenate([2 * p, np.ones((len(p), 1))], axis=1)  # (V, 4)
    rhs = np.einsum("ij,ij->i", p, p)
    normal = np.empty((k, 4, 4))
    for i in range(4):
        for j in range(i, 4):
            normal[:, i, j] = normal[:, j, i] = np.bincount(labels, design[:, i] * design[:, j], k)
    right = np.stack([np.bincount(labels, design[:, i] * rhs, k) for i in range(4)], 1)
    solution = np.einsum("kij,kj->ki", np.linalg.pinv(normal), right)
    centers = mean + solution[:, :3]
    distance = np.linalg.norm(points - centers[labels], axis=1)
    radii = np.bincount(labels, distance, k) / np.maximum(counts, 1)
    return centers, radii


def _fan_triangles(m: MeshArrays) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangulation of every face: (T, 3) vertex indices and (T,) face index."""
    face_of_loop = np.repeat(np.arange(len(m.loop_start)), m.loop_total)
    position = np.arange(len(m.loop_vertex)) - m.loop_start[face_of_loop]
    middle = (position >= 1) & (position <= m.loop_total[face_of_loop] - 2)
    second = np.flatnonzero(middle)
    faces = face_of_loop[second]
    first = m.loop_start[faces]
    tris = np.stack([m.loop_vertex[first], m.loop_vertex[second], m.loop_vertex[second + 1]], 1)
    return tris, faces


def _solid_angles(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Signed solid angle (sr) of triangles (T, 3)-corner arrays seen from the origin
    (Van Oosterom & Strackee)."""
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    return 2.0 * np.arctan2(numerator, denominator)


def detect_spheres(m: MeshArrays, tolerance: float) -> SphereFit:
    """The spheres of mesh ``m`` if it is made of spheres only (see module doc), else a reason."""
    empty = SphereFit(np.zeros((0, 3)), np.zeros(0))
    nv = len(m.vertices)
    if nv == 0:
        return SphereFit(empty.centers, empty.radii, "no vertices")
    if nv < 4:
        return SphereFit(empty.centers, empty.radii, f"only {nv} vertices")
    # Fast path: all vertices on one sphere -> one component, no labelling needed.
    labels = np.zeros(nv, np.int64)
    centers, radii = fit_spheres(m.vertices, labels, 1)
    distance = np.linalg.norm(m.vertices - centers[0], axis=1)
    k = 1
    if not np.max(np.abs(distance - radii[0])) <= tolerance * radii[0]:
        labels = connected_components(nv, m.edges)
        k = int(labels.max()) + 1
        counts = np.bincount(labels, minlength=k)
        if counts.min() < 4:
            return SphereFit(empty.centers, empty.radii, "a part with fewer than 4 vertices")
        centers, radii = fit_spheres(m.vertices, labels, k)
    if not np.all(np.isfinite(radii)) or radii.min() <= 0:
        return SphereFit(empty.centers, empty.radii, "vertices do not span a sphere")
    distance = np.linalg.norm(m.vertices - centers[labels], axis=1)
    deviation = np.zeros(k)
    np.maximum.at(deviation, labels, np.abs(distance - radii[labels]))
    worst = float(np.max(deviation / radii))
    if worst > tolerance:
        return SphereFit(
            centers, radii, f"vertices off the sphere by {worst:.2g} x radius (> {tolerance:g})"
        )
    # Closed: every edge used by exactly two faces.
    faces_per_edge = np.bincount(m.loop_edge, minlength=len(m.edges))
    if len(m.loop_start) == 0 or np.any(faces_per_edge != 2):
        return SphereFit(centers, radii, "not a closed surface (open or non-manifold edges)")
    tris, tri_face = _fan_triangles(m)
    part = labels[tris[:, 0]]
    corners = [m.vertices[tris[:, j]] - centers[part] for j in range(3)]
    omega = np.bincount(part, _solid_angles(*corners), k)
    if np.any(np.abs(np.abs(omega) - 4 * np.pi) > SOLID_ANGLE_TOLERANCE * 4 * np.pi):
        return SphereFit(centers, radii, "the surface does not enclose the fitted centre once")
    # Face planes: Newell normal of the fan, distance of the plane from the centre.
    cross = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    n_faces = len(m.loop_start)
    normal = np.stack([np.bincount(tri_face, cross[:, i], n_faces) for i in range(3)], 1)
    length = np.linalg.norm(normal, axis=1)
    used = length > 0
    face_first = m.loop_vertex[m.loop_start][used]
    face_part = labels[face_first]
    offset = m.vertices[face_first] - centers[face_part]
    height = np.abs(np.einsum("ij,ij->i", normal[used], offset)) / length[used]
    ratio = height / radii[face_part]
    if ratio.min() < MIN_FACE_HEIGHT:
        return SphereFit(
            centers,
            radii,
            f"faces too coarse for a sphere (a face plane at {ratio.min():.2f} x radius)",
        )
    return SphereFit(centers, radii, labels=labels)


def enclosing_spheres(m: MeshArrays) -> SphereFit:
    """For the "Always analytic" override: per component, the fitted centre and the radius that
    encloses all its vertices (a component of fewer than 4 vertices: its centroid)."""
    nv = len(m.vertices)
    if nv == 0:
        return SphereFit(np.zeros((0, 3)), np.zeros(0), "no vertices")
    labels = connected_components(nv, m.edges)
    k = int(labels.max()) + 1
    counts = np.bincount(labels, minlength=k)
    centers, _ = fit_spheres(m.vertices, labels, k)
    centroid = np.stack([np.bincount(labels, m.vertices[:, i], k) for i in range(3)], 1)
    centroid /= counts[:, None]
    bad = (counts < 4) | ~np.all(np.isfinite(centers), axis=1)
    centers[bad] = centroid[bad]
    radii = np.zeros(k)
    np.maximum.at(radii, labels, np.linalg.norm(m.vertices - centers[labels], axis=1))
    keep = radii > 0
    if not keep.any():
        return SphereFit(np.zeros((0, 3)), np.zeros(0), "all vertices in one point")
    renumber = np.where(keep, np.cumsum(keep) - 1, -1)
    return SphereFit(centers[keep], radii[keep], labels=renumber[labels])
