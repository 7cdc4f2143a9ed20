"""`roofplane` (reference §6.6): a hipped roof of one inclined plane per eaves edge. Each
plane's face is found by clipping it against all the others and walking the resulting segment
graph; the helpers keep BOOGA's tolerances and branch order (bit-identical results need them)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .. import nodes as n
from .emit import Emitter
from .geometry import (
    EPS,
    INSIDE,
    Loop,
    Vec,
    add,
    area,
    cross,
    dot,
    equal,
    ledge,
    length,
    mul,
    neg,
    normal,
    normal3,
    offset,
    polygon_in_polygon,
    remove_collinear,
    reverse,
    sub,
    unit,
    veq,
)
from .model import Building

P2 = tuple[float, float]
Segment = tuple[Vec, Vec]


def fdiv(a: float, b: float) -> float:
    """C's double division (±inf or NaN for a zero divisor, no exception)."""
    if b != 0:
        return a / b
    if a == 0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


# -------------------------------------------------------------------------------- 2D helpers


def orient(p: Sequence[float], q: Sequence[float], r: Sequence[float]) -> int:
    """Geometry2D's orientation test with its collinear cases."""
    dx1, dy1 = q[0] - p[0], q[1] - p[1]
    dx2, dy2 = r[0] - p[0], r[1] - p[1]
    if dx1 * dy2 > dy1 * dx2:
        return 1
    if dx1 * dy2 < dy1 * dx2:
        return -1
    if dx1 * dx2 < 0 or dy1 * dy2 < 0:
        return -1
    if dx1 * dx1 + dy1 * dy1 >= dx2 * dx2 + dy2 * dy2:
        return 0
    return 1


def _eq2(a: Sequence[float], b: Sequence[float]) -> bool:
    return abs(a[0] - b[0]) < EPS and abs(a[1] - b[1]) < EPS


def _between(v: float, a: float, b: float) -> bool:
    return min(a, b) < v < max(a, b)


def segseg2(p0: Sequence[float], p1: Sequence[float], p2: Sequence[float], p3: Sequence[float]) -> list[P2]:
    """Geometry2D's segment–segment intersection (with its parallel and touching cases)."""
    d01 = (p0[0] - p1[0], p0[1] - p1[1])
    d23 = (p2[0] - p3[0], p2[1] - p3[1])
    if math.hypot(*d01) < EPS and math.hypot(*d23) < EPS:
        return [(p0[0], p0[1])] if _eq2(d01, d23) else []
    if not (orient(p0, p1, p2) * orient(p0, p1, p3) <= 0 and orient(p2, p3, p0) * orient(p2, p3, p1) <= 0):
        return []
    out: list[P2] = []
    den = (p2[0] - p3[0]) * p0[1] + (p3[0] - p2[0]) * p1[1] + (p1[0] - p0[0]) * p2[1] + (p0[0] - p1[0]) * p3[1]
    if abs(den) < EPS:
        ax = 1 if abs(d23[0]) <= abs(d23[1]) else 0
        for p in (p0, p1):
            if _between(p[ax], p2[ax], p3[ax]):
                out.append((p[0], p[1]))
        ax = 1 if abs(d01[0]) <= abs(d01[1]) else 0
        for p in (p2, p3):
            if _between(p[ax], p0[ax], p1[ax]):
                out.append((p[0], p[1]))
    if _eq2(p0, p2) or _eq2(p0, p3):
        out.append((p0[0], p0[1]))
    if (_eq2(p1, p2) or _eq2(p1, p3)) and not _eq2(p0, p1):
        out.append((p1[0], p1[1]))
    if not out:
        g = (p3[0] - p2[0], p3[1] - p2[1])
        e = (p1[0] - p0[0], p1[1] - p0[1])
        t = fdiv(g[1] * (p0[0] - p2[0]) - g[0] * (p0[1] - p2[1]), g[0] * e[1] - g[1] * e[0])
        out.append((p0[0] + e[0] * t, p0[1] + e[1] * t))
    return out


# -------------------------------------------------------------------------------- 3D helpers


