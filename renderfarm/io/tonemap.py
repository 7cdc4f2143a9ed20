"""Linear HDR frames to display values: exposure, clip, the sRGB curve, 8-bit; and PNG files."""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from .atomic import atomic_path


def to_srgb8(rgb: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """(H, W, 3) linear -> uint8 sRGB, with `exposure` in stops."""
    x = np.clip(np.asarray(rgb, dtype=np.float64) * (2.0 ** exposure), 0.0, 1.0)
    y = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (y * 255.0 + 0.5).astype(np.uint8)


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
