"""Polygon triangulation as BOOGA's Geometry3D::createPolygonTriangulation does it: project the
loops onto their plane, hand them to J. R. Shewchuk's Triangle (switches `pzQ`), and keep its
triangles in its order and vertex rotation (roofpoint's post-processing depends on both)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import triangle

from .geometry import EPS2, Loop, Vec, Warn, add, area, equal, length, mul, normal, sub, transform_point, unit


def _rotation(n: Vec) -> list[list[float]]:
    """TransMatrix3D::makeRotate about w = n × z by the angle between n and +z (takes n to +z)."""
    w = (n[1], -n[0], 0.0)
    w = (1.0, 0.0, 0.0) if equal(length(w), 0) else unit(w)
    c = n[2]
    s = math.sin(math.acos(max(-1.0, min(1.0, c))))
    n1, n2, n3 = w
    return [[n1 * n1 + (1.0 - n1 * n1) * c, n1 * n2 * (1.0 - c) + n3 * s, n1 * n3 * (1.0 - c) - n2 * s],
            [n1 * n2 * (1.0 - c) - n3 * s, n2 * n2 + (1.0 - n2 * n2) * c, n2 * n3 * (1.0 - c) + n1 * s],
            [n1 * n3 * (1.0 - c) + n2 * s, n2 * n3 * (1.0 - c) - n1 * s, n3 * n3 + (1.0 - n3 * n3) * c],
            [0.0, 0.0, 0.0]]


def _hole_marker(H: Sequence[Vec]) -> tuple[float, float]:
    """A point just inside a projected hole, next to the middle of its first edge."""
    if normal(H)[2] <= 0:
        v = sub(H[1], H[0])
        base = H[0]
    else:
        v = sub(H[0], H[1])
        base = H[1]
    m = add(add(base, mul((v[1], -v[0], 0.0), 0.001)), mul(v, 0.5))
    return (m[0], m[1])


def triangulate(P: Sequence[Vec], holes: Sequence[Sequence[Vec]] = (), extra: Sequence[Vec] = (),
                warn: Warn | None = None) -> tuple[Loop, list[tuple[int, int, int]]] | None:
    """(points, triangles) of the outline P with `holes` and extra interior points; the points
    are P, the holes, the extras in order; None (with BOOGA's warning) for a degenerate P."""
    if len(P) < 3 or area(P) < EPS2:
        if warn:
            warn("[Geometry3D::createPolygonTriangulation] degenerate polygon")
        return None
    n = normal(P)
    rot = _rotation(n)
    loops = [list(P), *[list(h) for h in holes]]
    points: Loop = [p for loop in loops for p in loop] + list(extra)
    projected = [transform_point(p, rot) for p in points]
    segments = []
    start = 0
    for loop in loops:
        k = len(loop)
        segments += [(start + j, start + (j + 1) % k) for j in range(k)]
        start += k
    data: dict = {"vertices": np.array([(p[0], p[1]) for p in projected], dtype=float)}
    if segments:
        data["segments"] = np.array(segments, dtype=np.int32)
    markers = []
    start = len(P)
    for h in loops[1:]:
        markers.append(_hole_marker(projected[start:start + len(h)]))
        start += len(h)
    if markers:
        data["holes"] = np.array(markers, dtype=float)
    try:
        result = triangle.triangulate(data, "pzQ")
    except (RuntimeError, ValueError):  # input Triangle refuses (BOOGA's embedded copy would abort)
        if warn:
            warn("[Geometry3D::createPolygonTriangulation] Triangle failed on this outline")
        return None
    out_vertices = result.get("vertices", data["vertices"])
    if len(out_vertices) > len(points):
        # Triangle split crossing segments: its new points go back onto P's plane (BOOGA's way).
        back = _rotation((-n[0], -n[1], n[2]))
        z0 = projected[0][2]
        for x, y in out_vertices[len(points):]:
            points.append(transform_point((float(x), float(y), z0), back))
    tris = [(int(a), int(b), int(c)) for a, b, c in result.get("triangles", [])
            if a != b and b != c and a != c]
    return points, tris
