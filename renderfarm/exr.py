"""EXR frames: float RGBA written atomically with the OpenEXR package, provenance in the header.

Mitsuba's own EXR I/O (mi.Bitmap) hangs when drjit's thread pool has one thread, which is what
each worker uses; the OpenEXR package has no such problem and keeps custom header attributes.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import RenderError
from .atomic import atomic_path


def _header_value(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str)):
        return value
    return str(value)


def write_exr(path: str | os.PathLike[str], rgba: np.ndarray, metadata: dict[str, Any], *, half: bool = False) -> None:
    """Write an (H, W, 4) linear RGBA image to `path` atomically: a finished frame file is
    always complete, and an interrupted write leaves only a temporary file that is removed."""
    import OpenEXR

    data = np.ascontiguousarray(rgba, dtype=np.float16 if half else np.float32)
    if data.ndim != 3 or data.shape[2] != 4:
        raise RenderError(f"expected an (H, W, 4) image, got shape {data.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update({k: _header_value(v) for k, v in metadata.items()})
    with atomic_path(path, ".exr.tmp") as tmp, OpenEXR.File(header, {"RGBA": data}) as f:
        f.write(str(tmp))


def read_exr(path: str | os.PathLike[str]) -> tuple[np.ndarray, dict[str, Any]]:
    """(RGBA float32 image, header) of an EXR written by write_exr."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        header = dict(f.header())
        channels = f.channels()
        if "RGBA" in channels:
            pixels = np.asarray(channels["RGBA"].pixels, dtype=np.float32)
        else:
            names = [c for c in ("R", "G", "B", "A") if c in channels]
            pixels = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in names], axis=-1)
    out = {}
    for k, v in header.items():
        if isinstance(v, np.ndarray) and v.size == 1:
            v = v.item()
        out[k] = v
    return pixels, out