def plane_hit(A: Sequence[Vec], r0: Vec, r: Vec) -> Vec | None:
    """The point where the segment r0 + t·r (0 ≤ t ≤ 1) meets A's plane, or None."""
    n = cross(sub(A[2], A[1]), sub(A[0], A[1]))
    delta = -dot(n, A[1])
    nr = dot(n, r)
    if nr == 0:
        return None
    t = (-delta - dot(n, r0)) / nr
    if 0 <= t <= 1:
        return add(r0, mul(r, t))
    return None


def _edge_segment(A: Sequence[Vec], B: Sequence[Vec]) -> Segment | None:
    """Where B's edges cross A's plane: the first hit and the first later one that differs."""
    start = end = None
    m = len(B)
    for k in range(m):
        hit = plane_hit(A, B[k], sub(B[(k + 1) % m], B[k]))
        if hit is None:
            continue
        if start is None:
            start = hit
        else:
            end = hit
            if not veq(end, start):
                break
    if start is None or end is None or length(sub(end, start)) < EPS:
        return None
    return start, end


def clip(A: Sequence[Vec], B: Sequence[Vec]) -> Segment | None:
    """The intersection segment of two convex planar polygons, or None."""
    if len(A) < 3 or len(B) < 3:
        return None
    sa = _edge_segment(A, B)
    if sa is None:
        return None
    sb = _edge_segment(B, A)
    if sb is None:
        return None
    d = sub(sa[1], sa[0])
    ax = 0
    if abs(d[1]) > abs(d[ax]):
        ax = 1
    if abs(d[2]) > abs(d[ax]):
        ax = 2
    sa = sa if sa[0][ax] <= sa[1][ax] else (sa[1], sa[0])
    sb = sb if sb[0][ax] <= sb[1][ax] else (sb[1], sb[0])
    if sa[1][ax] <= sb[0][ax] or sb[1][ax] <= sa[0][ax]:
        return None
    start = sa[0] if sa[0][ax] >= sb[0][ax] else sb[0]
    end = sa[1] if sa[1][ax] <= sb[1][ax] else sb[1]
    return start, end


def _dominant(v: Vec) -> int:
    ax = 0
    if abs(v[1]) > abs(v[ax]):
        ax = 1
    if abs(v[2]) > abs(v[ax]):
        ax = 2
    return ax


def segseg3(p0: Vec, p1: Vec, p2: Vec, p3: Vec) -> list[Vec]:
    """Geometry3D::intersectSegmentSegment, with its case order (and its collinear bug, §10.7)."""
    ns = [normal3(p0, p1, p2), normal3(p1, p0, p3), normal3(p2, p3, p1), normal3(p3, p2, p0)]
    d = [length(v) for v in ns]
    l0, l1 = length(sub(p0, p1)), length(sub(p2, p3))
    if l0 < EPS and l1 < EPS:
        return [p0] if veq(sub(p0, p1), sub(p2, p3)) else []
    if l0 < EPS:
        return [p0] if d[2] < EPS else []
    if l1 < EPS:
        return [p2] if d[0] < EPS else []
    nz = [k for k in range(4) if d[k] >= EPS]
    for x in range(len(nz)):
        for y in range(x + 1, len(nz)):
            if not veq(ns[nz[x]], ns[nz[y]]):
                return []
    z = [dk < EPS for dk in d]
    if not any(z):
        e, g = sub(p1, p0), sub(p3, p2)
        if e[1] * g[0] - e[0] * g[1] >= EPS:
            i0, i1 = 0, 1
        elif e[2] * g[0] - e[0] * g[2] >= EPS:
            i0, i1 = 0, 2
        else:
            i0, i1 = 1, 2
        w = sub(p0, p2)
        t = fdiv(g[i1] * w[i0] - g[i0] * w[i1], e[i1] * g[i0] - e[i0] * g[i1])
        return [add(p0, mul(e, t))]
    if z[0] and not z[1] and not z[3]:
        return [p2]
    if z[1] and not z[0] and not z[2]:
        return [p3]
    if z[2] and not z[0] and not z[3]:
        return [p1]
    if z[3] and not z[1] and not z[2]:
        return [p0]
    if all(z):
        ax = _dominant(unit(sub(p0, p1)))
        a, b = (p0, p1) if p0[ax] < p1[ax] else (p1, p2)  # sic: (p1, p2) as in BOOGA
        c, dd = (p2, p3) if p2[ax] <= p3[ax] else (p3, p2)
        if b[ax] < c[ax] or dd[ax] < a[ax]:
            return []
        first = a if a[ax] >= c[ax] else c
        second = b if b[ax] <= dd[ax] else dd
        return [first] if veq(first, second) else [first, second]
    return []


