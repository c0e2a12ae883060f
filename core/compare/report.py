"""Analytic spheres vs their UV-sphere meshes, seen through the same camera: how wrong, where.

A ``ViewHits`` is what one backend saw through the camera, per pixel (rows top-first).
``compare_views`` turns two of them (analytic = the reference, mesh = the approximation) into a
JSON-serialisable report:

* ``silhouette``: pixels hit by one and not the other, IoU;
* ``depth_error``: mesh minus analytic distance along the ray on pixels where both hit the same
  sphere, absolute (world units) and relative to that sphere's radius (mean, p95, max), plus the
  pixels that break the theoretical per-pixel bound of DESIGN.md (must be 0), and the same
  statistics for the "interior" rays passing inside Ball(h_min), whose bound is at most
  sqrt(1 - (h_min/r)^2) (rays between h_min and r may graze the mesh: bound 2 sqrt(r^2 - b^2));
* ``normal_error_deg``: angle between the two normals (mean, p95, max);
* ``radial``: per sphere, the largest radial error r - |p_mesh - c| seen, against the bound
  1 - cos(pi/n_s) cos(pi/(2 n_r)) for its segments x rings; violations (must be 0);
* ``timings``: seconds per stage per backend, totals and the mesh / analytic time ratios
  (total, render, trace).

core.compare.comparison builds both backends of a set of spheres and traces them into these views.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.hits import Hits
from .uvsphere import (
    depth_error_bound,
    inscribed_ratio,
    radial_gap_bound,
    ray_normal_angle_bound,
)

EPS32 = float(np.finfo(np.float32).eps)


@dataclass
class ViewHits:
    """One backend's camera hits as images (H, W), rows top-first.

    distance (H, W): distance along the (unit) ray from its origin to the hit, inf = background;
    sphere (H, W) int64: index of the sphere hit (or whose mesh was hit), -1 = background;
    position (H, W, 3) and normal (H, W, 3): world-space hit point and unit shading normal;
    ray (H, W, 3): unit ray directions.
    """

    distance: np.ndarray
    sphere: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    ray: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.sphere.shape

    @classmethod
    def from_hits(
        cls, hits: Hits, directions, width: int, height: int, sphere_of_primitive=None
    ) -> ViewHits:
        """Images from a flat (H*W) row-major hit record of camera rays.

        directions (H*W, 3): the rays' directions (t is in their units). sphere_of_primitive
        (P,) int: the sphere index of each primitive (mesh: the triangle's sphere); None: the
        primitive is the sphere index (the analytic backend).
        """
        n = int(width) * int(height)
        d = np.asarray(directions, dtype=np.float64)
        if d.shape != (n, 3) or len(hits.t) != n:
            raise ValueError(
                f"need {n} = {width}x{height} rays and hits; got directions {d.shape}, "
                f"{len(hits.t)} hits"
            )
        length = np.linalg.norm(d, axis=1)
        unit = d / np.where(length > 0, length, 1.0)[:, None]
        hit = hits.primitive >= 0
        if sphere_of_primitive is None:
            sphere = np.where(hit, hits.primitive, -1)
        else:
            lookup = np.asarray(sphere_of_primitive, dtype=np.int64)
            sphere = np.where(hit, lookup[np.where(hit, hits.primitive, 0)], -1)
        distance = np.where(hit, np.asarray(hits.t, np.float64) * length, np.inf)
        shape = (int(height), int(width))
        return cls(
            distance=distance.reshape(shape),
            sphere=sphere.astype(np.int64).reshape(shape),
            position=np.asarray(hits.position, np.float64).reshape(shape + (3,)),
            normal=np.asarray(hits.normal, np.float64).reshape(shape + (3,)),
            ray=unit.reshape(shape + (3,)),
        )

    @classmethod
    def from_frame(cls, frame, camera, sphere_of_id=None) -> ViewHits:
        """Images from a core.frame.Frame rendered through ``camera`` (a core.scene.Camera).

        Needs the depth, normal and sphere_id passes. Hit points are rebuilt from the Z pass along
        the camera's pixel-centre rays (exact with one sample per pixel and a pinhole: a frame
        through a lens with depth of field is refused, its rays start anywhere on the aperture).
        sphere_of_id (K,) int: sphere index of each sphere id (default: the id is the sphere
        index).
        """
        from ..frame import BACKGROUND_DEPTH
        from ..render.camera import ray_grid
        from ..render.lens import camera_lens

        if camera_lens(camera) is not None:
            raise ValueError(
                "the camera has depth of field: hit points cannot be rebuilt from its frame; "
                "compare with depth of field off"
            )

        for name in ("depth", "normal", "sphere_id"):
            if getattr(frame, name) is None:
                raise ValueError(f"the frame has no {name} pass; render it to compare")
        grid = ray_grid(camera)
        if (grid.height, grid.width) != (frame.height, frame.width):
            raise ValueError(
                f"frame is {frame.width}x{frame.height}, camera {grid.width}x{grid.height}"
            )
        o, d = grid.rays()
        ident = np.asarray(frame.sphere_id, dtype=np.int64).reshape(-1)
        depth = np.asarray(frame.depth, dtype=np.float64).reshape(-1)
        hit = (ident >= 0) & (depth < BACKGROUND_DEPTH)
        if sphere_of_id is not None:
            lookup = np.asarray(sphere_of_id, dtype=np.int64)
            ident = np.where(hit, lookup[np.where(hit, ident, 0)], -1)
        n = len(depth)
        hits = Hits(
            t=np.where(hit, depth, np.inf),
            primitive=np.where(hit, ident, -1),
            object=np.where(hit, ident, -1),
            position=np.where(hit[:, None], o + depth[:, None] * d, 0.0),
            normal=np.asarray(frame.normal, dtype=np.float64).reshape(n, 3),
        )
        return cls.from_hits(hits, d, grid.width, grid.height)


def stats(values) -> dict:
    """{"mean", "p95", "max", "count"} of a 1-D array as floats (None when empty)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        return {"mean": None, "p95": None, "max": None, "count": 0}
    return {
        "mean": float(v.mean()),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
        "count": int(v.size),
    }


