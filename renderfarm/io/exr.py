"""EXR frames: float RGBA written atomically with the OpenEXR package, provenance in the header.

Mitsuba's own EXR I/O (mi.Bitmap) hangs when drjit's thread pool has one thread, which is what
each worker uses; the OpenEXR package has no such problem and keeps custom header attributes.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

import numpy as np

from renderfarm.errors import RenderError

from .atomic import atomic_path


def _header_value(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str)):
        return value
    return str(value)


# Channel letters of the extra layers a denoised frame keeps (EXR layer "raw" holds raw.R, raw.G,
# raw.B, raw.A): the undenoised frame and the denoiser's auxiliary images, so nothing is lost and a
# frame can be re-denoised later.
LAYER_CHANNELS = {"raw": "RGBA", "albedo": "RGB", "normal": "XYZ"}


def _layer_channels(name: str, count: int) -> str:
    letters = LAYER_CHANNELS.get(name, "RGBA"[:count])
    if len(letters) != count:
        raise RenderError(f"layer {name!r} needs {len(letters)} channels ({letters}), got {count}")
    return letters


def write_exr(path: str | os.PathLike[str], rgba: np.ndarray, metadata: dict[str, Any], *, half: bool = False,
              layers: dict[str, np.ndarray] | None = None) -> None:
    """Write an (H, W, 4) linear RGBA image to `path` atomically: a finished frame file is
    always complete, and an interrupted write leaves only a temporary file that is removed.
    `layers` adds named (H, W, C) images as EXR layers (`name.R`, ... see LAYER_CHANNELS)."""
    import OpenEXR

    dtype = np.float16 if half else np.float32
    data = np.ascontiguousarray(rgba, dtype=dtype)
    if data.ndim != 3 or data.shape[2] != 4:
        raise RenderError(f"expected an (H, W, 4) image, got shape {data.shape}")
    channels: dict[str, np.ndarray] = {"RGBA": data}
    for name, image in (layers or {}).items():
        if image.shape[:2] != data.shape[:2]:
            raise RenderError(f"layer {name!r} is {image.shape[:2]}, the image {data.shape[:2]}")
        for i, letter in enumerate(_layer_channels(name, image.shape[2])):
            # One contiguous plane per channel: the OpenEXR package misreads strided views.
            channels[f"{name}.{letter}"] = np.ascontiguousarray(image[..., i], dtype=dtype)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update({k: _header_value(v) for k, v in metadata.items()})
    with atomic_path(path, ".exr.tmp") as tmp, OpenEXR.File(header, channels) as f:
        try:
            f.write(str(tmp))
        except RuntimeError as exc:
            # While the partial file is still there: the folder's free space is what it ran out of.
            error = _write_os_error(exc, path, Path(tmp).parent)
            if error is None:
                raise
            raise error from exc


# The OS errors a failed write is recognised as (first match wins). The OpenEXR package raises
# RuntimeError('Failed to write pixel data to image file "...". No space left on device.'): the
# OS's words (strerror) but no errno, so the farm (farm.worker.stops_the_run), which stops a run
# on a full or read-only disk instead of failing every later frame, would not know it.
_WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG, errno.EACCES, errno.EIO)


def _write_os_error(exc: RuntimeError, path: str | os.PathLike[str], folder: Path) -> OSError | None:
    """The OSError (errno set, naming the frame's file) that the OpenEXR package's RuntimeError
    `exc` stands for: by the OS's words in its message, else by the file system of `folder`
    (read-only, or not a free block left); None when it is not the disk's fault."""
    message = str(exc)
    for code in _WRITE_ERRNOS:
        if os.strerror(code) in message:
            return OSError(code, os.strerror(code), str(path))
    try:
        fs = os.statvfs(folder)
    except OSError:
        return None
    if fs.f_flag & os.ST_RDONLY:
        code = errno.EROFS
    elif fs.f_bavail == 0 or fs.f_favail == 0:
        code = errno.ENOSPC
    else:
        return None
    return OSError(code, os.strerror(code), str(path))


def read_exr(path: str | os.PathLike[str], layer: str | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """(float32 image, header) of an EXR written by write_exr: the RGBA image, or with `layer`
    that layer's channels (H, W, C) in LAYER_CHANNELS order."""
    images, header = read_exr_layers(path, [layer])
    return images[0], header


def read_exr_header(path: str | os.PathLike[str]) -> tuple[tuple[int, int], dict[str, Any]]:
    """((width, height), header) of an EXR, reading the header alone (no pixels: a movie checks
    sizes and views before it encodes, the viewer shows provenance), its values as read_exr gives them."""
    import OpenEXR

    with OpenEXR.File(str(path), header_only=True) as f:
        header = _plain_header(f.header())  # a copy: the file's own lives only as long as the file is open
    lo, hi = header["dataWindow"]
    return (int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)), header


def _plain_header(header: Any) -> dict[str, Any]:
    """The header as a dict, one-element arrays as plain numbers."""
    out = {}
    for k, v in dict(header).items():
        if isinstance(v, np.ndarray) and v.size == 1:
            v = v.item()
        out[k] = v
    return out


def read_exr_layers(path: str | os.PathLike[str], layers: list[str | None]) -> tuple[list[np.ndarray], dict[str, Any]]:
    """Several images of one EXR from a single read (None: the RGBA image), and the header."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = f.channels()
        images = []
        for layer in layers:
            if layer is None:
                names = [c for c in ("R", "G", "B", "A") if c in channels]
            else:
                present = sorted(c.split(".", 1)[1] for c in channels if c.startswith(f"{layer}."))
                if not present:
                    raise RenderError(f"{path}: no layer {layer!r} (has {', '.join(exr_layers(channels)) or 'none'})")
                order = LAYER_CHANNELS.get(layer, "RGBA")
                names = [f"{layer}.{c}" for c in sorted(present, key=lambda c: order.find(c) % 99)]
            images.append(np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in names], axis=-1))
    return images, _plain_header(header)


# Header attributes the EXR writer sets itself (not carried over when a file is rewritten).
_OWN_ATTRIBUTES = {"channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
                   "screenWindowCenter", "screenWindowWidth", "type"}


def metadata_of(header: dict[str, Any]) -> dict[str, Any]:
    """The attributes of a read header that write_exr would write again (ours, not the format's)."""
    return {k: v for k, v in header.items() if isinstance(v, (int, float, str)) and k not in _OWN_ATTRIBUTES}


def background_of(header: dict[str, Any], path: str | os.PathLike[str] = "") -> tuple[float, float, float]:
    """The background a frame's header records: the linear colour render_frame composited."""
    try:
        r, g, b = (float(c) for c in str(header["background"]).split())
    except (KeyError, ValueError):
        raise RenderError(f"{path}: no background colour in its header; render it again") from None
    return r, g, b


def exr_layers(channels: Any) -> list[str]:
    """The layer names among EXR channel names (those with a dot), e.g. ['albedo', 'normal', 'raw']."""
    return sorted({c.split(".", 1)[0] for c in channels if "." in c})
