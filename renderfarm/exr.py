"""EXR frames: float RGBA written atomically with the OpenEXR package, provenance in the header.

Mitsuba's own EXR I/O (mi.Bitmap) hangs when drjit's thread pool has one thread, which is what
each worker uses; the OpenEXR package has no such problem and keeps custom header attributes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from . import RenderError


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

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.ascontiguousarray(rgba, dtype=np.float16 if half else np.float32)
    if data.ndim != 3 or data.shape[2] != 4:
        raise RenderError(f"expected an (H, W, 4) image, got shape {data.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update({k: _header_value(v) for k, v in metadata.items()})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".exr.tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a frame is an ordinary output file
    try:
        with OpenEXR.File(header, {"RGBA": data}) as f:
            f.write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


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
