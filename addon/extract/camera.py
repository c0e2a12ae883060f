"""core Camera from a Blender camera object, or from a 3D View's projection."""

from __future__ import annotations

import numpy as np

from ..core import scene as core_scene
from .errors import ExtractionError


def camera_from_blender(camera_object, render, percentage: int | None = None):
    """core Camera from an (evaluated) camera object and ``scene.render``."""
    cam = camera_object.data
    if cam.type not in {"PERSP", "ORTHO"}:
        raise ExtractionError(
            f"Camera '{camera_object.name}' is {cam.type.lower()}: only perspective and "
            "orthographic cameras are supported"
        )
    matrix = np.array(camera_object.matrix_world, dtype=np.float64)
    axes = matrix[:3, :3]
    matrix[:3, :3] = axes / np.linalg.norm(axes, axis=0)  # Blender ignores the camera's scale
    dof = cam.dof
    return core_scene.Camera(
        matrix_world=matrix,
        type=cam.type,
        lens=cam.lens,
        sensor_width=cam.sensor_width,
        sensor_height=cam.sensor_height,
        sensor_fit=cam.sensor_fit,
        ortho_scale=cam.ortho_scale,
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        clip_start=cam.clip_start,
        clip_end=cam.clip_end,
        resolution_x=render.resolution_x,
        resolution_y=render.resolution_y,
        resolution_percentage=percentage or render.resolution_percentage,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
        use_dof=dof.use_dof,
        focus_distance=focal_distance(camera_object) if dof.use_dof else dof.focus_distance,
        aperture_fstop=dof.aperture_fstop,
        aperture_blades=dof.aperture_blades,
        aperture_rotation=dof.aperture_rotation,
        aperture_ratio=dof.aperture_ratio,
    )


def focal_distance(camera_object) -> float:
    """The distance in focus, as Cycles' ``blender_camera_focal_distance``: the focus object's
    origin (or its focus bone's) measured along the camera's view axis, else focus_distance."""
    dof = camera_object.data.dof
    target = dof.focus_object
    if target is None:
        return dof.focus_distance
    matrix = np.array(target.matrix_world, dtype=np.float64)
    bone_name = getattr(dof, "focus_subtarget", "")
    if target.pose is not None and bone_name and bone_name in target.pose.bones:
        matrix = matrix @ np.array(target.pose.bones[bone_name].matrix, dtype=np.float64)
    camera = np.array(camera_object.matrix_world, dtype=np.float64)
    axis = camera[:3, 2] / np.linalg.norm(camera[:3, 2])
    return abs(float(axis @ (camera[:3, 3] - matrix[:3, 3])))


def camera_from_projection(view_matrix, window_matrix, width: int, height: int):
    """core Camera for a 3D View (``region_data.view_matrix`` / ``window_matrix``, region size in
    px): the projection read back as a horizontally fitted camera (sensor 36 mm)."""
    view = np.array(view_matrix, dtype=np.float64)
    p = np.array(window_matrix, dtype=np.float64)
    aspect = height / width
    common = dict(
        matrix_world=np.linalg.inv(view),
        sensor_width=36.0,
        sensor_fit="HORIZONTAL",
        resolution_x=width,
        resolution_y=height,
    )
    if p[3, 3] == 0.0:  # perspective
        near = p[2, 3] / (p[2, 2] - 1.0)
        far = p[2, 3] / (p[2, 2] + 1.0)
        return core_scene.Camera(
            type="PERSP",
            lens=p[0, 0] * 36.0 / 2.0,
            shift_x=p[0, 2] / 2.0,
            shift_y=p[1, 2] * aspect / 2.0,
            clip_start=near,
            clip_end=far,
            **common,
        )
    far = (1.0 - p[2, 3]) / p[2, 2] if p[2, 2] else 1e4
    return core_scene.Camera(
        type="ORTHO",
        ortho_scale=2.0 / p[0, 0],
        shift_x=-p[0, 3] / 2.0,
        shift_y=-p[1, 3] * aspect / 2.0,
        clip_start=0.0,
        clip_end=abs(far),
        **common,
    )
