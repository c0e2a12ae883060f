"""The tests' one OpenEXR reader, on the Academy Software Foundation's ``OpenEXR`` bindings (pinned
in requirements/): an independent check of what Blender wrote to disk.

``read_exr(path) -> {channel name: (H, W) float32 array}``, rows top-first (the data window's
first row first), half and uint channels converted. Names are as stored; in a multi-part file
(Blender's multilayer EXRs, one part per pass such as ``ViewLayer.Depth``) a channel whose name
holds no layer prefix gets its part's name in front (``ViewLayer.Depth`` + ``Z``), so every
writer's files read as ``ViewLayer.Depth.Z``.
"""

from __future__ import annotations

import numpy as np
import OpenEXR


def read_exr(path) -> dict[str, np.ndarray]:
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        multipart = len(exr.parts) > 1
        images = {}
        for part in exr.parts:
            prefix = part.name() + "." if multipart and part.name() else ""
            for name, channel in part.channels.items():
                key = name if "." in name else prefix + name
                if key in images:
                    raise ValueError(f"{path}: channel {key!r} is in two parts")
                images[key] = np.asarray(channel.pixels, np.float32)
    return images
