"""Reading images (polygonmapper, BSL `texturemap`) into float RGB arrays: code value / maxval, not linearised.

Every standard format (PPM/PGM/PBM with XV comment lines, JPEG, PNG, GIF, TIFF, ...) is decoded by Pillow, the
maintained image library the BSL reference asks for (§9.7). A pixel's value is BOOGA's f32(f32(1/maxval)·b): the
division is done once in float32, the product rounded to float32 (maxval = 255 for 8-bit images, 65535 for 16-bit
ones, the header's maxval for Netpbm). BOOGA's own float format `.pixi` is not known to Pillow and is read here
(`read_pixi`); its values are not rescaled.

Pillow limitations worked around:
- Netpbm files whose maxval is not 255 (or 65535 for greys) are rescaled by Pillow to 0..255 (0..65535) with
  rounding; that map is one-to-one, so it is undone with a lookup table built by Pillow itself, and the codes are
  then divided by the file's maxval as BOOGA does.
- Pillow has no 16-bit-per-channel colour mode: a raw 16-bit colour PPM (P6) is read from the raster offset Pillow
  parsed; 16-bit colour in other formats (PNG, TIFF, plain P3) comes back from Pillow as 8 bits (the high byte)
  and is used as such (nothing in the corpus has it).
"""

from __future__ import annotations

import functools
import io
import os
import warnings

import numpy as np

from .colours import srgb_to_linear

PIXI_MAGIC = b"BOOGA Pixmap Format"
#: BOOGA's AbstractPixmap::MAX_CHANNELS (6 system channels + 32 user channels): valid channel numbers are 0..37.
PIXI_MAX_CHANNELS = 38


def load_rgb(path: str, linear: bool = False) -> np.ndarray:
    """Any image Pillow or `read_pixi` can read, as float32 (H, W, 3) code values (read-only), top row first as
    the file stores it, or with `linear` those codes decoded from sRGB. Greyscale, palette and alpha images become
    RGB (alpha is dropped). Decoded once per file version: the scene's textures are loaded with every frame's
    Mitsuba scene, the file need not be read each time (an edited file is read again).

    Raises OSError for a missing/unreadable file, ValueError (naming the file) for one that is not a readable image.
    """
    stat = os.stat(path)
    return _load_rgb(path, stat.st_mtime_ns, stat.st_size, linear)


@functools.lru_cache(maxsize=32)
def _load_rgb(path: str, mtime_ns: int, size: int, linear: bool) -> np.ndarray:
    image = decode_rgb(path)
    if linear:
        image = srgb_to_linear(image)
    image.setflags(write=False)
    return image


def decode_rgb(path: str) -> np.ndarray:
    """The image at `path` as a fresh float32 (H, W, 3) array, top row first (no cache, no sRGB decoding)."""
    with open(path, "rb") as f:
        data = f.read()
    if data.startswith(PIXI_MAGIC):
        # Stored bottom row first (BOOGA's j = 0 is the bottom row); flipped to match the other formats.
        return np.ascontiguousarray(read_pixi(data, name=path)[::-1])
    return decode_with_pillow(data, name=path)


def decode_with_pillow(data: bytes, name: str = "<image>") -> np.ndarray:
    """An encoded image (any format Pillow reads) as float32 (H, W, 3) code / maxval, top row first.

    Raises ValueError naming `name` when Pillow cannot identify or decode it.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            # Pillow warns about e.g. palette transparency; those images are still read correctly here.
            warnings.simplefilter("ignore")
            with Image.open(io.BytesIO(data)) as im:
                return _pixels(im, data)
    except UnidentifiedImageError:
        raise ValueError(f"{name}: not an image format that can be read (Pillow cannot identify it)") from None
    except (OSError, SyntaxError, ValueError, EOFError, Image.DecompressionBombError) as err:
        # Truncated or corrupt data: Pillow raises OSError/SyntaxError/ValueError/EOFError depending on the format.
        raise ValueError(f"{name}: corrupt or unsupported image: {err}") from None


def _scale(codes: np.ndarray, maxval: int) -> np.ndarray:
    """BOOGA's f32(f32(1/maxval)·b): one float32 division, then a float32 product."""
    return np.float32(1.0) / np.float32(maxval) * codes.astype(np.float32)


def _rgb(pixels: np.ndarray) -> np.ndarray:
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.shape[2] < 3:  # grey (or grey + alpha)
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    return np.ascontiguousarray(pixels[:, :, :3], dtype=np.float32)


def _pixels(im, data: bytes) -> np.ndarray:
    if im.format == "PPM":
        return _netpbm_pixels(im, data)
    mode = im.mode
    if mode == "F":  # float images (e.g. some TIFFs): values are used as they are
        return _rgb(np.asarray(im, dtype=np.float32))
    if mode.startswith("I;16") or mode == "I":
        # 16-bit greys (PNG, TIFF); Pillow has no 16-bit colour mode, so "I" here is a grey too.
        return _rgb(_scale(np.asarray(im).astype(np.int64), 65535))
    if mode == "P":
        im = im.convert("RGBA")  # RGBA, not RGB: Pillow warns (and may mis-handle) palette transparency otherwise
    elif mode not in ("L", "LA", "RGB", "RGBA"):
        im = im.convert("RGB")  # 1, CMYK, YCbCr, LAB, HSV, PA, La, RGBa, ...
    return _rgb(_scale(np.asarray(im), 255))


