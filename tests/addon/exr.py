"""A minimal reader for the uncompressed float32 (multi-part) OpenEXR files Blender writes with
``exr_codec = 'NONE'``: an independent check of what lands on disk (no OpenEXR module needed)."""

import struct

import numpy as np


def _header(data: bytes, pos: int):
    """One part header -> (attributes dict, new position)."""
    attributes = {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        type_end = data.index(b"\0", end + 1)
        kind = data[end + 1 : type_end].decode()
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        value = data[type_end + 5 : type_end + 5 + size]
        attributes[name] = (kind, value)
        pos = type_end + 5 + size
    return attributes, pos + 1


def _channels(value: bytes) -> list[tuple[str, int]]:
    out, pos = [], 0
    while value[pos] != 0:
        end = value.index(b"\0", pos)
        (pixel_type,) = struct.unpack_from("<i", value, end + 1)
        out.append((value[pos:end].decode(), pixel_type))
        pos = end + 1 + 16
    return out


def read_exr(path) -> dict[str, np.ndarray]:
    """Channel name (e.g. 'ViewLayer.Depth.Z') -> (H, W) float32, top row first."""
    data = open(path, "rb").read()
    magic, version = struct.unpack_from("<iI", data, 0)
    if magic != 20000630:
        raise ValueError(f"{path}: not an OpenEXR file")
    multipart = bool(version & 0x1000)
    pos, headers = 8, []
    while True:
        attributes, pos = _header(data, pos)
        headers.append(attributes)
        if not multipart or data[pos] == 0:
            pos += 1 if multipart else 0
            break
    channels = {}
    for attributes in headers:
        if attributes["compression"][1] != b"\0":
            raise ValueError("only uncompressed EXR files are supported")
        x0, y0, x1, y1 = struct.unpack("<4i", attributes["dataWindow"][1])
        width, height = x1 - x0 + 1, y1 - y0 + 1
        names = _channels(attributes["channels"][1])
        if any(kind != 2 for _, kind in names):
            raise ValueError("only float32 channels are supported")
        count = height  # one scanline per chunk without compression
        offsets = struct.unpack_from(f"<{count}Q", data, pos)
        pos += 8 * count
        planes = {name: np.empty((height, width), np.float32) for name, _ in names}
        for offset in offsets:
            at = offset + (4 if multipart else 0)
            y, size = struct.unpack_from("<ii", data, at)
            row = np.frombuffer(data, np.float32, size // 4, at + 8).reshape(len(names), width)
            for (name, _), values in zip(names, row, strict=True):
                planes[name][y - y0] = values
        channels.update(planes)
    return channels
