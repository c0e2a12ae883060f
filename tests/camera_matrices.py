"""Camera matrices the tests place cameras with (numpy only, for every test folder)."""

import numpy as np


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """A camera matrix_world at ``eye`` looking at ``target`` (Blender cameras look along
    their local -Z, +Y up)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(f, up)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(x, f), -f, eye
    return m
