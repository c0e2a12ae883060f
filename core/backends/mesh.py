"""The mesh backend: triangles traced by Intel Embree (embreex), filling the shared hit record.

embreex is optional. Importing this module never fails; constructing a ``MeshBackend`` without
embreex raises ``EmbreexMissingError`` with one sentence saying what to install.

embreex 4.4.0.post1 traps, and what this module does about them (DESIGN.md):

* float32, C-contiguous 2-D arrays only: rays are converted here, relative to the scene's centre
  (so float32 keeps the digits that matter); the hit distance is then refined in float64 on the
  hit triangle's plane and hit points, normals and barycentrics are computed in float64.
* ``dists`` is overwritten in place: every call gets a fresh array.
* geomID = attachment order: the whole scene is one TriangleMesh, so primID = triangle index.
* No length checks: every array is validated here before it reaches embreex.
* tnear is fixed at 0: an interval (t_min, t_max) is traced as a ray starting at o + t_min*d
  with tfar = t_max - t_min; t_min is raised to at least embree's float32 resolution around the
  ray origin (``T_FLOOR_EPS`` times |origin - scene centre| + scene size) and a finite t_max is
  lowered by the same resolution at the ray's end, so a shadow ray leaving (or, traced from the
  light, arriving at) a surface does not hit it at t ~ 0 (or t ~ t_max). Closest-hit queries
  from a surface at grazing angles still need their origin lifted along the normal
  (``offset_origins``; core.render.shading lifts by ``shadow_epsilon``).
* Occlusion queries trace each segment from whichever end lies nearer the scene (a shadow ray
  from a far light is then not displaced by float32 rounding of the light's coordinates) and
  confirm every blocked segment: if its first hit is the face one of its ends lies on (a grazing
  self-hit), that end is lifted off the face and the segment traced again. Shadow rays need no
  lift from the caller at all (tested down to 1e-6 rad elevation).
* rtcIntersect1 runs with the GIL released (checked: a Python loop keeps running beside a long
  call): rays are prepared, traced and refined in chunks over ``workers`` threads.
"""

from __future__ import annotations

import numpy as np

from ..trace.spheres import as_interval, as_points, float_dtype
from ..trace.threads import run_chunks
from .hits import Hits
from .protocol import Capabilities, Surface

EMBREEX_VERSION = "4.4.0.post1"
INSTALL_HINT = (
    "The mesh backend needs embreex, which is not installed: "
    f"pip install embreex=={EMBREEX_VERSION}"
)
CHUNK_RAYS = 1 << 15  # rays per embreex call (per thread task)
T_FLOOR_EPS = 2.0**-20  # smallest usable t_min, relative to |origin - scene centre| + scene size
MISS_TFAR = np.float32(3.0e38)  # "no upper bound" as a finite float32
SELF_EPS = 2.0**-17  # a shadow ray's own face: its plane within this x scale of a segment end


class EmbreexMissingError(ImportError):
    """embreex is not installed; the message says how to install it."""


def embreex_available() -> bool:
    """Whether the mesh backend can be constructed (embreex imports)."""
    try:
        _load_embreex()
    except EmbreexMissingError:
        return False
    return True


def _load_embreex():
    """(rtcore_scene module, TriangleMesh class); EmbreexMissingError if embreex is missing."""
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        raise EmbreexMissingError(INSTALL_HINT) from None
    return rtcore_scene, TriangleMesh


def offset_origins(points, normals, directions, scale=1.0, eps=2.0**-16):
    """Secondary-ray origins lifted off a surface (pbrt-style), (N, 3) float64.

    points (N, 3) on the surface, normals (N, 3) unit surface normals, directions (N, 3) the new
    rays' directions. Each point moves along +-normal (towards the side the ray leaves to) by
    eps * max(|point|, scale), which is far above float32 rounding at that magnitude.
    """
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    side = np.where(np.einsum("ij,ij->i", n, d) >= 0, 1.0, -1.0)
    size = np.maximum(np.max(np.abs(p), axis=1), float(scale)) * eps
    return p + (side * size)[:, None] * n