def _netpbm_pixels(im, data: bytes) -> np.ndarray:
    """PBM/PGM/PPM/PFM through Pillow, with the codes divided by the header's own maxval."""
    mode = im.mode
    if mode == "F":  # PFM: floats, not rescaled
        return _rgb(np.asarray(im, dtype=np.float32))
    if mode == "1":  # PBM: 0 or 1 per pixel (1 = black), Pillow gives 0 (black) / 255 (white)
        return _rgb(_scale(np.asarray(im.convert("L")), 255))
    tile = im.tile[0]
    args = tile.args
    if isinstance(args, tuple):  # Pillow's "ppm"/"ppm_plain" decoders carry (rawmode, maxval)
        maxval = int(args[-1])
    else:  # the "raw" decoder: maxval is exactly 255, or 65535 for greys ("I;16B")
        maxval = 65535 if args == "I;16B" else 255
    if mode == "RGB" and maxval > 255:
        if tile.codec_name == "ppm":  # raw P6 with 2-byte samples; Pillow would keep only 8 bits of them
            width, height = im.size
            count = width * height * 3
            if len(data) < tile.offset + 2 * count:
                raise ValueError(f"truncated PPM raster ({len(data) - tile.offset} bytes, need {2 * count})")
            codes = np.frombuffer(data, dtype=">u2", count=count, offset=tile.offset).reshape(height, width, 3)
            return _rgb(_scale(np.minimum(codes, maxval), maxval))
        # Plain P3 with maxval > 255: Pillow's 8-bit rounding is what there is (see the module docstring).
        return _rgb(_scale(np.asarray(im), 255))
    out_max = 65535 if mode == "I" else 255
    values = np.asarray(im).astype(np.int64)
    if maxval != out_max:
        values = _pillow_inverse(maxval, out_max)[values]
    return _rgb(_scale(values, maxval))


@functools.lru_cache(maxsize=16)
def _pillow_inverse(maxval: int, out_max: int) -> np.ndarray:
    """Pillow's rescaled sample (0..out_max) -> the file's code (0..maxval), learnt by decoding every code through
    Pillow itself, so it follows Pillow's rounding whatever it is."""
    from PIL import Image

    codes = np.arange(maxval + 1)
    raster = codes.astype(">u2" if maxval > 255 else np.uint8).tobytes()
    probe = b"P5\n%d 1\n%d\n" % (maxval + 1, maxval) + raster
    with Image.open(io.BytesIO(probe)) as im:
        rescaled = np.asarray(im).astype(np.int64).reshape(-1)
    if np.unique(rescaled).size != codes.size:
        raise ValueError(f"cannot recover the codes of maxval {maxval} from Pillow's {out_max}-level samples")
    # Samples no code maps to do not come out of Pillow; maxval keeps the table total.
    inverse = np.full(out_max + 1, maxval, dtype=np.int64)
    inverse[rescaled] = codes
    return inverse


def read_pixi(data: bytes, name: str = "<pixi>") -> np.ndarray:
    """BOOGA's `.pixi` pixmap as float32 (resY, resX, 3), **bottom row first** (row j of the result is BOOGA's
    row j, pixel index i + j·resX), values as stored (not rescaled by the header's min/max).

    Header: a line `BOOGA Pixmap Format`, `#` comment lines, `resX resY`, `min max`, then a line of channel numbers.
    Layout (from BOOGA's AbstractPixmap::save/load): resX·resY RGB triples of 32-bit floats, interleaved per pixel,
    always present; then one planar block of resX·resY floats for each channel number on the channel line (alpha,
    depth, user channels; usually the line is empty). Those extra channels are checked for presence and ignored.
    Floats are read big-endian (the reference's recommended deviation: the shipped files are big-endian).

    Raises ValueError naming `name` for a malformed header or short data.
    """
    def bad(why: str) -> ValueError:
        return ValueError(f"{name}: not a valid BOOGA pixmap (.pixi): {why}")

    def line_at(pos: int) -> tuple[bytes, int]:
        end = data.find(b"\n", pos)
        if end < 0:
            raise bad("header ends before the channel line")
        return data[pos:end].rstrip(b"\r"), end + 1

    magic, pos = line_at(0)
    if magic != PIXI_MAGIC:
        raise bad(f"first line is {magic[:40]!r}, expected {PIXI_MAGIC.decode()!r}")
    line, pos = line_at(pos)
    while line.startswith(b"#"):
        line, pos = line_at(pos)
    try:
        res_x, res_y = (int(t) for t in line.split())
    except ValueError:
        raise bad(f"resolution line {line[:40]!r} is not 'resX resY'") from None
    if res_x <= 0 or res_y <= 0:
        raise bad(f"resolution {res_x} x {res_y}")
    line, pos = line_at(pos)
    try:
        _lo, _hi = (float(t) for t in line.split())  # the range; values are not rescaled by it
    except ValueError:
        raise bad(f"range line {line[:40]!r} is not 'min max'") from None
    line, pos = line_at(pos)
    try:
        channels = [int(t) for t in line.split()]
    except ValueError:
        raise bad(f"channel line {line[:40]!r} is not a list of channel numbers") from None
    if any(not 0 <= c < PIXI_MAX_CHANNELS for c in channels):
        raise bad(f"channel numbers {channels} outside 0..{PIXI_MAX_CHANNELS - 1}")
    size = res_x * res_y
    need = 4 * size * (3 + len(set(channels)))
    if len(data) - pos < need:
        raise bad(f"{len(data) - pos} bytes of pixel data, {res_x} x {res_y} with channels {channels} needs {need}")
    rgb = np.frombuffer(data, dtype=">f4", count=3 * size, offset=pos)
    return rgb.astype(np.float32).reshape(res_y, res_x, 3)
