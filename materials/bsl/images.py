"""BSL `texturemap` sampling (reference §9.6 step 3 and §9.7) in drjit, with a numpy reference of the same maths.

Images are held bottom row first (BOOGA's j = 0 is the bottom row), RGB interleaved: pixel (i, j) of an image at
texel `offset` of a flat float32 array is at float index 3·(offset + j·width + i). `materials.images.load_rgb`
gives images top row first; flip them (``image[::-1]``) before packing.

The colour is BOOGA's, bit for bit: everything in double, pixel values float32 widened to double, the weight
products formed left to right before they multiply the colour, the terms summed left to right. The sum starts
from the first term rather than from 0 + first term; that can only differ in the sign of a zero result.
"""

from __future__ import annotations

from typing import Any

import drjit as dr
import numpy as np

#: Half-width of the band around a pixel's centre that is sampled without blending (§9.7).
D = 0.01
_LO = 0.5 - D  # fx < _LO: left (fy: below)
_HI = 0.5 + D  # fx > _HI: right (fy: above)


def _smooth(t: Any) -> Any:
    """s(t) = (t·t)·(3 − 2t), in this order (works on numpy and drjit values alike)."""
    return (t * t) * (3.0 - 2.0 * t)


def bsl_texel(m: Any, texels: Any, offset: Any, width: Any, height: Any, x: Any, y: Any) -> Any:
    """The colour BSL's `texturemap` samples at (x, y) of one image, per lane, as `m.Array3f64`.

    `m` is a drjit array namespace (e.g. ``drjit.llvm.ad``); `texels` an `m.Float` of bottom-row-first RGB images
    (module docstring); `offset` the image's first texel, `width`/`height` its resolution X×Y (Python ints or
    per-lane arrays); `x`, `y` `m.Float64` with 0 ≤ x < X, 0 ≤ y < Y (see `texturemap_xy`).
    """
    i32, u32, f64 = m.Int32, m.UInt32, m.Float64
    big_x, big_y = i32(width), i32(height)
    x, y = f64(x), f64(y)
    tx, ty = dr.trunc(x), dr.trunc(y)
    fx, fy = x - tx, y - ty  # frac; x, y >= 0 so trunc is floor
    i, j = i32(tx), i32(ty)
    wx, wy = _smooth(dr.abs(0.5 - fx)), _smooth(dr.abs(0.5 - fy))
    left, right = fx < _LO, fx > _HI
    below, above = fy < _LO, fy > _HI
    x_mid = ~(left | right)
    y_mid = ~(below | above)
    ip = dr.select(left, dr.maximum(i - 1, 0), dr.select(right, dr.minimum(i + 1, big_x - 1), i))
    # The quirk: with fx middle and fy below BOOGA takes max(0, Y-1, j-1) = Y-1 (a three-argument maximum).
    jp = dr.select(below, dr.select(x_mid, big_y - 1, dr.maximum(j - 1, 0)),
                   dr.select(above, dr.minimum(j + 1, big_y - 1), j))
    base = u32(offset)

    def pixel(ii: Any, jj: Any) -> Any:
        index = (base + u32(jj) * u32(big_x) + u32(ii)) * 3
        return m.Array3f64(*(f64(dr.gather(m.Float, texels, index + c)) for c in range(3)))

    p00, p01, p10, p11 = pixel(i, j), pixel(i, jp), pixel(ip, j), pixel(ip, jp)
    one_wx, one_wy = 1.0 - wx, 1.0 - wy
    both = ((one_wy * one_wx) * p00 + (wy * one_wx) * p01) + ((one_wy * wx) * p10) + (wy * wx) * p11
    only_x = one_wx * p00 + wx * p10
    only_y = one_wy * p00 + wy * p01
    return dr.select(~x_mid & ~y_mid, both, dr.select(~x_mid, only_x, dr.select(~y_mid, only_y, p00)))


def bsl_texel_np(image_bottom_first: np.ndarray, x: Any, y: Any) -> np.ndarray:
    """numpy reference of `bsl_texel`: `image_bottom_first` is (Y, X, 3) float32 with row 0 the bottom row; x, y
    scalars or arrays (0 ≤ x < X, 0 ≤ y < Y). Returns float64 (..., 3) (shape of x, y broadcast, then 3)."""
    image = np.asarray(image_bottom_first, dtype=np.float32)
    big_y, big_x = image.shape[:2]
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    tx, ty = np.trunc(x), np.trunc(y)
    fx, fy = x - tx, y - ty
    i, j = tx.astype(np.int64), ty.astype(np.int64)
    wx, wy = _smooth(np.abs(0.5 - fx)), _smooth(np.abs(0.5 - fy))
    left, right = fx < _LO, fx > _HI
    below, above = fy < _LO, fy > _HI
    x_mid = ~(left | right)
    y_mid = ~(below | above)
    ip = np.where(left, np.maximum(i - 1, 0), np.where(right, np.minimum(i + 1, big_x - 1), i))
    jp = np.where(below, np.where(x_mid, big_y - 1, np.maximum(j - 1, 0)),
                  np.where(above, np.minimum(j + 1, big_y - 1), j))

    def pixel(ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
        return image[jj, ii].astype(np.float64)

    p00, p01, p10, p11 = pixel(i, j), pixel(i, jp), pixel(ip, j), pixel(ip, jp)
    wx, wy = wx[..., None], wy[..., None]
    one_wx, one_wy = 1.0 - wx, 1.0 - wy
    both = ((one_wy * one_wx) * p00 + (wy * one_wx) * p01) + ((one_wy * wx) * p10) + (wy * wx) * p11
    only_x = one_wx * p00 + wx * p10
    only_y = one_wy * p00 + wy * p01
    x_mid, y_mid = x_mid[..., None], y_mid[..., None]
    return np.where(~x_mid & ~y_mid, both, np.where(~x_mid, only_x, np.where(~y_mid, only_y, p00)))


def _fmod_nonneg(m: Any, a: Any, b: Any) -> Any:
    """C `fmod(a, b)` for a ≥ 0, b > 0 (an integer resolution), exactly: a − n·b with one rounding (an FMA) is the
    exact remainder (it is a multiple of a's ulp below b), and a one-step fix-up covers n off by one."""
    n = dr.trunc(a / b)
    r = dr.fma(-n, b, a)
    r = dr.select(r < 0.0, r + b, r)
    return dr.select(r >= b, r - b, r)


def texturemap_xy(m: Any, u: Any, v: Any, width: Any, height: Any) -> tuple[Any, Any]:
    """(x, y) = (fmod(u·X, X), fmod(v·Y, Y)) in `m.Float64`, for u, v ≥ 0 (§9.6 `texturemap` step 3)."""
    f64 = m.Float64
    big_x, big_y = f64(width), f64(height)
    return _fmod_nonneg(m, f64(u) * big_x, big_x), _fmod_nonneg(m, f64(v) * big_y, big_y)


def texturemap_xy_np(u: Any, v: Any, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """numpy reference of `texturemap_xy` (C `fmod` is numpy's)."""
    u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
    return np.fmod(u * width, float(width)), np.fmod(v * height, float(height))
