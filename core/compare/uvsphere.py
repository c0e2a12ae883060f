"""Blender's UV sphere (``bpy.ops.mesh.primitive_uv_sphere_add``) as arrays, and its error bounds.

Blender's UV sphere with ``segments`` n_s and ``ring_count`` n_r has n_s*(n_r - 1) + 2 vertices on
the sphere: the poles (0, 0, +-r) and n_r - 1 rings at polar angles theta_k = pi*k/n_r, each with
n_s vertices at azimuth phi_j = 2*pi*j/n_s measured from +Y towards +X:

    x = r sin(theta) sin(phi),  y = r sin(theta) cos(phi),  z = r cos(theta).

Faces: n_s triangle fans at the poles and n_s*(n_r - 2) planar quads, wound counter-clockwise seen
from outside (outward normals). Blender's loop triangulation splits quad (a, b, c, d) into
(a, b, c) and (a, c, d); this module emits exactly those triangles, 2*n_s*(n_r - 1) per sphere.
(Blender's vertex *order* is an artifact of its spin + merge steps; ours is regular: north pole,
rings top to bottom with segments inside each ring, south pole.)

Because every face is planar and every vertex lies on the sphere, the mesh is convex and inscribed:
Ball(h_min) inside mesh inside Ball(r), with h_min/r = cos(pi/n_s)*cos(pi/(2 n_r)) (a lower bound
of the distance from the centre to every face plane). The bound functions below follow from it.
"""

from __future__ import annotations

import numpy as np

MIN_SEGMENTS = 3  # Blender's limits for primitive_uv_sphere_add
MIN_RINGS = 3


