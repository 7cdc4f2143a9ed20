"""The views a frame can be shown through (renderfarm.io.tonemap makes the bytes): their names,
the default of each integrator, and the one an EXR header records. No numpy here: the command
line imports this for its option choices and must start fast."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from renderfarm.errors import RenderError

VIEWS = ("srgb", "booga")
# What a frame without a recorded view was shown with: every frame before views existed.
DEFAULT_VIEW = "srgb"


def view_for(integrator: str) -> str:
    """The view a render gets when none is asked for: the original's for its own shading
    ("whitted"), sRGB for the path tracer."""
    return "booga" if integrator == "whitted" else "srgb"


def check_view(view: str) -> str:
    """`view` if it is one of VIEWS, else a RenderError naming them."""
    if view not in VIEWS:
        raise RenderError(f"unknown view {view!r}; expected one of {', '.join(VIEWS)}")
    return view


def header_view(header: Mapping[str, Any], path: str | os.PathLike[str] = "") -> str:
    """The view an EXR header records (DEFAULT_VIEW when it records none); a RenderError for a
    view this version does not know."""
    view = header.get("view", DEFAULT_VIEW)
    if view not in VIEWS:
        raise RenderError(f"{path}: its header asks for view {view!r}, which this render-anim does not know "
                          f"(it knows {', '.join(VIEWS)}); choose one with --view")
    return str(view)
