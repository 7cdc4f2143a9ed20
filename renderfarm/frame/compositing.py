"""The camera background over a rendered film: BOOGA's background is only what camera rays that
miss show (it lights nothing, is never reflected), so frames are rendered with alpha and the flat
colour is composited over the uncovered part afterwards (materials' contract)."""

from __future__ import annotations

import numpy as np


def composite_background(image: np.ndarray, background: tuple[float, float, float]) -> None:
    """In place: add (1 - alpha) * background to the colour of an (H, W, 4) RGBA image."""
    transparency = 1.0 - image[..., 3]
    for channel in range(3):  # per channel: no (H, W, 3) temporary
        image[..., channel] += transparency * np.float32(background[channel])
