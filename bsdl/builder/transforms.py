"""Builders of the transform keywords: translate, scale, rotate, rotateX/Y/Z, matrix, transform.

Each makes a "transform" item that its parent composes in source order (the matrices are in
matrices.py).
"""

from __future__ import annotations

from ..errors import BSDLValueError
from ..keywords import KeywordSpec
from .core import Head, Item, SceneBuilder, _Children, _param_loc, _Rejected, builds
from .matrices import from_rows, rotation, rotation_x, rotation_y_booga, rotation_z, scaling, translation


@builds("translate", "scale", "rotate", "rotateX", "rotateY", "rotateZ", "matrix", "transform")
def _transform(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    name = spec.name
    if name == "translate":
        m = translation(p[0])
    elif name == "scale":
        if any(abs(x) < 1e-12 for x in p[0]):
            b.warn("scale with a zero component makes the object flat (singular transform)", head.where, BSDLValueError)
        m = scaling(p[0])
    elif name == "rotate":
        r = rotation(p[0], p[1])
        if r is None:
            raise _Rejected("specifier rotate: zero rotation axis", _param_loc(head, 1))
        m = r
    elif name == "rotateX":
        m = rotation_x(p[0])
    elif name == "rotateY":
        m = rotation_y_booga(p[0])
    elif name == "rotateZ":
        m = rotation_z(p[0])
    elif name == "matrix":
        r = from_rows(p[0])
        if r is None:
            raise _Rejected("specifier matrix: singular transformation matrix", head.where)
        m = r
    else:
        m = state.transform
    return Item("transform", m, head.written, head.loc)