def _per_sphere(value, m):
    return np.broadcast_to(np.asarray(value, dtype=np.float64), (m,))


@dataclass
class PixelErrors:
    """Per-pixel error images behind a report (H, W), NaN where undefined.

    depth (abs world units, mesh - analytic), depth_rel (over the radius), normal_deg,
    radial_rel ((r - |p_mesh - c|) / r on mesh hits); analytic_hit, mesh_hit (bool)."""

    depth: np.ndarray
    depth_rel: np.ndarray
    normal_deg: np.ndarray
    radial_rel: np.ndarray
    analytic_hit: np.ndarray
    mesh_hit: np.ndarray


def compare_views(
    analytic: ViewHits,
    mesh: ViewHits,
    centers,
    radii,
    segments,
    rings,
    timings: dict | None = None,
    return_pixels: bool = False,
):
    """The comparison report (a JSON-serialisable dict) of two views of the same camera.

    centers (M, 3), radii (M,): the spheres; segments, rings: the UV tessellation of the meshes,
    scalars or (M,) per sphere. timings: {"analytic": {stage: s}, "mesh": {stage: s}} (optional).
    With return_pixels, returns (report, PixelErrors) for heatmaps.
    """
    if analytic.shape != mesh.shape:
        raise ValueError(f"views differ in size: {analytic.shape} vs {mesh.shape}")
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    m = len(centers)
    if radii.shape != (m,):
        raise ValueError(f"radii must have shape ({m},); got {radii.shape}")
    seg = _per_sphere(segments, m)
    rng = _per_sphere(rings, m)
    for v in (analytic.sphere, mesh.sphere):
        if v.size and v.max() >= m:
            raise ValueError(f"a view hits sphere {int(v.max())}, but only {m} spheres were given")
    h, w = analytic.shape
    a_hit, m_hit = analytic.sphere >= 0, mesh.sphere >= 0
    both = a_hit & m_hit
    same = both & (analytic.sphere == mesh.sphere)
    union = a_hit | m_hit
    nan = np.full((h, w), np.nan)

    # --- depth, on pixels where both saw the same sphere -------------------------------------
    s = analytic.sphere[same]
    r_s, c_s = radii[s], centers[s]
    err = mesh.distance[same] - analytic.distance[same]
    tol = 2e-6 * (r_s + np.linalg.norm(c_s, axis=1)) + 4 * EPS32 * analytic.distance[same]
    f = analytic.position[same] - c_s
    u = analytic.ray[same]
    b = np.linalg.norm(f - np.einsum("ij,ij->i", f, u)[:, None] * u, axis=1)
    bound = np.nan_to_num(depth_error_bound(np.minimum(b, r_s), r_s, seg[s], rng[s]), nan=0.0)
    depth_violations = int(np.count_nonzero((err > bound + tol) | (err < -tol)))
    h_ratio = inscribed_ratio(seg[s], rng[s])
    interior = b < h_ratio * r_s  # rays through Ball(h_min): the mesh must be hit
    depth_img, depth_rel_img = nan.copy(), nan.copy()
    depth_img[same] = err
    depth_rel_img[same] = err / r_s

    # --- normals ----------------------------------------------------------------------------
    cos = np.einsum("ij,ij->i", analytic.normal[same], mesh.normal[same])
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    normal_img = nan.copy()
    normal_img[same] = angle

    # --- radial error of every mesh hit against its sphere's bound --------------------------
    sm = mesh.sphere[m_hit]
    rm, cm = radii[sm], centers[sm]
    radial = rm - np.linalg.norm(mesh.position[m_hit] - cm, axis=1)
    radial_rel = radial / rm
    gap = radial_gap_bound(seg, rng)
    tol_m = 2e-6 * (rm + np.linalg.norm(cm, axis=1)) + 4 * EPS32 * mesh.distance[m_hit]
    bad = (radial > gap[sm] * rm + tol_m) | (radial < -tol_m)
    radial_img = nan.copy()
    radial_img[m_hit] = radial_rel
    per_max = np.full(m, -np.inf)
    np.maximum.at(per_max, sm, radial_rel)
    per_pixels = np.bincount(sm, minlength=m)
    per_bad = np.bincount(sm, weights=bad, minlength=m).astype(np.int64)
    seen = np.flatnonzero(per_pixels > 0)
    ratio = per_max[seen] / np.where(gap[seen] > 0, gap[seen], 1.0)

    report = {
        "pixels": {"width": int(w), "height": int(h), "total": int(w * h)},
        "tessellation": _tessellation(seg, rng),
        "silhouette": {
            "analytic_pixels": int(a_hit.sum()),
            "mesh_pixels": int(m_hit.sum()),
            "both": int(both.sum()),
            "analytic_only": int((a_hit & ~m_hit).sum()),
            "mesh_only": int((m_hit & ~a_hit).sum()),
            "different_sphere": int((both & ~same).sum()),
            "iou": float(both.sum() / union.sum()) if union.any() else 1.0,
        },
        "depth_error": {
            "pixels": int(same.sum()),
            "abs": stats(np.abs(err)),
            "rel_radius": stats(np.abs(err) / r_s),
            "signed_mean": float(err.mean()) if err.size else None,
            "bound_rel_max": float((bound / r_s).max()) if err.size else None,
            "bound_violations": depth_violations,
            "interior_pixels": int(interior.sum()),
            "interior_rel_radius": stats(np.abs(err[interior]) / r_s[interior]),
            "interior_bound_rel": float(np.sqrt(1 - h_ratio[interior] ** 2).max())
            if interior.any()
            else None,
        },
        "normal_error_deg": {
            **stats(angle),
            "flat_bound_deg": float(np.degrees(ray_normal_angle_bound(seg, rng)).max())
            if m
            else None,
        },
        "radial": {
            "max_rel": float(radial_rel.max()) if radial_rel.size else None,
            "bound_rel": float(gap[seen].max()) if seen.size else None,
            "max_ratio_to_bound": float(ratio.max()) if seen.size else None,
            "violations": int(bad.sum()),
            "spheres": {
                "index": seen.tolist(),
                "pixels": per_pixels[seen].tolist(),
                "max_radial_error_rel": per_max[seen].tolist(),
                "bound_rel": gap[seen].tolist(),
                "violations": per_bad[seen].tolist(),
            },
        },
        "timings": timing_report(timings),
    }
    if return_pixels:
        return report, PixelErrors(depth_img, depth_rel_img, normal_img, radial_img, a_hit, m_hit)
    return report


