"""Reading polygonmapper images into float RGB arrays (values = stored code / max, not linearised).

Mitsuba's own reader handles JPEG, PNG and the rest, but its PPM reader rejects the comment
lines that every XV-written PPM carries (the corpus' `sunniva.ppm`: "read_ppm(): unable to parse
the file header!"), so the Netpbm formats (P2, P3, P5, P6) are read here with numpy.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from .colours import srgb_to_linear

_NETPBM = {b"P2": (1, False), b"P3": (3, False), b"P5": (1, True), b"P6": (3, True)}


def read_netpbm(data: bytes) -> np.ndarray:
    """A PGM/PPM file's pixels as float32 (H, W, 3) in [0, 1]; comments in the header are skipped."""
    magic = data[:2]
    if magic not in _NETPBM:
        raise ValueError("not a PGM/PPM file (expected P2, P3, P5 or P6)")
    channels, binary = _NETPBM[magic]
    fields: list[int] = []
    pos = 2
    while len(fields) < 3:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            end = data.find(b"\n", pos)
            pos = len(data) if end < 0 else end + 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace() and data[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise ValueError("truncated PGM/PPM header")
        fields.append(int(data[start:pos]))
    width, height, maxval = fields
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise ValueError(f"bad PGM/PPM header: {width}x{height}, maxval {maxval}")
    count = width * height * channels
    if binary:
        pos += 1  # exactly one whitespace byte separates the header from the raster
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        raw = np.frombuffer(data, dtype=dtype, count=count, offset=pos)
    else:
        raw = np.array(data[pos:].split()[:count], dtype=np.int64)
        if raw.size < count:
            raise ValueError("truncated PGM/PPM raster")
    pixels = raw.reshape(height, width, channels).astype(np.float32) / np.float32(maxval)
    return np.repeat(pixels, 3, axis=2) if channels == 1 else pixels


def load_rgb(path: str, linear: bool = False) -> np.ndarray:
    """Any image Mitsuba or `read_netpbm` can read, as float32 (H, W, 3) code values in [0, 1]
    (read-only), or with `linear` those codes decoded from sRGB. Decoded once per file version:
    the scene's textures are loaded with every frame's Mitsuba scene, the file need not be read
    each time (an edited file is read again)."""
    stat = os.stat(path)
    return _load_rgb(path, stat.st_mtime_ns, stat.st_size, linear)


@functools.lru_cache(maxsize=32)
def _load_rgb(path: str, mtime_ns: int, size: int, linear: bool) -> np.ndarray:
    image = _decode_rgb(path)
    if linear:
        image = srgb_to_linear(image)
    image.setflags(write=False)
    return image


def _decode_rgb(path: str) -> np.ndarray:
    with open(path, "rb") as f:
        data = f.read()
    if data[:2] in _NETPBM:
        return read_netpbm(data)
    import mitsuba as mi  # the caller has chosen the variant

    bitmap = mi.Bitmap(path)
    arr = np.array(bitmap)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    scale = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(arr.dtype, 1.0)
    arr = arr.astype(np.float32) / np.float32(scale)
    if arr.shape[2] in (1, 2):  # Y or YA
        arr = np.repeat(arr[:, :, :1], 3, axis=2)
    return np.ascontiguousarray(arr[:, :, :3])
