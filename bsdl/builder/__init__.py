"""Builds the scene graph during the LALR parse (a lark Transformer applied inline).

Like the original (objects are made *during* parsing), each specifier is resolved by name when
its head is reduced, its parameters converted against the keyword's signature, its children
applied in source order, and the node made when the specifier is reduced. Problems that the
original reported and skipped become warnings (errors under --strict); fatal ones raise.

Where things live:

    core.py        the Transformer (SceneBuilder), the symbol table, the `builds(...)` registry
                   (BUILDERS) it dispatches keywords on, children and parameter checks, and
                   the FileLoader protocol through which the parser loads `file` proxies
    matrices.py    static transform matrices as tuples (translate, scale, rotate*, matrix)
    transforms.py  the transform keywords
    materials.py   the materials (textures)
    cameras.py     camera and viewings
    lights.py      the lights
    shapes.py      primitives and NURBS
    groups.py      aggregates, proxies (file, url) and the `name` and `precision` children
    animation.py   action and the animation nodes
    buildings.py   the building system's keywords

Each family module registers its builders when imported; this package imports them all.
"""

from __future__ import annotations

from ..keywords import KEYWORDS
from . import animation, buildings, cameras, groups, lights, materials, shapes, transforms  # noqa: F401 - registers
from .core import BUILDERS, FileLoader, SceneBuilder, SymbolTable, builds

missing = [k for k in KEYWORDS if k not in BUILDERS]
assert not missing, missing

__all__ = ["BUILDERS", "FileLoader", "SceneBuilder", "SymbolTable", "builds"]
