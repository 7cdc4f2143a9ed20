"""BSDL 3D, the scene language of BOOGA (University of Bern, 1996): parser and scene graph."""

from __future__ import annotations

from .errors import (
    BSDLError,
    BSDLIncludeError,
    BSDLLimitError,
    BSDLNameError,
    BSDLPreprocessError,
    BSDLStructureError,
    BSDLSyntaxError,
    BSDLTypeError,
    BSDLUnsupportedError,
    BSDLValueError,
    BSDLWarning,
    Loc,
)
from .nodes import Scene
from .parser import parse

__all__ = [
    "BSDLError", "BSDLIncludeError", "BSDLLimitError", "BSDLNameError", "BSDLPreprocessError",
    "BSDLStructureError", "BSDLSyntaxError", "BSDLTypeError", "BSDLUnsupportedError", "BSDLValueError",
    "BSDLWarning", "Loc", "Scene", "parse",
]  # fmt: skip