# ------------------------------------------------------------------------------------ planes


class _Plane:
    """The inclined plane through an eaves segment q → r at slope alpha."""

    def __init__(self, q: Vec, r: Vec, cot: float) -> None:
        e = sub(r, q)
        nh = unit((e[1], -e[0], 0.0))
        self.n = (nh[0], nh[1], cot)
        self.k = -self.n[0] * q[0] - self.n[1] * q[1] - self.n[2] * q[2]

    def lift(self, p: Sequence[float]) -> Vec:
        """p raised (or lowered) onto the plane."""
        n = self.n
        return (p[0], p[1], (-p[0] * n[0] - p[1] * n[1] - self.k) / n[2])


def _small(a: Vec, b: Vec, Ia: Vec, Ib: Vec, ell: float, R: list[P2], plane: _Plane) -> Loop:
    c = add(a, mul(unit(sub(Ia, a)), ell))
    d = add(b, mul(unit(sub(Ib, b)), ell))
    out: Loop = [a, b]
    X = segseg2(a, c, b, d)
    if X:
        out.append(plane.lift(X[0]))
        return remove_collinear(out)
    k = 0
    while k < 4:
        hit = next((p for p in segseg2(b, d, R[k], R[(k + 1) % 4]) if not _eq2(p, b)), None)
        if hit is not None:
            out.append(plane.lift(hit))
            break
        k += 1
    for m in range(k, k + 4):
        pts = segseg2(a, c, R[m % 4], R[(m + 1) % 4])
        hit = next((p for p in pts if not _eq2(p, a)), None)
        if hit is not None:
            out.append(plane.lift(hit))
            break
        if not pts:
            out.append(plane.lift(R[(m + 1) % 4]))
    return remove_collinear(out)


def _choose(s: Segment | None, sb: Segment | None) -> Segment | None:
    if s is None:
        return sb
    if sb is None:
        return s
    ls, lb = length(sub(s[1], s[0])), length(sub(sb[1], sb[0]))
    if ls < lb and min(sb[0][2], sb[1][2]) <= EPS + min(s[0][2], s[1][2]):
        return sb
    return s


def _split(S: list[Segment], points: list[Vec]) -> None:
    for c in points:
        changed = True
        while changed:
            changed = False
            for idx, (e, f) in enumerate(S):
                if length(sub(e, c)) > EPS and length(sub(f, c)) > EPS and veq(unit(sub(e, c)), unit(sub(c, f))):
                    S[idx] = (e, c)
                    S.insert(idx, (f, c))
                    changed = True
                    break


def _angle(a: Vec, v: Vec, o: Vec) -> float:
    """The counter-clockwise angle from b = unit(o − v) to a, in [0, 2π), as BOOGA computes it."""
    b = unit(sub(o, v))
    N = cross(b, a)
    s = length(N) if N[2] > 0 else -length(N)
    beta = math.asin(max(-1.0, min(1.0, s)))
    beta = math.pi - beta if length(sub(a, b)) > math.sqrt(2) else 2 * math.pi + beta
    if beta >= 2 * math.pi:
        beta -= 2 * math.pi
    return beta


def _walk(P: Loop, S: list[Segment]) -> Loop:
    W = [P[0], P[1]]
    guard = 4 * (len(S) + 4) ** 2
    while not veq(W[-1], P[0]) and guard > 0:
        guard -= 1
        v = W[-1]
        a = unit(sub(W[-2], v))
        best = None
        for idx, (e, f) in enumerate(S):
            if veq(f, v):
                o = e
            elif veq(e, v):
                o = f
            else:
                continue
            beta = _angle(a, v, o)
            if best is None or beta < best[0]:
                best = (beta, idx, o)
        if best is None:
            if len(W) > 2:
                W.pop()
                continue
            break
        W.append(best[2])
        del S[best[1]]
    return remove_collinear(W)


