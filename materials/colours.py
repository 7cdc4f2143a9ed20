"""The sRGB transfer curve, for colours given as sRGB-encoded values (what a colour picker shows)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def srgb_to_linear(values: ArrayLike) -> np.ndarray:
    """sRGB-encoded values -> linear values (IEC 61966-2-1), elementwise, float64 (float32 in,
    float32 out). Values above 1 follow the power segment on (emission brighter than white stays
    brighter); values below 0 the linear one."""
    x = np.asarray(values)
    x = x if x.dtype in (np.float32, np.float64) else x.astype(np.float64)
    # np.maximum keeps the power's base non-negative on the branch np.where discards.
    return np.where(x <= 0.04045, x / 12.92, ((np.maximum(x, 0.04045) + 0.055) / 1.055) ** 2.4).astype(x.dtype)


def linear_colour(color: ArrayLike, srgb: bool) -> list[float]:
    """A BSDL colour as the renderer's linear value: decoded from sRGB when `srgb` (the path
    tracer's treatment of the scene's colours), else as written."""
    return [float(c) for c in (srgb_to_linear(np.asarray(color, dtype=float)) if srgb else np.asarray(color, dtype=float))]
