"""EXR frames to PNG stills and thumbnails, through the view each frame records (or one given).

A still is the frame as the movie shows it, without the movie's lossy compression: 8-bit bytes
exactly as the view makes them (renderfarm.io.tonemap). A thumbnail is a still shrunk to fit a
size, averaged in linear light before the view.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from renderfarm.errors import RenderError

from .exr import read_exr
from .tonemap import shrink, to_display8, write_png
from .views import check_view, header_view


@dataclass
class StillsReport:
    """What was written: the PNG files, in the order given, and how many used each view."""

    paths: list[Path] = field(default_factory=list)
    views: Counter[str] = field(default_factory=Counter)

    def summary(self) -> str:
        """What `render-anim stills` says: "4 still(s) in j1-stills, view srgb", or with frames
        seen through several views "4 still(s) in j1-stills, views: 3 srgb, 1 booga"."""
        if not self.paths:
            return "no stills written"
        where = f"{len(self.paths)} still(s) in {self.paths[0].parent}"
        if len(self.views) == 1:
            return f"{where}, view {next(iter(self.views))}"
        return f"{where}, views: " + ", ".join(f"{n} {v}" for v, n in self.views.most_common())


def write_still(exr_path: str | os.PathLike[str], png_path: str | os.PathLike[str], *, view: str | None = None,
                exposure: float = 0.0, max_size: int | None = None) -> str:
    """Write the EXR frame `exr_path` as the PNG `png_path` (atomically), through `view` (None:
    the one its header records), `max_size` pixels on its longer side at most (a thumbnail);
    returns the view used."""
    pixels, used = still_image(exr_path, view=view, exposure=exposure, max_size=max_size)
    write_png(png_path, pixels)
    return used


def still_image(exr_path: str | os.PathLike[str], *, view: str | None = None, exposure: float = 0.0,
                max_size: int | None = None) -> tuple[np.ndarray, str]:
    """(8-bit RGB pixels, the view used) of the EXR frame `exr_path` as a still shows it (see
    write_still): what stills, thumbnails and the viewer's frames are made of."""
    if view is not None:
        check_view(view)
    try:
        rgba, header = read_exr(exr_path)
    except Exception as exc:  # OpenEXR fails in many ways (missing, truncated, not an EXR)
        raise RenderError(f"cannot read {exr_path}: {exc}") from None
    used = view or header_view(header, exr_path)
    rgb = rgba[..., :3] if max_size is None else shrink(rgba[..., :3], max_size)
    return to_display8(rgb, used, exposure), used


def write_stills(pairs: Sequence[tuple[str | os.PathLike[str], str | os.PathLike[str]]], *, view: str | None = None,
                 exposure: float = 0.0, max_size: int | None = None) -> StillsReport:
    """write_still for each (EXR, PNG) pair; each frame through its own recorded view unless
    `view` is given (a still is a picture on its own, unlike a movie's frames)."""
    report = StillsReport()
    for exr_path, png_path in pairs:
        used = write_still(exr_path, png_path, view=view, exposure=exposure, max_size=max_size)
        report.paths.append(Path(png_path))
        report.views[used] += 1
    return report
