"""BOOGA's hierarchical bounding boxes (what face items cut as object holes and what a snatch
aims its ray with): a primitive's box of its own geometry, groups the union of their children,
each level pushed through its own transform and re-boxed; flat extents widened by ±EPS."""

from __future__ import annotations

import math

from .. import nodes as n
from ..pose import primitive_box
from .geometry import EPS, Vec, equal, from_mat4, transform_point

Box = tuple[Vec, Vec] | None  # None: empty


def _widen(lo: Vec, hi: Vec) -> tuple[Vec, Vec]:
    lo2, hi2 = list(lo), list(hi)
    for a in range(3):
        if equal(lo2[a], hi2[a]):
            lo2[a] -= EPS
            hi2[a] += EPS
    return (lo2[0], lo2[1], lo2[2]), (hi2[0], hi2[1], hi2[2])


def _points(points: list[Vec]) -> Box:
    """The box of points, flat extents widened."""
    if not points:
        return None
    lo = tuple(min(p[a] for p in points) for a in range(3))
    hi = tuple(max(p[a] for p in points) for a in range(3))
    return _widen(lo, hi)  # type: ignore[arg-type]


def union(a: Box, b: Box) -> Box:
    """The box around two boxes (either may be empty)."""
    if a is None:
        return b
    if b is None:
        return a
    return (tuple(min(x, y) for x, y in zip(a[0], b[0], strict=True)),  # type: ignore[return-value]
            tuple(max(x, y) for x, y in zip(a[1], b[1], strict=True)))


def _own_box(node: n.Object) -> Box:
    """The box of a primitive's own geometry in its own coordinates."""
    if isinstance(node, n.NullObject):
        return None
    if isinstance(node, (n.Polygon, n.PolyExtrude)):
        pts = list(node.vertices) + [p for h in node.holes for p in h]
        if isinstance(node, n.PolyExtrude):
            pts += [(p[0], p[1], p[2] + node.height) for p in pts]
        return _points(pts)
    if isinstance(node, n.Triangle):
        return _points(list(node.vertices))
    # Other primitives: the project's local boxes (BOOGA's for boxes and spheres; conservative
    # for round ones, which face items and roofs do not use in the corpus).
    lo, hi = primitive_box(node)
    if not all(math.isfinite(x) for x in lo):
        return None
    return _widen((float(lo[0]), float(lo[1]), float(lo[2])), (float(hi[0]), float(hi[1]), float(hi[2])))


def booga_box(node: n.Object) -> Box:
    """The box of `node` in its parent's coordinates (its own transform included)."""
    if isinstance(node, n.Primitive):
        inner = _own_box(node)
    else:
        inner = None
        for child in node.children:
            inner = union(inner, booga_box(child))
    if inner is None:
        return None
    if node.transform == n.IDENTITY:
        return inner
    m = from_mat4(node.transform)
    lo, hi = inner
    corners = [transform_point((x, y, z), m) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return _points(corners)
