"""`snatch` (reference §8): drop a ray onto the building's roofs and place an object at the hit,
turned towards the horizontal direction of the roof normal there."""

from __future__ import annotations

import math

from .. import nodes as n
from .bounds import booga_box, union
from .geometry import (
    EPS,
    Matrix,
    Vec,
    Warn,
    add,
    cross,
    dot,
    from_mat4,
    identity,
    invert,
    length,
    mul,
    multiply,
    normal,
    point_in_polygon,
    rotate_z,
    sub,
    transform_point,
    translate,
    unit,
)
from .triangulate import triangulate

DOWN: Vec = (0.0, 0.0, -1.0)

Hit = tuple[float, Vec]  # ray parameter, normal of the outermost primitive hit


def _triangle_hit(v1: Vec, v2: Vec, v3: Vec, o: Vec, d: Vec) -> float | None:
    nrm = unit(cross(sub(v2, v1), sub(v3, v1)))
    nd = dot(nrm, d)
    if nd == 0 or length(nrm) == 0:
        return None
    t = (dot(nrm, v1) - dot(nrm, o)) / nd
    p = add(o, mul(d, t))
    # Barycentric inside test with tolerance EPS.
    e0, e1, e2 = sub(v2, v1), sub(v3, v1), sub(p, v1)
    d00, d01, d11 = dot(e0, e0), dot(e0, e1), dot(e1, e1)
    d20, d21 = dot(e2, e0), dot(e2, e1)
    den = d00 * d11 - d01 * d01
    if den == 0:
        return None
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    if v < -EPS or w < -EPS or v + w > 1 + EPS:
        return None
    return t


def _polygon_hit(node: n.Polygon, o: Vec, d: Vec) -> float | None:
    V = list(node.vertices)
    if node.holes or len(V) > 40:
        result = triangulate(V, [list(h) for h in node.holes])
        if result is None:
            return None
        pts, tris = result
        best = None
        for a, b, c in tris:
            t = _triangle_hit(pts[a], pts[b], pts[c], o, d)
            if t is not None and (best is None or t < best):
                best = t
        return best
    nrm = normal(V)
    nd = dot(nrm, d)
    if nd == 0:
        return None
    t = (dot(nrm, V[0]) - dot(nrm, o)) / nd
    p = add(o, mul(d, t))
    # Inside test in the plane most facing the normal.
    ax = max(range(3), key=lambda a: abs(nrm[a]))
    keep = [a for a in range(3) if a != ax]
    q = (p[keep[0]], p[keep[1]])
    loop = [(v[keep[0]], v[keep[1]]) for v in V]
    return t if point_in_polygon(q, loop) != 0 else None


def _extrude_hit(node: n.PolyExtrude, o: Vec, d: Vec) -> float | None:
    best = None
    for z in (0.0, node.height):
        lid = n.Polygon("polygon", node.loc, vertices=tuple((p[0], p[1], p[2] + z) for p in node.vertices),
                        holes=tuple(tuple((p[0], p[1], p[2] + z) for p in h) for h in node.holes))
        t = _polygon_hit(lid, o, d)
        if t is not None and (best is None or t < best):
            best = t
    return best


def _box_hit(node: n.Box, o: Vec, d: Vec) -> float | None:
    lo = [min(a, b) for a, b in zip(node.corner1, node.corner2, strict=True)]
    hi = [max(a, b) for a, b in zip(node.corner1, node.corner2, strict=True)]
    t0, t1 = -math.inf, math.inf
    for a in range(3):
        if d[a] == 0:
            if not lo[a] <= o[a] <= hi[a]:
                return None
            continue
        ta, tb = (lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    if t0 > t1:
        return None
    return t0 if t0 >= EPS else t1


def _primitive(node: n.Object, o: Vec, d: Vec) -> Hit | None:
    if isinstance(node, n.Triangle):
        t = _triangle_hit(*node.vertices, o, d)
        return None if t is None else (t, unit(cross(sub(node.vertices[1], node.vertices[0]),
                                                     sub(node.vertices[2], node.vertices[0]))))
    if isinstance(node, n.Polygon):
        t = _polygon_hit(node, o, d)
        return None if t is None else (t, normal(list(node.vertices)))
    if isinstance(node, n.PolyExtrude):
        t = _extrude_hit(node, o, d)
        return None if t is None else (t, (0.0, 0.0, 1.0))  # BOOGA's placeholder normal (§10.10)
    if isinstance(node, n.Box):
        t = _box_hit(node, o, d)
        return None if t is None else (t, (0.0, 0.0, 1.0))
    return None


def cast(node: n.Object, o: Vec, d: Vec, parent: Matrix) -> Hit | None:
    """The nearest hit (t ≥ EPS) of the ray o + t·d (parent coordinates) on `node`'s primitives."""
    m = multiply(from_mat4(node.transform), parent)
    if isinstance(node, n.Primitive):
        inv = invert(m)
        if inv is None:
            return None
        lo = transform_point(o, inv)
        ld = (d[0] * inv[0][0] + d[1] * inv[1][0] + d[2] * inv[2][0],
              d[0] * inv[0][1] + d[1] * inv[1][1] + d[2] * inv[2][1],
              d[0] * inv[0][2] + d[1] * inv[1][2] + d[2] * inv[2][2])
        hit = _primitive(node, lo, ld)
        return hit if hit is not None and hit[0] >= EPS else None
    best = None
    for child in node.children:
        hit = cast(child, o, d, m)
        if hit is not None and (best is None or hit[0] < best[0]):
            best = hit
    return best


def snatch_transform(roofs: list[n.Object], position: tuple[float, float], report: Warn) -> Matrix | None:
    """Rz(α)·T(hit) for a snatch at `position` onto the roof nodes, or None (no hit)."""
    box = None
    for r in roofs:
        box = union(box, booga_box(r))
    if box is None:
        report("[Snatch::createSubject] no snatch object hit")
        return None
    lo, hi = box
    ell = length(sub(hi, lo))
    zc = (hi[2] + lo[2]) * 0.5
    o = sub((position[0], position[1], zc), mul(DOWN, ell))
    best = None
    for r in roofs:
        hit = cast(r, o, DOWN, identity())
        if hit is not None and (best is None or hit[0] < best[0]):
            best = hit
    if best is None:
        report("[Snatch::createSubject] no snatch object hit")
        return None
    t, N = best
    p = add(o, mul(DOWN, t))
    alpha = 0.0
    if length(N) >= EPS:
        a = unit((N[0], N[1], 0.0), report)
        s = length(cross((1.0, 0.0, 0.0), a))
        s = s if cross((1.0, 0.0, 0.0), a)[2] > 0 else -s
        beta = math.asin(max(-1.0, min(1.0, s)))
        beta = math.pi - beta if length(sub(a, (1.0, 0.0, 0.0))) > math.sqrt(2) else 2 * math.pi + beta
        alpha = beta - 2 * math.pi if beta >= 2 * math.pi else beta
    m = identity()
    rotate_z(m, alpha)
    translate(m, p)
    return m