def compare_frames(
    analytic_frame, mesh_frame, camera, centers, radii, segments, rings, timings=None, **kw
):
    """compare_views of two core.frame.Frames (depth, normal, sphere_id passes) of one camera."""
    return compare_views(
        ViewHits.from_frame(analytic_frame, camera),
        ViewHits.from_frame(mesh_frame, camera),
        centers,
        radii,
        segments,
        rings,
        timings,
        **kw,
    )


def _tessellation(seg, rng) -> dict:
    pairs = np.unique(np.stack([seg, rng], axis=1), axis=0) if len(seg) else np.zeros((0, 2))
    return {"segments_rings": [[int(a), int(b)] for a, b in pairs]}


def timing_report(timings: dict | None) -> dict:
    """{"analytic": {...}, "mesh": {...}, "total_analytic", "total_mesh", "total_time_ratio",
    "render_time_ratio", "trace_ratio"}.

    total_time_ratio = total mesh time / total analytic time, all stages (> 1: the analytic
    path is faster); render_time_ratio and trace_ratio likewise for the "render" and the
    "trace" stage alone. None where a time is missing.
    """
    timings = timings or {}
    a = {k: float(v) for k, v in timings.get("analytic", {}).items()}
    m = {k: float(v) for k, v in timings.get("mesh", {}).items()}
    ta, tm = (sum(a.values()) if a else None), (sum(m.values()) if m else None)

    def ratio(x, y):
        return float(x / y) if x is not None and y is not None and y > 0 else None

    return {
        "analytic": a,
        "mesh": m,
        "total_analytic": ta,
        "total_mesh": tm,
        "total_time_ratio": ratio(tm, ta),
        "render_time_ratio": ratio(m.get("render"), a.get("render")),
        "trace_ratio": ratio(m.get("trace"), a.get("trace")),
    }