def instance_mesh(vertices, triangles, matrices, corner_normals=None):
    """K world-space copies of one object-space mesh (Blender object / instance transforms).

    vertices (V, 3), triangles (T, 3) int, matrices (K, 4, 4) or (4, 4) affine object-to-world,
    corner_normals (T, 3, 3) object-space (Blender's loop_triangles.split_normals) or None.
    Returns (vertices (K*V, 3) float64, triangles (K*T, 3) int64, instance (K*T,) int64, corner
    normals (K*T, 3, 3) or None). Normals go through the inverse transpose and are normalised
    per corner; a mirroring matrix (negative determinant) gets its triangles' winding reversed, so
    (v1 - v0) x (v2 - v0) stays the outward normal, as Blender shows it.
    """
    v = as_points("vertices", vertices, np.float64)
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and not np.issubdtype(t.dtype, np.integer)):
        raise ValueError(f"triangles must be an integer array of shape (T, 3); got {t.shape}")
    t = t.astype(np.int64)
    m = np.asarray(matrices, dtype=np.float64)
    if m.shape == (4, 4):
        m = m[None]
    if m.ndim != 3 or m.shape[1:] != (4, 4) or not np.isfinite(m).all():
        raise ValueError(f"matrices must be finite with shape (K, 4, 4); got {m.shape}")
    lin = m[:, :3, :3]
    det = np.linalg.det(lin)
    if (np.abs(det) <= 1e-300).any():
        raise ValueError(f"matrix {int(np.argmax(np.abs(det) <= 1e-300))} is singular")
    k, nv, nt = len(m), len(v), len(t)
    world = (np.einsum("kij,vj->kvi", lin, v) + m[:, None, :3, 3]).reshape(k * nv, 3)
    mirrored = det < 0
    tris = np.where(mirrored[:, None, None], t[None][:, :, [0, 2, 1]], t[None])
    tris = (tris + (np.arange(k, dtype=np.int64) * nv)[:, None, None]).reshape(k * nt, 3)
    instance = np.repeat(np.arange(k, dtype=np.int64), nt)
    normals = None
    if corner_normals is not None:
        n = np.asarray(corner_normals, dtype=np.float64)
        if n.shape != (nt, 3, 3):
            raise ValueError(f"corner_normals must have shape ({nt}, 3, 3); got {n.shape}")
        inv_t = np.linalg.inv(lin).transpose(0, 2, 1)
        n = np.einsum("kij,tcj->ktci", inv_t, n)
        n = np.where(mirrored[:, None, None, None], n[:, :, [0, 2, 1]], n)
        normals = _normalized(n.reshape(-1, 3)).reshape(k * nt, 3, 3)
    return world, tris, instance, normals


