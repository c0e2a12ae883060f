"""The cube of directions around a point: faces, gnomonic coordinates, cell grids, footprints.

Direction space around a point e is the six faces of a cube. A direction d with major axis k
(|d_k| largest) and sign s lies on face (k, s) at the gnomonic coordinates
    u = d_{k+1} / |d_k|,   v = d_{k+2} / |d_k|      (|u|, |v| <= 1, axes cyclic).
The cube may be turned first (``cube_rotation``) so that a bundle within one cone lies on one
face. Every face the spheres reach carries a grid of cells over the box of their footprints
(``sphere_grids``): rays off the grids meet nothing.

Which directions of a face can meet sphere (c, r)? Project onto the plane of axes (k+1, k): the
ball becomes a disk of radius r around (g_{k+1}, s·g_k), g = c - e, and a direction's projection
meets it only if its angle lies within asin(r / ρ) of the centre's angle (ρ = the disk centre's
distance from e). That gives the exact tangent range of u (the silhouette's bounding lines), and
likewise of v (``face_footprints``). Spheres holding e cover everything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.cubemap_build import face_boxes_compiled
from .footprint import PAD
from .products import cross, transform


@dataclass(frozen=True)
class FaceGrid:
    """The cell grid of one cube face: face = 2·axis + (sign > 0); cells [u0 + i·du, ...)."""

    face: int
    u0: float
    v0: float
    du: float
    dv: float
    nx: int
    ny: int
    offset: int  # id of the face's first cell

    @property
    def axes(self):
        axis = self.face // 2
        return axis, (axis + 1) % 3, (axis + 2) % 3

    @property
    def sign(self) -> float:
        return 1.0 if self.face % 2 else -1.0


def ray_faces(d):
    """Face (N,) int64 of each direction (N, 3); -1 for a zero or non-finite direction."""
    major = np.abs(d).argmax(axis=1)  # the first of equal components, as the cube map's rule
    along = np.take_along_axis(d, major[:, None], axis=1)[:, 0]
    face = 2 * major + (along > 0)
    return np.where(np.isfinite(along) & (along != 0), face, -1)


def face_coordinates(d, face):
    """Gnomonic (u, v) (N,) each of directions d (N, 3) on faces face (N,) (>= 0)."""
    major = face // 2
    rows = np.arange(len(d))
    along = np.abs(d[rows, major])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d[rows, (major + 1) % 3] / along
        v = d[rows, (major + 2) % 3] / along
    return u, v


def cube_rotation(directions) -> np.ndarray | None:
    """A rotation R (3, 3) (d' = d @ R) whose +z face holds most of ``directions`` (K, 3), when
    they gather in one cone (their mean unit vector has length > 0.5) that spans faces of the
    unrotated cube: then one face, not two or three, takes the rays, and the cheap one-face path
    serves them. None: keep the axes."""
    d = np.asarray(directions, np.float64)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
    u = u[np.isfinite(u).all(axis=1)]  # zero, tiny-underflowing or non-finite rows drop out
    m = u.mean(axis=0) if len(u) else np.zeros(3)
    if np.linalg.norm(m) <= 0.5 or len(np.unique(ray_faces(u))) == 1:
        return None  # spread out, or on one face of the unrotated cube already
    e3 = m / np.linalg.norm(m)
    e1 = cross(e3, np.eye(3)[np.argmin(np.abs(e3))])
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, cross(e3, e1), e3])


def rotated(d, rotation):
    """Directions d (K, 3) in the cube's frame (float64)."""
    return d if rotation is None else transform(d, rotation)


def sphere_grids(eye, centers, radii, cells: int):
    """(grids, rotation): about ``cells`` cells over the box of the spheres' footprints on each
    face, in the frame of ``cube_rotation`` of the directions to the spheres: grids that hold
    every direction from eye that can meet a sphere (rays off them miss), for any ray set."""
    _, rotation, g_cube = turned_offsets(eye, centers)
    return footprint_grids(g_cube, radii, cells)[0], rotation


def turned_offsets(eye, centers):
    """(g, rotation, g_cube): the centres minus eye g (M, 3) float64, the ``cube_rotation`` of
    their directions (None: the world axes) and g in that frame (M, 3) (g itself if None)."""
    g = np.asarray(centers, np.float64) - np.asarray(eye, np.float64)
    return g, *cube_frame(g)


def cube_frame(g):
    """(rotation, g_cube): the ``cube_rotation`` of directions g (M, 3) float64 (a sample of
    them; None: the world axes) and g in that frame (g itself if None)."""
    rotation = cube_rotation(g[:: max(1, len(g) // 4096)])
    return rotation, rotated(g, rotation)


def footprint_grids(g, radii, cells: int):
    """(grids, kept): the face grids of ``sphere_grids`` for centres minus the eye g (M, 3) in
    the cube's frame and radii (M,), and what the compiled build may reuse of the footprints
    (core.kernels.cubemap_build.face_boxes_compiled; None in numpy)."""
    r = np.asarray(radii, np.float64)
    compiled = face_boxes_compiled(g, r)  # the same boxes, compiled
    boxes, counts, kept = compiled if compiled is not None else ({}, {}, None)
    for f in range(6 if compiled is None else 0):
        _, lo_u, hi_u, lo_v, hi_v = face_footprints(f, g, r, (-1.0, 1.0, -1.0, 1.0))
        if len(lo_u):
            boxes[f] = (lo_u.min(), hi_u.max(), lo_v.min(), hi_v.max())
            counts[f] = len(lo_u)
    total = max(1, sum(counts.values()))
    grids, offset = [], 0
    for f in sorted(boxes):
        grid = _grid(f, *boxes[f], max(1, cells * counts[f] // total), offset)
        grids.append(grid)
        offset += grid.nx * grid.ny
    return grids, kept


def covered_share(grids, d):
    """The share of the grids' area inside the (u, v) box of directions d (K, 3) on each face."""
    if not grids or len(d) == 0:
        return 0.0
    faces = ray_faces(d)
    u, v = face_coordinates(d, np.maximum(faces, 0))
    covered = total = 0.0
    for g in grids:
        u1, v1 = g.u0 + g.nx * g.du, g.v0 + g.ny * g.dv
        total += (u1 - g.u0) * (v1 - g.v0)
        on = faces == g.face
        if on.any():
            w = min(u[on].max(), u1) - max(u[on].min(), g.u0)
            h = min(v[on].max(), v1) - max(v[on].min(), g.v0)
            covered += max(w, 0.0) * max(h, 0.0)
    return covered / total if total > 0 else 0.0


def face_footprints(face, g, r, box):
    """(sel, lo_u, hi_u, lo_v, hi_v): the spheres sel (K,) that can meet directions of ``face``
    within box = (u_lo, u_hi, v_lo, v_hi), and their tangent ranges (K,) each, within the box.

    g (M, 3) centres minus the eye, r (M,) radii. A ball meets the face's pyramid
    s·d_k >= |d_a1|, |d_a2| only if s·g_k + r >= |g_a1| - r and >= |g_a2| - r (a point of the
    ball in the pyramid shows it), a cheap filter before the exact ranges.
    """
    k, a1, a2 = face // 2, (face // 2 + 1) % 3, (face // 2 + 2) % 3
    axis = g[:, k] if face % 2 else -g[:, k]
    reach = axis + 2 * r
    sel = np.flatnonzero(
        (axis + r >= 0) & (np.abs(g[:, a1]) <= reach) & (np.abs(g[:, a2]) <= reach)
    )
    gs, rs, ax = g[sel], r[sel], axis[sel]
    lo_u, hi_u, ok_u = tangent_range(gs[:, a1], ax, rs, box[0], box[1])
    lo_v, hi_v, ok_v = tangent_range(gs[:, a2], ax, rs, box[2], box[3])
    on = np.flatnonzero(ok_u & ok_v)
    return sel[on], lo_u[on], hi_u[on], lo_v[on], hi_v[on]


def _grid(face, lo_u, hi_u, lo_v, hi_v, cells, offset) -> FaceGrid:
    """About ``cells`` cells over [lo_u, hi_u] × [lo_v, hi_v] (slightly widened)."""
    span_u = max(hi_u - lo_u, 1e-12)
    span_v = max(hi_v - lo_v, 1e-12)
    lo_u, lo_v = lo_u - 1e-9 * span_u, lo_v - 1e-9 * span_v
    span_u, span_v = span_u * (1 + 2e-9), span_v * (1 + 2e-9)
    nx = int(np.clip(np.sqrt(cells * span_u / span_v), 1, 4096))
    ny = int(np.clip(cells // nx, 1, 4096))
    return FaceGrid(face, float(lo_u), float(lo_v), span_u / nx, span_v / ny, nx, ny, offset)


def grid_cells(grids, d, ok):
    """Cell ids (K,) int64 of directions d (K, 3) on ``grids``; -1 off them or where ~ok."""
    table = np.full((7, 7), np.nan)  # per face: u0, v0, du, dv, nx, ny, offset; 6: none
    for g in grids:
        table[g.face] = (g.u0, g.v0, g.du, g.dv, g.nx, g.ny, g.offset)
    faces = ray_faces(d)
    faces[~ok] = -1
    u, v = face_coordinates(d, np.maximum(faces, 0))
    per_ray = table[np.where(faces >= 0, faces, 6)]  # (K, 7): one gather
    u0, v0, du, dv, nx, ny, off = per_ray.T
    u, v = u.astype(np.float64, copy=False), v.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        ix = np.floor((u - u0) / du)
        iy = np.floor((v - v0) / dv)
        inside = (faces >= 0) & (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        cell = off + iy * nx + ix
    return np.where(inside, cell, -1).astype(np.int64)


def ring_slots(g: FaceGrid, d):
    """Slots (K,) int32 of directions d (K, 3) in face grid g framed by a ring of slots:
    cell (ix, iy) is slot (iy + 1)·(nx + 2) + ix + 1. Directions off the grid, zero, non-finite
    or pointing away from the face (their gnomonic coordinates are inf or NaN) land on the ring.

    The cell of a direction may differ from ``grid_cells``' only where it lies within rounding
    of a cell border (a multiply by 1/du instead of a division); every sphere's cells extend
    beyond its tangent range by far more (core.trace.footprint.PAD), so both cells list it."""
    k = g.face // 2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        side = d[:, k] if g.face % 2 else np.negative(d[:, k])
        along = np.maximum(side, 0.0, dtype=np.float64)
        inv = np.reciprocal(along, out=along)  # inf where the direction is not on this side
        slots = None
        for axis, lo, step, n in (((k + 1) % 3, g.u0, g.du, g.nx), ((k + 2) % 3, g.v0, g.dv, g.ny)):
            x = d[:, axis] * inv
            x -= lo - step  # ring column / row 0 lies one cell before the grid
            x *= 1.0 / step
            np.fmax(x, 0.0, out=x)  # NaN -> 0: the ring
            np.fmin(x, n + 1.0, out=x)
            i = x.astype(np.int32)
            slots = i if slots is None else slots + i * np.int32(g.nx + 2)
    return slots


def ring_heads(g: FaceGrid, head) -> np.ndarray:
    """(slots,) int32: per ring slot of face grid g (``ring_slots``) its cell's ``head`` entry,
    -1 on the ring."""
    ring = np.full((g.ny + 2, g.nx + 2), -1, np.int32)
    ring[1:-1, 1:-1] = head[g.offset : g.offset + g.nx * g.ny].reshape(g.ny, g.nx)
    return ring.reshape(-1)


def tangent_range(g_side, g_axis, r, lo, hi):
    """Range [a, b] of u = side / axis of the directions that can meet each sphere, within
    [lo, hi] (a face's u extent, finite): (a, b, ok) (M,) each, ok False where there are none.

    g_side, g_axis: the sphere centres' components across and along the face axis; r radii.
    """
    rho = np.hypot(g_side, g_axis)
    theta = np.arctan2(g_side, g_axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arcsin(np.clip(r / rho, 0, 1))
    lim_lo, lim_hi = np.arctan(lo), np.arctan(hi)
    a = np.maximum(theta - beta, lim_lo)
    b = np.minimum(theta + beta, lim_hi)
    full = rho <= r * (1 + PAD)
    pad = PAD * (np.abs(a) + np.abs(b) + 1) + 1e-9
    ok = full | (a <= b + pad)
    a = np.where(full, lo, np.tan(np.clip(a - pad, lim_lo, lim_hi)))
    b = np.where(full, hi, np.tan(np.clip(b + pad, lim_lo, lim_hi)))
    return a, b, ok
