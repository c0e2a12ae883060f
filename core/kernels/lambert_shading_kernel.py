"""Numba kernel: a camera tile's hits on Lambert, Principled and Glossy spheres, lit by point
and spot lights (without size, or with a radius), area lights, suns and a uniform world, with
their shadows, shaded and written into the tile's float32 passes or added into its sums
(float64 arithmetic).

Imported only by core.kernels.loader (it imports numba). Per hit pixel it repeats, with the same
operations in the same order (no fastmath: LLVM contracts nothing into fused multiply-adds):

* the hit record of core.kernels.hit_rows_kernel (v = (o - c) + t·d, n = v / |v|, p = n·r + c);
* the normal turned towards the eye, as core.render.tile.facing_normals (pinhole grids) or
  against the ray (orthographic grids, a lens's rays: facing_directions);
* each light's sample, as core.lights for a point light of radius 0 (the unit direction to
  the light, w = (invarea/π)·max(n·ω, 0)/d²), times a spot's cone
  (core.kernels.light_samples_kernel.spot_cone);
* a sun's (angle 0) sample: the direction towards it, w = max(n·ω, 0);
* a point or spot light with a radius, an area light, a sun with an angle: its
  settings.light_samples samples of the disk facing the point, of its area or of its cone
  (core.kernels.light_samples_kernel.disk_sample, area_sample, sun_sample; a spot's cone),
  each drawn by the pixel sample's key, each sample's shadow ray (from it to the lifted point
  through the light's kept map with reach; for a sun from the lifted point through the grid),
  their mean, as core.render.shading.soft_irradiance (``soft_sample``);
* its shadow ray, as core.render.shading.visible_delta makes it: for a point light from the
  light to the point lifted by ε·(scale + |light|) along n, t in (0, 1), skipped on spheres
  that nothing shades (CubeMap.unshadowed), traced through the light's kept cube map with the
  test of core.kernels.cubemap_kernel; for a sun from the point lifted by ε·scale towards the
  sun, walked through the grid of all spheres (core.kernels.grid_kernel);
* a uniform world's light, as core.render.world_light.world_lighting gives it to Lambert
  points: the sample key of the pixel's sample, its rotation of the stratified set
  (core.kernels.sampling_kernel), the cosine-weighted rays from the point lifted by ε·scale
  walked through the grid of all spheres (core.kernels.world_kernel.free_directions), the
  albedo as lambert_albedo computes it, times the unoccluded fraction and the world's radiance;
* radiance = Σ_lights w·V·color·power, times albedo/π, as core.render.shading.direct_lighting;
  at a Principled or Glossy point (its BSDF set up once per hit from the view direction, the
  material row and the sphere's colour: core.kernels.bsdf_kernel) Σ_lights f(ω)·w·V·color·power,
  f at each sample's direction ω (``soft_light_bsdf``), as direct_lighting with a
  core.render.bsdf.SurfaceBsdf; in a tile with such a point, the world's light at every hit
  by BSDF samples (``world_sampled``), as core.render.world_light.sampled_world;

and writes Combined (alpha 1), the normal, depth, object index and sphere id passes where they
are asked for (arrays of length 0 where not), at every pixel: misses get the backgrounds.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .bsdf_kernel import SETUP_COLUMNS, f, sample, setup
from .bsdf_tables import KIND
from .camera_kernel import MISS_SLACK, ray_length, sphere_root
from .cubemap_kernel import blocked_in_cell, cube_cell
from .grid_kernel import walk
from .hit_rows_kernel import sphere_hit
from .light_samples_kernel import SPOT_COLUMN, area_sample, disk_sample, spot_cone, sun_sample
from .sampling_kernel import hash_pair, rotated
from .world_kernel import free_directions

JIT = {"nogil": True, "cache": True, "error_model": "numpy"}
SUN = 1.0  # lights[:, 8]: 0 for a point or spot light without size, SUN for a sun,
DISK = 2.0  # DISK for a point or spot light with a radius (its disk facing the point, soft
AREA = 3.0  # falloff), AREA for an area light,
DARK = 4.0  # DARK for a light that lights nothing (an area light of size 0, as Cycles'),
CONE = 5.0  # CONE for a sun with an angle (directions in its cone)
BLOCK = 128  # pixels whose hits are gathered, then lit light by light (loops LLVM vectorizes)


@numba.njit(**JIT)
def shade_rows(
    lo,
    hi,
    width,
    rays,
    pinhole,
    own_rays,
    t,
    prim,
    centers,
    radii,
    colors,
    scale,
    pass_index,
    object_id,
    material,
    bsdf_rows,
    e_table,
    s_table,
    lights,
    shadowed,
    epsilon,
    rotation,
    turn,
    faces,
    cell_base,
    row_base,
    start,
    items,
    next_bound,
    rows,
    free,
    grid_lo,
    grid_cell,
    grid_res,
    grid_start,
    grid_items,
    grid_big,
    miss_l2,
    grid_scene,
    world_rgb,
    world_base,
    stream_hash,
    lobe_hash,
    world_bsdf,
    key_info,
    light_base,
    light_hash,
    out_base,
    out_stride,
    miss,
    combined,
    normal,
    depth,
    index_ob,
    sphere_id,
    rgb,
    covered,
    normal_sum,
):
    """Shade the pixels [lo, hi) (flat, row-major, ``width`` a row) of a camera tile.

    rays (6, 3): the grid's vectors (core.trace.raygrid.RayGrid.vectors), pinhole (every ray
    starts at its origin, the eye) or orthographic (one direction, pinhole False); or own_rays
    (N, 6): each pixel's ray itself, origin and direction (a lens's rays; length 0: the grid's);
    t (N,) float64, prim (N,) int64: each pixel's nearest hit (-1: a miss, left as it is).
    centers (M, 3), radii (M,), colors (M, 3) (the albedo), scale (M,) (|centre| + radius),
    pass_index (M,), object_id (M,): the spheres. material (M,) int64: each sphere's row of
    bsdf_rows (K, C) (core.kernels.bsdf_tables.row_constants), read where a row is not Lambert
    (length 0: every sphere is Lambert); e_table, s_table: core.kernels.bsdf_tables'
    albedo_tables. lights (L, COLUMNS of core.kernels.light_samples_kernel): per point or spot
    light its position (3), invarea/π, color·power (3), |position|, 0 or DISK, then for a disk
    its radius, radiance and kept map's reach; per sun the unit direction towards it (3), 0,
    color·strength (3), 0 and SUN or CONE (then its cone); per area light its position, 0,
    color·power, |position|, AREA, 0, 0 and its reach, then its extent; a spot's cone (see
    light_samples_kernel). shadowed (L,) bool: its shadow rays are traced;
    epsilon: the backend's shadow epsilon. A sun's shadow rays walk the grid of all spheres
    (core.kernels.grid_kernel.walk: grid_lo, grid_cell, grid_res, grid_start, grid_items,
    grid_big, miss_l2 (M,), grid_scene), from the point lifted by ε·scale along n towards
    the sun, as visible_delta traces them, and the world's rays. world_rgb (3,): the uniform
    world's radiance; world_base (S, 2): its stratified sample set (S = 0: the world lights
    nothing); stream_hash: splitmix64 of its stream; world_bsdf: whether any hit of the tile
    has a BSDF (core.render.bsdf.SurfaceBsdf.lambert False over them), whose world light then
    comes from BSDF samples at every hit (``world_sampled``; lobe_hash: splitmix64 of the lobe
    choice's stream), as core.render.world_light.sampled_world; key_info (5,) int64: the
    tile's x0, y0, the frame's width, the samples per pixel and this sample's index (the sample
    keys of core.render.tile.sample_keys). Per point light l its kept cube map, stacked:
    rotation (L, 3, 3), turn (L,), faces (L, 6, 7) (core.kernels.cubemap_kernel.cube_cell),
    its cells from cell_base[l] in start (CSR over items / next_bound, item values local to the
    map), its spheres' rows (core.kernels.cubemap_kernel.trace_rays) from row_base[l] in rows,
    and free (L, M) bool: spheres nothing shades from it. Outputs (written at hit pixels
    only): combined (N, 4), normal (N, 3), depth (N,), index_ob (N,) float32 and sphere_id
    (N,) int32, each of length 0 when not asked for; or, for one sample of several, added into
    the sums rgb (N, 3), covered (N,) and normal_sum (N, 3) float64 (of length 0 otherwise),
    as core.render.tile sums the samples (the data passes then come from the first sample:
    of length 0 for the others).
    Outputs: every pixel of [lo, hi) is written (misses: ``miss`` (7,), combined's RGBA,
    then the depth, index_ob and sphere id backgrounds; normal 0), pixel (row, col) of the tile
    at out_base + row·out_stride + col of the flat passes: the tile's own (0, width) or the
    frame's. The sums are the tile's own (N rows) and keep their misses as they are.

    Block by block: the hits' records first, then per light every hit's sample (one loop
    without branches, which LLVM vectorizes), its shadow rays, and the sums; then the writes.
    """
    cube = (rotation, turn, faces, cell_base, row_base, start, items, next_bound, rows)
    grid = (grid_lo, grid_cell, grid_res, grid_start, grid_items, grid_big, miss_l2, grid_scene)
    summed = rgb.shape[0] > 0
    explicit = own_rays.shape[0] > 0
    o0x, o0y, o0z = rays[0, 0], rays[0, 1], rays[0, 2]
    odxx, odxy, odxz = rays[1, 0], rays[1, 1], rays[1, 2]
    odyx, odyy, odyz = rays[2, 0], rays[2, 1], rays[2, 2]
    d0x, d0y, d0z = rays[3, 0], rays[3, 1], rays[3, 2]
    ddxx, ddxy, ddxz = rays[4, 0], rays[4, 1], rays[4, 2]
    ddyx, ddyy, ddyz = rays[5, 0], rays[5, 1], rays[5, 2]
    world_count = world_base.shape[0]
    want_normal = normal_sum.shape[0] > 0 if summed else normal.shape[0] > 0
    want_depth = depth.shape[0] > 0
    want_index = index_ob.shape[0] > 0
    want_id = sphere_id.shape[0] > 0
    miss_rgba = miss[:4].astype(np.float32)
    at = np.empty(BLOCK, np.int64)
    px, py, pz = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)
    nx, ny, nz = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)
    weight = np.empty(BLOCK)
    red, green, blue = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)
    keys = np.empty(BLOCK, np.uint64)
    with_bsdf = material.shape[0] > 0
    layered = np.zeros(BLOCK, np.bool_)  # a Principled or Glossy point: f per light direction
    surface = np.empty((BLOCK, SETUP_COLUMNS))  # its BSDF's set-up
    fr, fg, fb = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)  # its f·w·V of one light
    for b0 in range(lo, hi, BLOCK):
        b1 = min(b0 + BLOCK, hi)
        count = 0
        block_bsdf = False
        for k in range(b0, b1):
            if prim[k] >= 0:
                at[count] = k
                count += 1
            elif not summed:  # a miss: the backgrounds
                row = k // width
                o = out_base + row * out_stride + (k - row * width)
                combined[o, 0], combined[o, 1] = miss_rgba[0], miss_rgba[1]
                combined[o, 2], combined[o, 3] = miss_rgba[2], miss_rgba[3]
                if want_normal:
                    normal[o, 0], normal[o, 1], normal[o, 2] = 0.0, 0.0, 0.0
                if want_depth:
                    depth[o] = miss[4]
                if want_index:
                    index_ob[o] = miss[5]
                if want_id:
                    sphere_id[o] = np.int32(miss[6])
        for q in range(count):
            k = at[q]
            j = prim[k]
            row = k // width
            if explicit:  # a lens ray
                ox, oy, oz = own_rays[k, 0], own_rays[k, 1], own_rays[k, 2]
                dx, dy, dz = own_rays[k, 3], own_rays[k, 4], own_rays[k, 5]
            else:  # hit_rows_kernel.grid_ray, written out (a call that takes an array per pixel
                y = float(row)  # costs its reference count, shared by the threads)
                x = float(k - row * width)
                dx = (d0x + y * ddyx) + x * ddxx
                dy = (d0y + y * ddyy) + x * ddxy
                dz = (d0z + y * ddyz) + x * ddxz
                ox, oy, oz = o0x, o0y, o0z
                if not pinhole:
                    ox = (o0x + y * odyx) + x * odxx
                    oy = (o0y + y * odyy) + x * odxy
                    oz = (o0z + y * odyz) + x * odxz
            (ax, ay, az), (qx, qy, qz) = sphere_hit(
                ox, oy, oz, dx, dy, dz, t[k], centers[j, 0], centers[j, 1], centers[j, 2], radii[j]
            )
            if pinhole and not explicit:  # core.render.tile.facing_normals: seen from inside,
                back = ((0.0 + ax * (qx - ox)) + ay * (qy - oy)) + az * (qz - oz) > 0  # turned
            else:  # orthographic, lens rays: against the ray's direction (facing_directions)
                back = ((0.0 + ax * dx) + ay * dy) + az * dz > 0
            flip = -1.0 if back else 1.0
            px[q], py[q], pz[q] = qx, qy, qz
            nx[q], ny[q], nz[q] = ax * flip, ay * flip, az * flip
            red[q], green[q], blue[q] = 0.0, 0.0, 0.0
            # core.render.tile.sample_keys: (global pixel index) × samples + sample
            pixel = np.uint64(row + key_info[1]) * np.uint64(key_info[2]) + np.uint64(
                k - row * width + key_info[0]
            )
            keys[q] = pixel * np.uint64(key_info[3]) + np.uint64(key_info[4])
            layered[q] = with_bsdf and bsdf_rows[material[j], KIND] != 0
            if layered[q] or world_bsdf:  # core.render.tile.view_directions: towards the eye
                if pinhole and not explicit:
                    wx, wy, wz = ox - qx, oy - qy, oz - qz
                    wl = math.sqrt((wx * wx + wy * wy) + wz * wz)
                    wx, wy, wz = wx / wl, wy / wl, wz / wl
                else:  # against the ray (orthographic, a lens's)
                    wl = math.sqrt((dx * dx + dy * dy) + dz * dz)
                    wx, wy, wz = -(dx / wl), -(dy / wl), -(dz / wl)
                setup(
                    surface[q], bsdf_rows[material[j]], colors[j, 0], colors[j, 1], colors[j, 2],
                    nx[q], ny[q], nz[q], wx, wy, wz, e_table, s_table,
                )  # fmt: skip
                block_bsdf = block_bsdf or layered[q]
        for li in range(lights.shape[0]):
            lx, ly, lz = lights[li, 0], lights[li, 1], lights[li, 2]
            factor = lights[li, 3]
            kind = lights[li, 8]
            spotted = lights[li, SPOT_COLUMN] > 0
            if kind == DARK:
                continue
            if kind == DISK or kind == AREA or kind == CONE:  # samples, shadows, their mean
                for q in range(count):
                    j = prim[at[q]]
                    su, sv = hash_pair(keys[q], light_hash[li])
                    if block_bsdf and layered[q]:
                        fr[q], fg[q], fb[q] = soft_light_bsdf(
                            li, px[q], py[q], pz[q], nx[q], ny[q], nz[q], scale[j], su, sv,
                            lights, shadowed[li], epsilon, light_base, cube, grid, centers,
                            radii, surface[q],
                        )  # fmt: skip
                        continue
                    weight[q] = soft_light(
                        li, px[q], py[q], pz[q], nx[q], ny[q], nz[q], scale[j], su, sv, lights,
                        shadowed[li], epsilon, light_base, cube, grid, centers, radii,
                    )  # fmt: skip
            elif kind == SUN:  # (lx, ly, lz): the unit direction towards the sun
                for q in range(count):
                    cos = ((0.0 + nx[q] * lx) + ny[q] * ly) + nz[q] * lz
                    weight[q] = max(cos, 0.0)
            else:
                for q in range(count):
                    vx, vy, vz = lx - px[q], ly - py[q], lz - pz[q]
                    d2 = vx * vx + vy * vy + vz * vz
                    inv_d = 1.0 / math.sqrt(d2) if d2 > 0 else 0.0
                    vx, vy, vz = vx * inv_d, vy * inv_d, vz * inv_d
                    cos = ((0.0 + nx[q] * vx) + ny[q] * vy) + nz[q] * vz
                    cos = max(cos, 0.0)
                    w = ((factor * cos) * inv_d) * inv_d
                    if spotted:  # (the call only for a spot: a cone of 1 costs a pixel's call)
                        w *= spot_cone(lights, li, lx, ly, lz, px[q], py[q], pz[q])
                    weight[q] = w
            if shadowed[li] and kind == SUN:  # from the lifted point towards the sun
                for q in range(count):
                    if weight[q] > 0:
                        off = epsilon * (scale[prim[at[q]]] + 0.0) + 1e-300
                        sx, sy, sz = nx[q] * off + px[q], ny[q] * off + py[q], nz[q] * off + pz[q]
                        if sun_blocked(sx, sy, sz, lx, ly, lz, grid, centers, radii):
                            weight[q] = 0.0
            elif shadowed[li] and kind == 0.0:  # a point or spot light without size
                lift = lights[li, 7]
                base_c, base_r = cell_base[li], row_base[li]
                for q in range(count):
                    j = prim[at[q]]
                    if weight[q] > 0 and not free[li, j]:
                        off = epsilon * (scale[j] + lift) + 1e-300
                        sx = (nx[q] * off + px[q]) - lx
                        sy = (ny[q] * off + py[q]) - ly
                        sz = (nz[q] * off + pz[q]) - lz
                        length = ray_length(lx, ly, lz, sx, sy, sz, 0.0, 1.0)
                        if length > 0:
                            ux, uy, uz = sx / length, sy / length, sz / length
                            cell = cube_cell(ux, uy, uz, rotation[li], turn[li], faces[li])
                            if cell >= 0 and blocked_in_cell(
                                False, 0.0, 0.0, 0.0, ux, uy, uz, length, 0.0, 1.0,
                                base_c + cell, start, items, next_bound, rows, base_r,
                            ):  # fmt: skip
                                weight[q] = 0.0
            pr, pg, pb = lights[li, 4], lights[li, 5], lights[li, 6]
            if not block_bsdf:
                for q in range(count):
                    w = weight[q]
                    red[q] += w * pr
                    green[q] += w * pg
                    blue[q] += w * pb
                continue
            if kind == SUN or kind == 0.0:  # f at the light's direction, times w·V
                for q in range(count):
                    if layered[q] and not weight[q] > 0:  # unlit: f·0 (f is finite)
                        fr[q], fg[q], fb[q] = 0.0, 0.0, 0.0
                    elif layered[q]:
                        if kind == SUN:
                            vx, vy, vz = lx, ly, lz
                        else:  # as the weight's loop: the unit direction to the light
                            vx, vy, vz = lx - px[q], ly - py[q], lz - pz[q]
                            d2 = vx * vx + vy * vy + vz * vz
                            inv_d = 1.0 / math.sqrt(d2) if d2 > 0 else 0.0
                            vx, vy, vz = vx * inv_d, vy * inv_d, vz * inv_d
                        f0, f1, f2 = f(surface[q], nx[q], ny[q], nz[q], vx, vy, vz)
                        w = weight[q]
                        fr[q], fg[q], fb[q] = f0 * w, f1 * w, f2 * w
            for q in range(count):
                if layered[q]:  # core.render.shading.direct_lighting: f·w·V × color·power
                    red[q] += fr[q] * pr
                    green[q] += fg[q] * pg
                    blue[q] += fb[q] * pb
                else:
                    w = weight[q]
                    red[q] += w * pr
                    green[q] += w * pg
                    blue[q] += w * pb
        for q in range(count):
            k = at[q]
            j = prim[k]
            if block_bsdf and layered[q]:  # f in the sums already
                r0, r1, r2 = red[q], green[q], blue[q]
            else:
                r0 = red[q] * (colors[j, 0] / np.pi)
                r1 = green[q] * (colors[j, 1] / np.pi)
                r2 = blue[q] * (colors[j, 2] / np.pi)
            if world_count and world_bsdf:  # the world's light by BSDF samples
                w0, w1, w2 = world_sampled(
                    px[q], py[q], pz[q], nx[q], ny[q], nz[q], epsilon * (scale[j] + 0.0) + 1e-300,
                    surface[q], world_base, keys[q], stream_hash, lobe_hash, world_rgb, grid_lo,
                    grid_cell, grid_res, grid_start, grid_items, grid_big, centers, radii, miss_l2,
                    grid_scene,
                )  # fmt: skip
                r0 += w0
                r1 += w1
                r2 += w2
            elif world_count:  # the uniform world's light: cosine-weighted rays through the grid
                su, sv = hash_pair(keys[q], stream_hash)
                h = epsilon * (scale[j] + 0.0) + 1e-300
                unblocked = free_directions(
                    px[q], py[q], pz[q], nx[q], ny[q], nz[q], h, world_base, su, sv, np.inf,
                    grid_lo, grid_cell, grid_res, grid_start, grid_items, grid_big, centers, radii,
                    miss_l2, grid_scene,
                )  # fmt: skip
                fraction = unblocked / world_count
                # core.render.world_light.lambert_albedo: f·cos / pdf along the normal
                cos_i = (nx[q] * nx[q] + ny[q] * ny[q]) + nz[q] * nz[q]
                up = cos_i > 0
                pdf = cos_i / np.pi if up else 0.0
                cos_c = max(cos_i, 0.0)
                f0 = colors[j, 0] / np.pi if up else 0.0
                f1 = colors[j, 1] / np.pi if up else 0.0
                f2 = colors[j, 2] / np.pi if up else 0.0
                r0 += ((f0 * cos_c) / pdf * fraction) * world_rgb[0]
                r1 += ((f1 * cos_c) / pdf * fraction) * world_rgb[1]
                r2 += ((f2 * cos_c) / pdf * fraction) * world_rgb[2]
            row = k // width
            o = out_base + row * out_stride + (k - row * width)  # in the passes
            if summed:  # one sample of several: into the (tile's) sums
                rgb[k, 0] += r0
                rgb[k, 1] += r1
                rgb[k, 2] += r2
                covered[k] += 1.0
                if want_normal:
                    normal_sum[k, 0] += nx[q]
                    normal_sum[k, 1] += ny[q]
                    normal_sum[k, 2] += nz[q]
            else:
                combined[o, 0], combined[o, 1], combined[o, 2] = r0, r1, r2
                combined[o, 3] = np.float32(1.0)
                if want_normal:
                    normal[o, 0], normal[o, 1], normal[o, 2] = nx[q], ny[q], nz[q]
            if want_depth:
                depth[o] = t[k]
            if want_index:
                index_ob[o] = pass_index[j]
            if want_id:
                sphere_id[o] = object_id[j]


@numba.njit(**JIT)
def soft_light(li, px, py, pz, nx, ny, nz, scale, su, sv, lights, shadowed, epsilon, light_base,
               cube, grid, centers, radii):  # fmt: skip
    """The mean of w·V over the S samples light_base[li] (S, 2), rotated by (su, sv), of the
    light li with a size at the point p with unit normal n (its scale: |centre| + radius of its
    sphere), as core.render.shading.soft_irradiance averages them: each sample from
    ``soft_sample``, its shadow ray (``shadowed``) from the sample to p lifted by
    ε·(scale + |light|) along n, t in (0, 1), through the map around the light (``cube``:
    rotation, turn, faces, cell_base, row_base, start, items, next_bound, rows as shade_rows
    takes them; core.kernels.cubemap_kernel.blocked_in_cell), or all spheres for a sample
    outside the map's reach (as the map's own query declines such rays); a sun's from p lifted
    by ε·scale along the sample's direction through the grid of all spheres (``grid``: lo,
    cell, res, start, items, big, miss_l2, scene; core.kernels.grid_kernel.walk). (The shadow
    test is written out here and in soft_light_bsdf: a call per sample that passes the tables
    costs more than the sample.)"""
    rotation, turn, faces, cell_base, row_base, start, items, next_bound, rows = cube
    cx, cy, cz = lights[li, 0], lights[li, 1], lights[li, 2]
    reach, cone = lights[li, 11], lights[li, 8] == CONE
    off = epsilon * (scale + lights[li, 7]) + 1e-300
    hx, hy, hz = px + nx * off, py + ny * off, pz + nz * off  # soft_irradiance's lift
    count = light_base.shape[1]
    total = 0.0
    for k in range(count):
        u0, u1 = rotated(light_base[li, k, 0], light_base[li, k, 1], su, sv)
        (ix, iy, iz), (qx, qy, qz), w = soft_sample(lights, li, px, py, pz, nx, ny, nz, u0, u1)
        if w > 0 and shadowed:
            if cone:  # from the lifted point towards the sun
                if sun_blocked(hx, hy, hz, ix, iy, iz, grid, centers, radii):
                    w = 0.0
            else:
                dx, dy, dz = hx - qx, hy - qy, hz - qz
                length = ray_length(qx, qy, qz, dx, dy, dz, 0.0, 1.0)
                if length > 0:
                    ux, uy, uz = dx / length, dy / length, dz / length
                    gx, gy, gz = qx - cx, qy - cy, qz - cz
                    if math.sqrt(gx * gx + gy * gy + gz * gz) <= reach:
                        cell = cube_cell(ux, uy, uz, rotation[li], turn[li], faces[li])
                        blocked = cell >= 0 and blocked_in_cell(
                            True, qx, qy, qz, ux, uy, uz, length, 0.0, 1.0, cell_base[li] + cell,
                            start, items, next_bound, rows, row_base[li],
                        )  # fmt: skip
                    else:
                        blocked = blocked_by_any(qx, qy, qz, ux, uy, uz, length, centers, radii)
                    if blocked:
                        w = 0.0
        total += w
    return total / count


@numba.njit(**JIT)
def soft_light_bsdf(li, px, py, pz, nx, ny, nz, scale, su, sv, lights, shadowed, epsilon,
                    light_base, cube, grid, centers, radii, surface):  # fmt: skip
    """``soft_light`` at a point with a BSDF (core.kernels.bsdf_kernel's set-up ``surface``):
    the mean of f(ω)·w·V over the same samples and shadow rays (r, g, b), ω each sample's
    direction, as core.render.shading.soft_irradiance with a bsdf."""
    rotation, turn, faces, cell_base, row_base, start, items, next_bound, rows = cube
    cx, cy, cz = lights[li, 0], lights[li, 1], lights[li, 2]
    reach, cone = lights[li, 11], lights[li, 8] == CONE
    off = epsilon * (scale + lights[li, 7]) + 1e-300
    hx, hy, hz = px + nx * off, py + ny * off, pz + nz * off
    count = light_base.shape[1]
    total_r, total_g, total_b = 0.0, 0.0, 0.0
    for k in range(count):
        u0, u1 = rotated(light_base[li, k, 0], light_base[li, k, 1], su, sv)
        (ix, iy, iz), (qx, qy, qz), w = soft_sample(lights, li, px, py, pz, nx, ny, nz, u0, u1)
        if w > 0 and shadowed:
            if cone:
                if sun_blocked(hx, hy, hz, ix, iy, iz, grid, centers, radii):
                    w = 0.0
            else:
                dx, dy, dz = hx - qx, hy - qy, hz - qz
                length = ray_length(qx, qy, qz, dx, dy, dz, 0.0, 1.0)
                if length > 0:
                    ux, uy, uz = dx / length, dy / length, dz / length
                    gx, gy, gz = qx - cx, qy - cy, qz - cz
                    if math.sqrt(gx * gx + gy * gy + gz * gz) <= reach:
                        cell = cube_cell(ux, uy, uz, rotation[li], turn[li], faces[li])
                        blocked = cell >= 0 and blocked_in_cell(
                            True, qx, qy, qz, ux, uy, uz, length, 0.0, 1.0, cell_base[li] + cell,
                            start, items, next_bound, rows, row_base[li],
                        )  # fmt: skip
                    else:
                        blocked = blocked_by_any(qx, qy, qz, ux, uy, uz, length, centers, radii)
                    if blocked:
                        w = 0.0
        if w > 0:  # (unlit: f·0, f finite)
            f0, f1, f2 = f(surface, nx, ny, nz, ix, iy, iz)
            total_r += f0 * w
            total_g += f1 * w
            total_b += f2 * w
    return total_r / count, total_g / count, total_b / count


@numba.njit(**JIT)
def soft_sample(lights, li, px, py, pz, nx, ny, nz, u0, u1):
    """(the unit direction from p towards it, its position (3 floats each; a sun's: the
    direction again), its weight) of the sample (u0, u1) of the light li with a size
    (lights[li]: position, 9: a point or spot light's radius, 10: its radiance per unit power;
    an area light's extent or a sun's cone from core.kernels.light_samples_kernel.AREA_COLUMN)
    for the point p with unit normal n: core.kernels.light_samples_kernel.disk_sample (times a
    spot's cone), area_sample or sun_sample."""
    kind = lights[li, 8]
    if kind == CONE:
        (ux, uy, uz), w = sun_sample(lights, li, nx, ny, nz, u0, u1)
        return (ux, uy, uz), (ux, uy, uz), w
    if kind == AREA:
        return area_sample(lights, li, px, py, pz, nx, ny, nz, u0, u1)
    cx, cy, cz = lights[li, 0], lights[li, 1], lights[li, 2]
    (ix, iy, iz), (qx, qy, qz), w = disk_sample(
        cx, cy, cz, lights[li, 9], lights[li, 10], px, py, pz, nx, ny, nz, u0, u1
    )
    if lights[li, SPOT_COLUMN] > 0:
        w *= spot_cone(lights, li, qx, qy, qz, px, py, pz)
    return (ix, iy, iz), (qx, qy, qz), w


@numba.njit(**JIT)
def sun_blocked(ox, oy, oz, dx, dy, dz, grid, centers, radii):
    """Whether a sphere lies on the ray from (ox, oy, oz) along (dx, dy, dz), t in (0, ∞),
    walked through the grid of all spheres (``grid``: lo, cell, res, start, items, big,
    miss_l2, scene), as the occlusion queries of a sun's shadow rays test it."""
    lo, cell, res, cell_start, cell_items, big, miss_l2, scene = grid
    length = ray_length(ox, oy, oz, dx, dy, dz, 0.0, np.inf)
    if not length > 0:
        return False
    ux, uy, uz = dx / length, dy / length, dz / length
    _, blocker = walk(
        ox, oy, oz, ux, uy, uz, length, 0.0, np.inf, lo, cell, res, cell_start, cell_items, big,
        centers, radii, miss_l2, scene, True,
    )  # fmt: skip
    return blocker >= 0


@numba.njit(**JIT)
def world_sampled(
    px,
    py,
    pz,
    nx,
    ny,
    nz,
    lift,
    surface,
    base,
    key,
    stream_hash,
    lobe_hash,
    radiance,
    lo,
    cell,
    res,
    cell_start,
    cell_items,
    big,
    centers,
    radii,
    miss_l2,
    scene,
):
    """(r, g, b) a uniform world's light (radiance (3,)) at the point p with unit normal n and
    BSDF set-up ``surface``, as core.render.world_light.sampled_world draws it: the S samples
    of base (S, 2) rotated by the key's hash, the lobe picked by its own hash, each direction
    the BSDF reflects weighed by f·cos/pdf and kept where its ray from p + n·lift reaches
    infinity through the grid of all spheres."""
    su, sv = hash_pair(key, stream_hash)
    lobe, _ = hash_pair(key, lobe_hash)
    ox, oy, oz = px + nx * lift, py + ny * lift, pz + nz * lift
    count = base.shape[0]
    total_r, total_g, total_b = 0.0, 0.0, 0.0
    for k in range(count):
        u0, u1 = rotated(base[k, 0], base[k, 1], su, sv)
        pick = (lobe + (k + 0.5) / count) % 1.0
        (dx, dy, dz), pdf = sample(surface, nx, ny, nz, u0, u1, pick)
        if not (pdf > 0 and pdf < np.inf):
            continue
        cos_c = max((nx * dx + ny * dy) + nz * dz, 0.0)
        f0, f1, f2 = f(surface, nx, ny, nz, dx, dy, dz)
        f0, f1, f2 = f0 * cos_c, f1 * cos_c, f2 * cos_c
        if not (f0 > 0 or f1 > 0 or f2 > 0):
            continue
        weight = 1.0 / pdf
        v0 = f0 * weight * radiance[0]
        v1 = f1 * weight * radiance[1]
        v2 = f2 * weight * radiance[2]
        if not (v0 > 0 or v1 > 0 or v2 > 0):
            continue
        ln = ray_length(ox, oy, oz, dx, dy, dz, 0.0, np.inf)
        if ln > 0:
            _, j = walk(
                ox, oy, oz, dx / ln, dy / ln, dz / ln, ln, 0.0, np.inf, lo, cell, res,
                cell_start, cell_items, big, centers, radii, miss_l2, scene, True,
            )  # fmt: skip
            if j >= 0:
                continue
        total_r += v0
        total_g += v1
        total_b += v2
    return total_r / count, total_g / count, total_b / count


@numba.njit(**JIT)
def blocked_by_any(ox, oy, oz, ux, uy, uz, length, centers, radii):
    """Whether any sphere holds a root of the ray in (0, 1) (brute force's test)."""
    for j in range(radii.shape[0]):
        r = radii[j]
        t = sphere_root(
            ox - centers[j, 0], oy - centers[j, 1], oz - centers[j, 2], ux, uy, uz, r,
            r * r * (1 + MISS_SLACK), np.nan, length, 0.0, 1.0,
        )  # fmt: skip
        if t < np.inf:
            return True
    return False