def _check_counts(segments, rings) -> tuple[int, int]:
    for name, value, low in (("segments", segments, MIN_SEGMENTS), ("rings", rings, MIN_RINGS)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    return int(segments), int(rings)


def uv_sphere_counts(segments: int, rings: int) -> tuple[int, int]:
    """(vertex count, triangle count) of one UV sphere: (n_s*(n_r-1) + 2, 2*n_s*(n_r-1))."""
    segments, rings = _check_counts(segments, rings)
    return segments * (rings - 1) + 2, 2 * segments * (rings - 1)


def unit_uv_sphere(segments: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """One UV sphere of radius 1 at the origin.

    Returns vertices (V, 3) float64 and triangles (T, 3) int64 (indices into vertices, wound
    counter-clockwise seen from outside), V = n_s*(n_r-1) + 2, T = 2*n_s*(n_r-1).
    Vertex layout: 0 = north pole (0, 0, 1); 1 + (k-1)*n_s + j = ring k (1..n_r-1), segment j;
    V-1 = south pole (0, 0, -1).
    """
    n_s, n_r = _check_counts(segments, rings)
    theta = np.pi * np.arange(1, n_r) / n_r
    phi = 2.0 * np.pi * np.arange(n_s) / n_s
    sin_t, cos_t = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack(
        np.broadcast_arrays(sin_t * np.sin(phi), sin_t * np.cos(phi), cos_t), axis=-1
    ).reshape(-1, 3)
    vertices = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    # Exact zeros and ones where Blender has them (sin(pi) etc. are not exactly 0 in floats).
    vertices[np.abs(vertices) < 1e-15] = 0.0

    north, south = 0, len(vertices) - 1
    j = np.arange(n_s)
    j1 = (j + 1) % n_s

    def vid(k, jj):  # vertex id of ring k (1-based), segment jj
        return 1 + (k - 1) * n_s + jj

    # Blender's faces: top fan (v(j,1), pole, v(j+1,1)); quad (v(j,k+1), v(j,k), v(j+1,k),
    # v(j+1,k+1)); bottom fan (pole, v(j,n_r-1), v(j+1,n_r-1)).
    top = np.stack([vid(1, j), np.full(n_s, north), vid(1, j1)], axis=-1)
    bottom = np.stack([np.full(n_s, south), vid(n_r - 1, j), vid(n_r - 1, j1)], axis=-1)
    k = np.arange(1, n_r - 1)[:, None]
    a, b, c, d = vid(k + 1, j), vid(k, j), vid(k, j1), vid(k + 1, j1)
    quads_abc = np.stack([a, b, c], axis=-1).reshape(-1, 3)
    quads_acd = np.stack([a, c, d], axis=-1).reshape(-1, 3)
    quads = np.stack([quads_abc, quads_acd], axis=1).reshape(-1, 3)
    triangles = np.concatenate([top, quads, bottom]).astype(np.int64)
    return vertices, triangles


def uv_spheres(
    centers, radii, segments: int = 32, rings: int = 16, dtype=np.float64
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M UV spheres stacked into one triangle mesh (what Blender makes for each sphere).

    centers (M, 3), radii (M,) > 0 (world units). Returns vertices (M*V, 3) in ``dtype``,
    triangles (M*T, 3) int64 into the stacked vertices, and sphere (M*T,) int64: the sphere each
    triangle belongs to. Sphere i owns vertices [i*V, (i+1)*V) and triangles [i*T, (i+1)*T).
    """
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centers.ndim != 2 or centers.shape[1] != 3:
        raise ValueError(f"centers must have shape (M, 3); got {centers.shape}")
    if radii.shape != (len(centers),):
        raise ValueError(f"radii must have shape ({len(centers)},); got {radii.shape}")
    bad = ~(np.isfinite(centers).all(axis=1) & np.isfinite(radii) & (radii > 0))
    if bad.any():
        raise ValueError(f"sphere {int(np.argmax(bad))} has a non-finite centre or radius <= 0")
    unit_v, unit_t = unit_uv_sphere(segments, rings)
    m, nv, nt = len(centers), len(unit_v), len(unit_t)
    vertices = (centers[:, None, :] + radii[:, None, None] * unit_v[None]).reshape(m * nv, 3)
    offsets = (np.arange(m, dtype=np.int64) * nv)[:, None, None]
    triangles = (unit_t[None] + offsets).reshape(m * nt, 3)
    sphere = np.repeat(np.arange(m, dtype=np.int64), nt)
    return vertices.astype(dtype, copy=False), triangles, sphere


def uv_sphere_vertex_normals(
    segments: int, rings: int, count: int = 1, blender: bool = True
) -> np.ndarray:
    """(count*V, 3) float64 unit vertex normals of ``count`` stacked UV spheres (smooth shading).

    blender=True: what Blender computes for a smooth-shaded UV sphere, the face normals of the
    polygons (quads and pole triangles) around each vertex weighted by the polygon's corner
    angle there (up to 3.5 degrees off the radial direction at 8x4). blender=False: the exact
    sphere normal (the radial direction).
    """
    unit_v, _ = unit_uv_sphere(segments, rings)
    normals = _angle_weighted_normals(unit_v, _polygons(segments, rings)) if blender else unit_v
    return np.tile(normals, (int(count), 1))


def primitive_uv_meshes(centers, radii, ellipsoid_matrices, segments, rings, normals=None):
    """Blender UV-sphere meshes of M spheres and K ellipsoids, each of its own tessellation.

    centers (M, 3), radii (M,): the spheres; ellipsoid_matrices (K, 4, 4): each ellipsoid the unit
    sphere mapped by its matrix; segments, rings (M + K,): the UV sphere of each primitive.
    normals: None (flat shading), "exact" (the surface's own normal at each vertex: the unit
    sphere's by the inverse transpose of the primitive's map) or "blender" (Blender's smooth
    vertex normals, uv_sphere_vertex_normals; spheres keep them as they are, ellipsoids map them
    by the inverse transpose).

    Returns vertices (V, 3), triangles (T, 3) int64, primitive (T,) int64 (spheres 0..M-1,
    ellipsoids M..M+K-1) and corner normals (T, 3, 3) or None. The triangles come grouped by
    (segments, rings) in increasing order, primitives in index order inside a group; with a
    single tessellation they are ``uv_spheres``' triangles.
    """
    if normals not in (None, "exact", "blender"):
        raise ValueError(f"normals must be None, 'exact' or 'blender'; got {normals!r}")
    centers = np.asarray(centers, np.float64).reshape(-1, 3)
    m, k = len(centers), len(ellipsoid_matrices)
    segments = np.asarray(segments, np.int64).reshape(m + k)
    rings = np.asarray(rings, np.int64).reshape(m + k)
    maps = np.zeros((m + k, 3, 4))
    maps[:m, :3, :3] = np.eye(3) * np.asarray(radii, np.float64)[:, None, None]
    maps[:m, :, 3] = centers
    if k:
        maps[m:] = np.asarray(ellipsoid_matrices, np.float64)[:, :3, :]
    vs, ts, prims, corner = [], [], [], []
    base = 0
    for s, r in sorted(set(zip(segments.tolist(), rings.tolist(), strict=True))):
        unit_v, unit_t = unit_uv_sphere(s, r)
        which = np.flatnonzero((segments == s) & (rings == r))
        a = maps[which]  # (n, 3, 4)
        v = np.einsum("nij,vj->nvi", a[:, :, :3], unit_v) + a[:, None, :, 3]
        vs.append(v.reshape(-1, 3))
        offsets = base + len(unit_v) * np.arange(len(which))
        ts.append((unit_t[None] + offsets[:, None, None]).reshape(-1, 3))
        prims.append(np.repeat(which, len(unit_t)))
        base += len(which) * len(unit_v)
        if normals is not None:
            corner.append(_corner_normals(a[:, :, :3], which < m, s, r, unit_v, unit_t, normals))
    return (
        np.concatenate(vs),
        np.concatenate(ts).astype(np.int64),
        np.concatenate(prims).astype(np.int64),
        None if normals is None else np.concatenate(corner),
    )


def _corner_normals(linear, is_sphere, segments, rings, unit_v, unit_t, kind) -> np.ndarray:
    """(n * T, 3, 3) corner normals of n UV spheres of one tessellation mapped by ``linear``."""
    base = unit_v if kind == "exact" else uv_sphere_vertex_normals(segments, rings)
    inv_t = np.linalg.inv(linear).transpose(0, 2, 1)
    n = np.einsum("nij,vj->nvi", inv_t, base)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    if kind == "blender":  # a uniform scale keeps Blender's normals as they are
        n[is_sphere] = base
    return n[:, unit_t].reshape(-1, 3, 3)


def _polygons(segments: int, rings: int) -> list[np.ndarray]:
    """Blender's faces of the unit UV sphere: [(n_s, 3) pole triangles x 2, (n_s*(n_r-2), 4)]."""
    n_s, n_r = _check_counts(segments, rings)
    j = np.arange(n_s)
    j1 = (j + 1) % n_s
    south = n_s * (n_r - 1) + 1

    def vid(k, jj):
        return 1 + (k - 1) * n_s + jj

    top = np.stack([vid(1, j), np.zeros(n_s, np.int64), vid(1, j1)], axis=-1)
    bottom = np.stack([np.full(n_s, south), vid(n_r - 1, j), vid(n_r - 1, j1)], axis=-1)
    k = np.arange(1, n_r - 1)[:, None]
    quads = np.stack([vid(k + 1, j), vid(k, j), vid(k, j1), vid(k + 1, j1)], axis=-1)
    return [top, bottom, quads.reshape(-1, 4)]


def _angle_weighted_normals(vertices: np.ndarray, polygon_groups) -> np.ndarray:
    """Blender's vertex normals: sum over faces of corner angle x face normal, normalised."""
    acc = np.zeros_like(vertices)
    for faces in polygon_groups:
        p = vertices[faces]  # (F, K, 3)
        nxt, prv = np.roll(p, -1, axis=1), np.roll(p, 1, axis=1)
        face_n = np.cross(p[:, 2] - p[:, 0], p[:, -1] - p[:, 1]) if p.shape[1] == 4 else None
        if face_n is None:
            face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
        e_next = nxt - p
        e_prev = prv - p
        e_next /= np.linalg.norm(e_next, axis=-1, keepdims=True)
        e_prev /= np.linalg.norm(e_prev, axis=-1, keepdims=True)
        angle = np.arccos(np.clip(np.einsum("fkj,fkj->fk", e_next, e_prev), -1.0, 1.0))
        np.add.at(acc, faces.reshape(-1), (angle[..., None] * face_n[:, None, :]).reshape(-1, 3))
    return acc / np.linalg.norm(acc, axis=1, keepdims=True)


# --- error bounds (DESIGN.md, "The mesh a UV sphere really is") -----------------------------------


def inscribed_ratio(segments, rings):
    """h_min/r = cos(pi/n_s)*cos(pi/(2 n_r)): a lower bound of the mesh's inscribed radius over r.

    Accepts scalars or arrays (broadcast); returns float64.
    """
    n_s = np.asarray(segments, dtype=np.float64)
    n_r = np.asarray(rings, dtype=np.float64)
    return np.cos(np.pi / n_s) * np.cos(np.pi / (2.0 * n_r))


def radial_gap_bound(segments, rings):
    """Largest radial gap over r: delta/r <= 1 - h_min/r (0.0096 at 32x16, 0.0024 at 64x32)."""
    return 1.0 - inscribed_ratio(segments, rings)


def normal_angle_bound(segments, rings):
    """Radians: every face normal is within arccos(h_min/r) of the true normal at its points."""
    return np.arccos(inscribed_ratio(segments, rings))


def ray_normal_angle_bound(segments, rings):
    """Radians: flat mesh normal vs analytic normal *of the same ray*, 2*arccos(h_min/r).

    The two hits lie on one ray between Ball(h_min) and Ball(r), so their radial directions differ
    by at most arccos(h_min/r) (for rays passing inside Ball(h_min)); add the face bound.
    """
    return 2.0 * normal_angle_bound(segments, rings)


def depth_error_bound(b, radius, segments, rings):
    """Bound of t_mesh - t_sphere (world units along a unit direction) for a ray at distance b.

    b: the ray's closest distance to the centre (array, world units); radius, segments, rings
    broadcast with it. For b < h_min (the mesh is always hit):
        0 <= t_mesh - t_sphere <= (r^2 - h_min^2) / (sqrt(r^2 - b^2) + sqrt(h_min^2 - b^2)).
    For h_min <= b <= r (the mesh may be missed) a hit, if any, lies inside the ball's chord:
    bound 2*sqrt(r^2 - b^2). For b > r both miss: NaN. Only for origins outside Ball(r).
    """
    b = np.asarray(b, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    h = r * inscribed_ratio(segments, rings)
    with np.errstate(invalid="ignore", divide="ignore"):
        outer = np.sqrt(np.maximum(r * r - b * b, 0.0))
        inner = np.sqrt(np.maximum(h * h - b * b, 0.0))
        inside = (r * r - h * h) / (outer + inner)
        return np.where(b < h, inside, np.where(b <= r, 2.0 * outer, np.nan))
