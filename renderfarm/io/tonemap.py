"""Linear HDR frames to display values (the *view*), 8-bit; and PNG files.

Two views, as `--view` names them:

    srgb   exposure, clip to [0, 1], the sRGB transfer curve, round to 8 bits: what a physically
           based render (the path tracer's, in linear units) needs to look right on a screen.
    booga  the original raytracer's output (booga-shading.md section 9): clip to [0, 1] and
           byte = trunc(f32(255 c) + 0.5), no curve. Its authors chose their colours on screens
           that showed these bytes as they are, so a scene shaded the original's way shows the
           author's colours only through this view; through the sRGB curve they look washed out.

A frame's EXR records the view it was rendered for (header attribute "view", written by
renderfarm.frame.render); the movie and the stills use it unless told otherwise. The names live
in renderfarm.io.views, which the command line imports without numpy.
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from .atomic import atomic_path
from .views import DEFAULT_VIEW, check_view


def to_display8(rgb: np.ndarray, view: str = DEFAULT_VIEW, exposure: float = 0.0) -> np.ndarray:
    """(H, W, 3) linear -> uint8 display values through `view`, with `exposure` in stops.
    NaN shows black and +inf white, whatever the view (a stray firefly must not become an
    arbitrary byte)."""
    check_view(view)
    if view == "booga":
        # The original's arithmetic exactly: float32 colour, clamp, the product in float and the
        # + 0.5 in double, truncated (round half up).
        x = np.asarray(rgb, dtype=np.float32)
        if exposure:
            x = x * np.float32(2.0 ** exposure)
        c = np.clip(np.nan_to_num(x, nan=0.0), np.float32(0.0), np.float32(1.0))
        return np.trunc((np.float32(255.0) * c).astype(np.float64) + 0.5).astype(np.uint8)
    x = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64) * (2.0 ** exposure), nan=0.0), 0.0, 1.0)
    y = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (y * 255.0 + 0.5).astype(np.uint8)


def to_srgb8(rgb: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """(H, W, 3) linear -> uint8 sRGB, with `exposure` in stops (the srgb view)."""
    return to_display8(rgb, "srgb", exposure)


def shrink(image: np.ndarray, max_size: int) -> np.ndarray:
    """An (H, W, C) linear image made to fit `max_size` pixels on its longer side by averaging
    k x k blocks (k the smallest whole factor that fits; a ragged last row or column averages
    what it has). Averaged in linear light, before the view, as a camera with bigger pixels
    would; an image that fits already is returned as it is."""
    height, width = image.shape[:2]
    k = -(-max(height, width) // max(1, int(max_size)))
    if k <= 1:
        return image
    data = np.asarray(image, dtype=np.float64)
    h, w = -(-height // k), -(-width // k)
    pad = np.zeros((h * k, w * k, data.shape[2]))
    weight = np.zeros((h * k, w * k, 1))
    pad[:height, :width] = data
    weight[:height, :width] = 1.0
    sums = pad.reshape(h, k, w, k, -1).sum(axis=(1, 3))
    counts = weight.reshape(h, k, w, k, 1).sum(axis=(1, 3))
    return (sums / counts).astype(np.float32)


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG, atomically (zlib only, no imaging library)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    height, width, _ = image.shape
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    with atomic_path(path, ".png.tmp") as tmp:
        tmp.write_bytes(png)