def roofplane(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """The ledge polygons, then one face per eaves edge (lost faces reported)."""
    L = float(part.params[0])
    angle = float(part.params[1])
    if angle < 5:
        b.report("[RoofPlane::setAngle] angle less then 5 deg. ", part)
        angle = 5.0
    elif angle > 85:
        b.report("[RoofPlane::setAngle] angle greater then 85 deg. ", part)
        angle = 85.0
    alpha = angle * math.pi / 180
    cot = math.tan(math.pi / 2 - alpha)
    outline = ledge(L, b.polygon(0)) if L > 0 else list(b.polygon(0))
    if not outline:
        return em.group("list", [])
    h = b.z0 + b.H
    lo = tuple(min(p[a] for p in outline) for a in range(3))
    hi = tuple(max(p[a] for p in outline) for a in range(3))
    ell = length(sub(lo, hi))  # type: ignore[arg-type]
    R = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    clip_outline = [(p[0], p[1]) for p in offset(ell * EPS, outline)]
    items: list[n.Object] = []
    small: list[Loop] = []
    big: list[Loop] = []
    notflat = False
    for i in range(len(b.polygons)):
        F = []
        for p in b.top(i):
            notflat = notflat or not equal(p[2], h)
            F.append((p[0], p[1], h))
        Pc = remove_collinear(F)
        E = ledge(L, Pc)
        if L > EPS:
            items.append(em.polygon(reverse(E), [Pc]) if i == 0 else em.polygon(Pc, [E]))
        inner = offset(-1, E)
        m = len(E)
        for j in range(m):
            a, bb = E[j], E[(j + 1) % m]
            u = unit(sub(bb, a))
            ext = length(sub(a, bb)) * 0.25
            a2 = sub(a, mul(u, ext))
            b2 = add(bb, mul(u, ext))
            inward = mul(mul((-u[1], u[0], 0.0), ell), 0.5)
            big_plane = _Plane(a2, b2, cot)
            big.append([a, bb, big_plane.lift(add(b2, inward)), big_plane.lift(add(a2, inward))])
            small.append(_small(a, bb, inner[j], inner[(j + 1) % m], ell, R, _Plane(a, bb, cot)))
    lost = False
    for i, P in enumerate(small):
        face = _face(i, P, small, big)
        if face is not None and area(face) > EPS and \
                polygon_in_polygon([(p[0], p[1]) for p in face], clip_outline) == INSIDE:
            items.append(em.polygon(face))
        else:
            lost = True
    if lost:
        b.report("[RoofPlane::doCreateSubject] polygons not found", part)
    if notflat:
        b.report("[RoofPlane::doCreateSubject] fronts with peaks", part)
    return em.group("list", items)


def _face(i: int, P: Loop, small: list[Loop], big: list[Loop]) -> Loop | None:
    if len(P) < 3:
        return None
    S: list[Segment] = [(P[1], P[2]), (P[0], P[-1])]
    nP = normal(P)
    for j, Q in enumerate(small):
        if j == i or len(Q) < 2 or veq(Q[0], P[1]) or veq(Q[1], P[0]):
            continue
        nQ = normal(Q)
        if veq(nQ, nP) or veq(nQ, neg(nP)):
            continue
        seg = _choose(clip(P, Q), clip(P, big[j]))
        if seg is not None and not veq(seg[0], seg[1]):
            S.append(seg)
    points: list[Vec] = []
    for p in range(len(S)):
        for q in range(p + 1, len(S)):
            sp, sq = S[p], S[q]
            if any(veq(x, y) for x in sp for y in sq):
                continue
            points += segseg3(sp[0], sp[1], sq[0], sq[1])
            points += segseg3(sq[0], sq[1], sp[0], sp[1])
    _split(S, points)
    return _walk(P, S)
