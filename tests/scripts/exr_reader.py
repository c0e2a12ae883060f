"""A small independent OpenEXR reader for the tests: one-part scanline files, NONE / ZIPS / ZIP.

Enough to check what Blender wrote (channel names and values) without OpenImageIO:
``read_exr(path) -> {channel name: (H, W) float32 array}`` (rows top-first, as stored).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

_PIXEL_TYPES = {0: ("<u4", 4), 1: ("<f2", 2), 2: ("<f4", 4)}
_LINES_PER_BLOCK = {0: 1, 2: 1, 3: 16}  # NONE, ZIPS, ZIP


def _header(data: bytes, pos: int) -> tuple[dict, int]:
    attrs = {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        pos = end + 1
        end = data.index(b"\0", pos)
        kind = data[pos:end].decode()
        pos = end + 1
        (size,) = struct.unpack_from("<i", data, pos)
        pos += 4
        attrs[name] = (kind, data[pos : pos + size])
        pos += size
    return attrs, pos + 1


def _channels(raw: bytes) -> list[tuple[str, int]]:
    out, pos = [], 0
    while raw[pos] != 0:
        end = raw.index(b"\0", pos)
        name = raw[pos:end].decode()
        (pixel_type,) = struct.unpack_from("<i", raw, end + 1)
        out.append((name, pixel_type))
        pos = end + 1 + 16
    return out


def _unzip(block: bytes) -> bytes:
    """Undo EXR's ZIP coding: zlib, then the byte predictor, then the two-halves interleave."""
    d = np.frombuffer(zlib.decompress(block), np.uint8).astype(np.int64)
    t = (d[0] + np.cumsum(np.concatenate([[0], d[1:] - 128]))) % 256
    half = (len(t) + 1) // 2
    out = np.empty(len(t), np.uint8)
    out[0::2] = t[:half]
    out[1::2] = t[half:]
    return out.tobytes()


def read_exr(path) -> dict[str, np.ndarray]:
    """All channels of a scanline EXR, single- or multi-part: {name: (H, W) float32}.

    Multi-part files (Blender's multilayer EXRs): a channel's name is prefixed by its part's
    ``name`` attribute when it holds no layer prefix itself (``ViewLayer.Depth`` + ``.Z``).
    """
    data = open(path, "rb").read()
    if data[:4] != b"\x76\x2f\x31\x01":
        raise ValueError(f"{path} is not an OpenEXR file")
    (version,) = struct.unpack_from("<i", data, 4)
    multipart = bool(version & 0x1000)
    parts, pos = [], 8
    while True:
        attrs, pos = _header(data, pos)
        parts.append(attrs)
        if not multipart or data[pos] == 0:
            pos += 1 if multipart else 0
            break
    layouts = []
    for attrs in parts:
        compression = attrs["compression"][1][0]
        if compression not in _LINES_PER_BLOCK:
            raise ValueError(f"compression {compression} not supported by this reader")
        x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"][1])
        lines = _LINES_PER_BLOCK[compression]
        n_blocks = -(-(y1 - y0 + 1) // lines)
        offsets = struct.unpack_from(f"<{n_blocks}Q", data, pos)
        pos += 8 * n_blocks
        prefix = attrs["name"][1].decode().rstrip("\0") + "." if "name" in attrs else ""
        channels = [
            (name if "." in name or not prefix else prefix + name, kind)
            for name, kind in _channels(attrs["channels"][1])
        ]
        layouts.append((channels, compression, (x0, y0, x1, y1), lines, offsets))
    images = {}
    for channels, compression, (x0, y0, x1, y1), lines, offsets in layouts:
        width, height = x1 - x0 + 1, y1 - y0 + 1
        for name, _ in channels:
            images[name] = np.zeros((height, width), np.float32)
        for offset in offsets:
            if multipart:
                offset += 4  # the part number
            y, size = struct.unpack_from("<ii", data, offset)
            block = data[offset + 8 : offset + 8 + size]
            rows = min(lines, y1 + 1 - y)
            expected = rows * width * sum(_PIXEL_TYPES[t][1] for _, t in channels)
            raw = block if (compression == 0 or size == expected) else _unzip(block)
            cursor = 0
            for r in range(rows):
                for name, pixel_type in channels:
                    dtype, nbytes = _PIXEL_TYPES[pixel_type]
                    row = np.frombuffer(raw, dtype, count=width, offset=cursor)
                    images[name][y - y0 + r] = row.astype(np.float32)
                    cursor += width * nbytes
    return images