class MeshBackend:
    """Closest-hit and occlusion queries against a triangle scene, through embreex.

    vertices (V, 3) world positions; triangles (T, 3) integer vertex indices, wound
    counter-clockwise seen from the front (Blender's winding: the geometric normal
    (v1 - v0) x (v2 - v0) is the outward one); objects (T,) int: the scene object of each
    triangle (default 0); corner_normals (T, 3, 3) optional per-corner world-space shading
    normals (smooth shading: each normalised, interpolated with barycentrics and normalised again,
    as Cycles does; pass Blender's ``loop_triangles.split_normals`` times the inverse transpose of
    the object matrix; on flat faces they equal the face normal). Without corner normals every
    face is flat-shaded.
    colors (T, 3) linear base colour, pass_index (T,) int and materials (T,) int (rows of
    Scene.materials, core.materials) per triangle, optional (Blender's 0.8 grey, 0 and 0): what
    ``surface(hits)`` reports to the renderer.
    Hits: primitive = triangle index, object = objects[triangle], normal = shading normal (never
    flipped towards the ray).
    """

    # shadow_epsilon: the relative lift of shadow-ray ends along the normal that core.render.shading
    # applies (times the Surface scale + |light|). occluded() removes self-hits itself (see the
    # module docstring), so the lift is kept negligible: a large one would detach shadows (light
    # leaks) far away.
    capabilities = Capabilities(shadow_epsilon=2.0**-30, camera_grid=True)

    def __init__(
        self,
        vertices,
        triangles,
        objects=None,
        corner_normals=None,
        colors=None,
        pass_index=None,
        materials=None,
    ):
        rtcore_scene, triangle_mesh = _load_embreex()
        vertices = as_points("vertices", vertices, np.float64)
        tri = np.asarray(triangles)
        if tri.ndim != 2 or tri.shape[1] != 3:
            raise ValueError(f"triangles must have shape (T, 3); got {tri.shape}")
        if tri.size and not np.issubdtype(tri.dtype, np.integer):
            raise ValueError(f"triangles must hold integer vertex indices; got dtype {tri.dtype}")
        tri = np.ascontiguousarray(tri, dtype=np.int64)
        if not np.isfinite(vertices).all():
            bad = int(np.argmax(~np.isfinite(vertices).all(axis=1)))
            raise ValueError(f"vertex {bad} is not finite: {vertices[bad].tolist()}")
        if tri.size and (tri.min() < 0 or tri.max() >= len(vertices)):
            bad = int(np.argmax(((tri < 0) | (tri >= len(vertices))).any(axis=1)))
            raise ValueError(
                f"triangle {bad} has vertex indices {tri[bad].tolist()} outside "
                f"[0, {len(vertices)})"
            )
        if len(tri) >= 2**31 or len(vertices) >= 2**31:
            raise ValueError("embreex indexes with int32: at most 2**31 - 1 vertices and triangles")
        n_tri = len(tri)
        if objects is None:
            objects = np.zeros(n_tri, dtype=np.int64)
        objects = np.asarray(objects)
        if objects.shape != (n_tri,) or (n_tri and not np.issubdtype(objects.dtype, np.integer)):
            raise ValueError(
                f"objects must be an integer array of shape ({n_tri},); got {objects.shape} "
                f"{objects.dtype}"
            )
        if corner_normals is not None:
            corner_normals = np.asarray(corner_normals, dtype=np.float64)
            if corner_normals.shape != (n_tri, 3, 3):
                raise ValueError(
                    f"corner_normals must have shape ({n_tri}, 3, 3); got {corner_normals.shape}"
                )
            if not np.isfinite(corner_normals).all():
                raise ValueError("corner_normals must be finite")
            # Unit length per corner, as Cycles normalises world-space vertex normals before it
            # interpolates them (matters under non-uniform object scale).
            corner_normals = _normalized(corner_normals.reshape(-1, 3)).reshape(n_tri, 3, 3)

        if colors is None:
            colors = np.full((n_tri, 3), 0.8)
        colors = np.asarray(colors, dtype=np.float64)
        if colors.shape != (n_tri, 3) or not np.isfinite(colors).all():
            raise ValueError(f"colors must be finite with shape ({n_tri}, 3); got {colors.shape}")
        if pass_index is None:
            pass_index = np.zeros(n_tri, dtype=np.int64)
        pass_index = np.asarray(pass_index)
        if pass_index.shape != (n_tri,) or (
            n_tri and not np.issubdtype(pass_index.dtype, np.integer)
        ):
            raise ValueError(f"pass_index must be an integer array of shape ({n_tri},)")
        materials = np.zeros(n_tri, np.int64) if materials is None else np.asarray(materials)
        if materials.shape != (n_tri,) or (
            n_tri and not np.issubdtype(materials.dtype, np.integer)
        ):
            raise ValueError(f"materials must be an integer array of shape ({n_tri},)")
        self.colors = colors
        self.pass_index = pass_index.astype(np.int64)
        self.materials = materials.astype(np.int64)
        self.vertices = vertices
        self.triangles = tri
        self.objects = np.ascontiguousarray(objects, dtype=np.int64)
        self.corner_normals = corner_normals
        v0, v1, v2 = (vertices[tri[:, k]] for k in range(3))
        self._v0, self._e1, self._e2 = v0, v1 - v0, v2 - v0
        self.face_normals = _normalized(np.cross(self._e1, self._e2))

        if len(vertices):
            lo, hi = vertices.min(axis=0), vertices.max(axis=0)
            self.center = (lo + hi) / 2
            self.scale = float(max(np.max(hi - lo) / 2, 1e-30))
        else:
            self.center, self.scale = np.zeros(3), 1.0
        self._scene = None
        if n_tri:
            scene = rtcore_scene.EmbreeScene()
            local = np.ascontiguousarray(vertices - self.center, dtype=np.float32)
            self._mesh = triangle_mesh(scene, local, np.ascontiguousarray(tri, dtype=np.int32))
            # Commit now (embreex commits on the first run), not concurrently from worker threads.
            one = np.zeros((1, 3), dtype=np.float32)
            scene.run(one, np.array([[0, 0, 1]], np.float32), dists=np.zeros(1, np.float32))
            self._scene = scene

    @classmethod
    def from_meshes(cls, meshes) -> MeshBackend:
        """One backend from several meshes: an iterable of (vertices, triangles) or (vertices,
        triangles, corner_normals); mesh i becomes object i."""
        vs, local_ts, ts, objs, normals = [], [], [], [], []
        base = 0
        for i, mesh in enumerate(meshes):
            v, t = np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64)
            vs.append(v)
            local_ts.append(t)
            ts.append(t + base)
            objs.append(np.full(len(t), i, dtype=np.int64))
            normals.append(mesh[2] if len(mesh) > 2 and mesh[2] is not None else None)
            base += len(v)
        if not vs:
            return cls(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64))
        corner = None
        if any(n is not None for n in normals):
            corner = np.concatenate(
                [
                    np.asarray(n, dtype=np.float64) if n is not None else _flat_corner_normals(v, t)
                    for n, v, t in zip(normals, vs, local_ts, strict=True)
                ]
            )
        return cls(np.concatenate(vs), np.concatenate(ts), np.concatenate(objs), corner)

    def __len__(self) -> int:
        return len(self.triangles)

    # --- queries -------------------------------------------------------------------------------

    def nearest(self, origins, directions, t_min=0.0, t_max=np.inf, workers=None) -> Hits:
        """Closest hits of N rays (origins, directions (N, 3); t_min, t_max scalar or (N,), hit
        iff t_min < t < t_max, t in units of the given direction). Float32 in -> float32 out.

        Chunks of CHUNK_RAYS rays are prepared, traced and refined on ``workers`` threads;
        memory beyond the outputs is O(CHUNK_RAYS) per thread."""
        dtype, o, d, lo, hi = self._validate(origins, directions, t_min, t_max)
        hits = Hits.empty(len(o), dtype=dtype)
        if self._scene is None or len(o) == 0:
            return hits

        def work(c: slice):
            r = self._prepare(o[c], d[c], lo[c], hi[c])
            if r is None:
                return
            res = self._scene.run(r["o32"], r["d32"], dists=r["dist32"], output=1)
            prim = res["primID"].astype(np.int64)
            got = prim >= 0
            rows, prim = r["sel"][got], prim[got]
            oo, u = r["origins"][got], r["unit"][got]
            start, stop = r["start"][got], r["stop"][got]
            t_e = start + res["tfar"][got]
            t_unit = self._refine(oo, u, prim, t_e, start, stop, r["radius"][got])
            position = oo + t_unit[:, None] * u
            rows = rows + c.start
            hits.t[rows] = t_unit / r["length"][got]
            hits.primitive[rows] = prim
            hits.object[rows] = self.objects[prim]
            hits.position[rows] = position
            hits.normal[rows] = self._shading_normals(prim, position)

        run_chunks(work, _chunks(len(o)), workers)
        return hits

    def occluded(self, origins, directions, t_min=0.0, t_max=np.inf, workers=None) -> np.ndarray:
        """(N,) bool: whether anything is hit with t_min < t < t_max (embree's OCCLUDED query)."""
        _, o, d, lo, hi = self._validate(origins, directions, t_min, t_max)
        blocked = np.zeros(len(o), dtype=bool)
        if self._scene is None or len(o) == 0:
            return blocked

        def work(c: slice):
            blocked[c] = self._occluded_chunk(o[c], d[c], lo[c], hi[c])

        run_chunks(work, _chunks(len(o)), workers)
        return blocked

    def _occluded_chunk(self, o, d, lo, hi, rounds: int = 3) -> np.ndarray:
        """(K,) bool occlusion of one chunk of segments (float64 world arrays).

        Embree's OCCLUDED answer is confirmed for every blocked segment: a segment that starts
        or ends on a triangle (a shadow ray from a hit point or to a lifted one) can hit that
        triangle at a grazing angle, within float32 error. The segment's first hit is found; if
        that triangle's plane passes within SELF_EPS x (|end - scene centre| + scene size) of an
        end, that end is lifted off the plane by twice as much, on the side the segment leaves
        to (pbrt's offset along the normal, with the face actually hit), and the segment is
        traced again; up to ``rounds`` times (both ends, then a margin).
        """
        out = np.zeros(len(o), dtype=bool)
        rows = np.arange(len(o))
        o, d, lo, hi = self._nearer_end_first(o, d, lo, hi)
        for _ in range(rounds + 1):
            r = self._prepare(o, d, lo, hi)
            if r is None:
                return out
            res = self._scene.run(r["o32"], r["d32"], dists=r["dist32"].copy(), query="OCCLUDED")
            hit = np.flatnonzero(np.asarray(res) >= 0)
            rows_r = rows[r["sel"]]
            out[rows_r] = False
            if hit.size == 0:
                return out
            out[rows_r[hit]] = True  # blocked unless it was only its own surface
            near = self._scene.run(
                r["o32"][hit], r["d32"][hit], dists=r["dist32"][hit].copy(), output=1
            )
            prim = near["primID"].astype(np.int64)
            unit, start, stop = r["unit"][hit], r["start"][hit], r["stop"][hit]
            p0 = r["origins"][hit] + start[:, None] * unit
            p1 = r["origins"][hit] + np.where(np.isfinite(stop), stop, 0.0)[:, None] * unit
            n = self.face_normals[np.maximum(prim, 0)]
            v0 = self._v0[np.maximum(prim, 0)]
            tol0 = SELF_EPS * (np.linalg.norm(p0 - self.center, axis=1) + self.scale)
            tol1 = SELF_EPS * (np.linalg.norm(p1 - self.center, axis=1) + self.scale)
            own0 = (prim >= 0) & (np.abs(np.einsum("ij,ij->i", n, p0 - v0)) <= tol0)
            own1 = (prim >= 0) & np.isfinite(stop)
            own1 &= np.abs(np.einsum("ij,ij->i", n, p1 - v0)) <= tol1
            redo = np.flatnonzero(own0 | own1)
            if redo.size == 0 or _ == rounds:
                return out
            # Lift an end lying on the plane to the side of the other end (infinite segments:
            # the side the direction points to); both on it: the segment runs along the face,
            # lift both to its front.
            nr, finite = n[redo], np.isfinite(stop[redo])
            height0 = np.einsum("ij,ij->i", nr, p0[redo] - v0[redo])
            height1 = np.where(
                finite,
                np.einsum("ij,ij->i", nr, p1[redo] - v0[redo]),
                np.einsum("ij,ij->i", nr, unit[redo]),
            )
            both = own0[redo] & own1[redo]
            side0 = np.where(both | (height1 >= 0), 1.0, -1.0)
            side1 = np.where(both | (height0 >= 0), 1.0, -1.0)
            q0 = p0[redo] + (own0[redo] * 2 * tol0[redo] * side0)[:, None] * nr
            q1 = p1[redo] + (own1[redo] * 2 * tol1[redo] * side1)[:, None] * nr
            rows = rows_r[hit[redo]]
            o = q0
            d = np.where(finite[:, None], q1 - q0, unit[redo])
            lo = np.zeros(redo.size)
            hi = np.where(finite, 1.0, np.inf)
        return out

    def surface(self, hits: Hits):
        """core.backends.protocol.Surface of the hits: base colour, pass index, object id and the
        scale of the coordinates embree traced them in (|p - scene centre| + scene size; misses: 0,
        0, -1, 0)."""
        h = hits.primitive >= 0
        p = np.where(h, hits.primitive, 0)
        if len(self.triangles) == 0:
            p = np.zeros(len(h), dtype=np.int64)
            return Surface(
                np.zeros((len(h), 3)), p, np.full(len(h), -1, np.int64), np.zeros(len(h)), p
            )
        return Surface(
            color=np.where(h[:, None], self.colors[p], 0.0),
            pass_index=np.where(h, self.pass_index[p], 0),
            object_id=np.where(h, self.objects[p], -1),
            scale=np.where(h, np.linalg.norm(hits.position - self.center, axis=1) + self.scale, 0),
            material=np.where(h, self.materials[p], 0),
        )

    def nearest_grid(self, grid, t_min=0.0, t_max=np.inf, workers=None) -> Hits:
        """Closest hits of a core.trace.raygrid.RayGrid, flattened row-major (H*W rays)."""
        o, d = grid.rays()
        return self.nearest(o, d, t_min, t_max, workers=workers)

    # --- internals -----------------------------------------------------------------------------

    def _validate(self, origins, directions, t_min, t_max):
        """(output dtype, origins (N, 3), directions (N, 3), t_min (N,), t_max (N,)) in float64."""
        dtype = float_dtype(origins, directions)
        o = as_points("origins", origins, np.float64)
        d = as_points("directions", directions, np.float64)
        if d.shape != o.shape:
            raise ValueError(
                f"directions must have the same shape as origins {o.shape}; got {d.shape}"
            )
        n = len(o)
        lo = as_interval("t_min", t_min, n, np.float64)
        hi = as_interval("t_max", t_max, n, np.float64)
        return dtype, o, d, lo, hi

    def _nearer_end_first(self, o, d, lo, hi):
        """The same segments, each traced from whichever end lies nearer the scene centre.

        Occlusion is symmetric, and float32 rounds a ray's origin to the resolution of its
        coordinates: a shadow ray traced from a far light would land ulp(|light|) off its target.
        Traced from the (lifted) surface point instead, t_min's float32 floor lies at the surface.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            end = o + hi[:, None] * d
            near_o = np.einsum("ij,ij->i", o - self.center, o - self.center)
            near_end = np.einsum("ij,ij->i", end - self.center, end - self.center)
            flip = np.isfinite(hi) & (near_end < near_o)
            if not flip.any():
                return o, d, lo, hi
            o = np.where(flip[:, None], end, o)
            d = np.where(flip[:, None], -d, d)
            return o, d, np.where(flip, 0.0, lo), np.where(flip, hi - lo, hi)

    def _prepare(self, o, d, lo, hi) -> dict | None:
        """The traceable rays of a chunk, in float64 and in embree's float32 form; None if none.

        Rays with a non-finite origin or direction, a zero direction or an empty interval miss.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            local = o - self.center
            length = np.sqrt(np.einsum("ij,ij->i", d, d))
            radius = np.sqrt(np.einsum("ij,ij->i", local, local))  # |origin - scene centre|
            floor = T_FLOOR_EPS * (radius + self.scale)
            start = np.maximum(lo * length, floor)
            stop = hi * length
            # A finite t_max ends near a surface too (shadow rays traced from a light to a lifted
            # point): the last float32 resolution step at the end point's magnitude is free.
            stop = np.where(
                np.isfinite(stop), stop - T_FLOOR_EPS * (radius + self.scale + stop), stop
            )
            ok = np.isfinite(radius) & np.isfinite(length) & (length > 0) & (start < stop)
        if ok.all():  # the common case: no gathers
            sel = np.arange(len(o))
        else:
            sel = np.flatnonzero(ok)
            if sel.size == 0:
                return None
            o, d, local = o[sel], d[sel], local[sel]
            length, start, stop, radius = length[sel], start[sel], stop[sel], radius[sel]
        unit = d / length[:, None]
        o32 = np.ascontiguousarray(local + start[:, None] * unit, dtype=np.float32)
        d32 = np.ascontiguousarray(unit, dtype=np.float32)
        with np.errstate(over="ignore", invalid="ignore"):
            span = np.minimum(stop - start, float(MISS_TFAR)).astype(np.float32)
        # Round up so float32 never cuts off a hit just inside t_max; _refine re-checks in float64.
        # A fresh array on every call: embreex overwrites dists in place.
        dist32 = np.ascontiguousarray(np.nextafter(span, np.float32(np.inf)), dtype=np.float32)
        return {
            "sel": sel,
            "origins": o,
            "unit": unit,
            "length": length,
            "start": start,
            "stop": stop,
            "radius": radius,
            "o32": o32,
            "d32": d32,
            "dist32": dist32,
        }

    def _refine(self, o, u, prim, t_embree, start, stop, radius):
        """Distance along the unit direction to the hit triangle's plane, in float64.

        Falls back to embree's float32 distance for grazing rays, or if the refined value leaves
        the ray's interval or disagrees with embree beyond float32 rounding. radius (K,):
        |origin - scene centre|.
        """
        n = self.face_normals[prim]
        cos = np.einsum("ij,ij->i", n, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_plane = np.einsum("ij,ij->i", n, self._v0[prim] - o) / cos
        tol = 1e-4 * (t_embree + self.scale + radius)
        good = (np.abs(cos) > 1e-6) & (np.abs(t_plane - t_embree) <= tol)
        good &= (t_plane > start) & (t_plane < stop)
        return np.where(good, t_plane, np.minimum(t_embree, np.nextafter(stop, -np.inf)))

    def _shading_normals(self, prim, position):
        """(K, 3) unit normals at hit points on triangles ``prim``: flat or interpolated."""
        if self.corner_normals is None:
            return self.face_normals[prim]
        w = position - self._v0[prim]
        e1, e2 = self._e1[prim], self._e2[prim]
        d00 = np.einsum("ij,ij->i", e1, e1)
        d01 = np.einsum("ij,ij->i", e1, e2)
        d11 = np.einsum("ij,ij->i", e2, e2)
        d20 = np.einsum("ij,ij->i", w, e1)
        d21 = np.einsum("ij,ij->i", w, e2)
        den = d00 * d11 - d01 * d01
        den = np.where(den > 0, den, 1.0)
        b1 = np.clip((d11 * d20 - d01 * d21) / den, 0.0, 1.0)
        b2 = np.clip((d00 * d21 - d01 * d20) / den, 0.0, 1.0)
        over = b1 + b2
        scale = np.where(over > 1, 1 / np.where(over > 0, over, 1), 1.0)
        b1, b2 = b1 * scale, b2 * scale
        b0 = 1.0 - b1 - b2
        cn = self.corner_normals[prim]
        shading = b0[:, None] * cn[:, 0] + b1[:, None] * cn[:, 1] + b2[:, None] * cn[:, 2]
        normal = _normalized(shading)
        degenerate = ~np.isfinite(normal).all(axis=1) | ~normal.any(axis=1)
        return np.where(degenerate[:, None], self.face_normals[prim], normal)


def _chunks(n: int):
    return [slice(i, min(i + CHUNK_RAYS, n)) for i in range(0, n, CHUNK_RAYS)]


def _normalized(v: np.ndarray) -> np.ndarray:
    """Rows of v scaled to unit length; zero rows stay zero."""
    norm = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(norm > 0, norm, 1.0)[:, None]


def _flat_corner_normals(vertices, triangles) -> np.ndarray:
    """(T, 3, 3): each triangle's face normal at its three corners."""
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    n = _normalized(np.cross(v1 - v0, v2 - v0))
    return np.repeat(n[:, None, :], 3, axis=1)