def summary_lines(report: dict) -> list[str]:
    """A few short human-readable lines of a report (for a panel or a log)."""

    def num(x, fmt):
        return "-" if x is None else format(x, fmt)

    sil, depth, normal = report["silhouette"], report["depth_error"], report["normal_error_deg"]
    radial, t = report["radial"], report["timings"]
    rel = depth["rel_radius"]
    lines = [
        f"silhouette IoU {num(sil['iou'], '.4f')}: {sil['analytic_only']} px sphere only, "
        f"{sil['mesh_only']} px mesh only",
        f"depth error / r: mean {num(rel['mean'], '.2e')}, p95 {num(rel['p95'], '.2e')}, "
        f"max {num(rel['max'], '.2e')}",
        f"normal error: mean {num(normal['mean'], '.2f')}, p95 {num(normal['p95'], '.2f')}, "
        f"max {num(normal['max'], '.2f')} deg",
        f"radial error / r: max {num(radial['max_rel'], '.2e')} of bound "
        f"{num(radial['bound_rel'], '.2e')}; {radial['violations'] + depth['bound_violations']} "
        "violations",
    ]
    if t["total_time_ratio"] is not None:
        lines.append(
            f"total time: analytic {t['total_analytic']:.3f} s, mesh {t['total_mesh']:.3f} s "
            f"(total time ratio mesh/analytic {t['total_time_ratio']:.1f})"
        )
    return lines


REPORT_FIELDS = {
    "pixels": ("width", "height", "total"),
    "tessellation": ("segments_rings",),
    "silhouette": (
        "analytic_pixels",
        "mesh_pixels",
        "both",
        "analytic_only",
        "mesh_only",
        "different_sphere",
        "iou",
    ),
    "depth_error": (
        "pixels",
        "abs",
        "rel_radius",
        "signed_mean",
        "bound_rel_max",
        "bound_violations",
        "interior_pixels",
        "interior_rel_radius",
        "interior_bound_rel",
    ),
    "normal_error_deg": ("mean", "p95", "max", "count", "flat_bound_deg"),
    "radial": ("max_rel", "bound_rel", "max_ratio_to_bound", "violations", "spheres"),
    "timings": (
        "analytic",
        "mesh",
        "total_analytic",
        "total_mesh",
        "total_time_ratio",
        "render_time_ratio",
        "trace_ratio",
    ),
}
