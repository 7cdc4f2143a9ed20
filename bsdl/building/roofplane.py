"""`roofplane` (reference §6.6): a hipped roof of one inclined plane per eaves edge. Each
plane's face is found by clipping it against all the others and walking the resulting segment
graph; the helpers keep BOOGA's tolerances and branch order (bit-identical results need them)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .. import nodes as n
from ..values import divide
from .emit import Emitter
from .geometry import (
    EPS,
    INSIDE,
    ZERO,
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
        t = divide(g[1] * (p0[0] - p2[0]) - g[0] * (p0[1] - p2[1]), g[0] * e[1] - g[1] * e[0])
        out.append((p0[0] + e[0] * t, p0[1] + e[1] * t))
    return out


# -------------------------------------------------------------------------------- 3D helpers


class _Poly:
    """A roof polygon with what `clip` needs of it, computed once per building instead of once
    per polygon pair: its plane (normal n = (A2 − A1) × (A0 − A1) and d = n · A1) and its edges
    (start B[k] and vector B[k+1] − B[k], flattened to six floats)."""

    __slots__ = ("pts", "n", "d", "edges")

    def __init__(self, pts: Loop) -> None:
        self.pts = pts
        m = len(pts)
        if m >= 3:
            n = cross(sub(pts[2], pts[1]), sub(pts[0], pts[1]))
            self.n, self.d = n, dot(n, pts[1])  # BOOGA's −delta, delta = −n · A1 (negation is exact)
        # flat (p, r) per edge: unpacked at once in the hot loop instead of indexed
        self.edges = [(*pts[k], *sub(pts[(k + 1) % m], pts[k])) for k in range(m)]


def _edge_segment(A: _Poly, B: _Poly) -> Segment | None:
    """Where B's edges cross A's plane: the first hit and the first later one that differs.
    An edge p + t·r hits the plane at t = (d − n · p) / (n · r) if n · r ≠ 0 and 0 ≤ t ≤ 1."""
    start = end = None
    n0, n1, n2 = A.n
    nd = A.d
    for px, py, pz, rx, ry, rz in B.edges:
        # dot/add/mul inlined (the same operations in the same order): this is the innermost
        # loop of every face's clipping against all other planes.
        nr = n0 * rx + n1 * ry + n2 * rz
        if nr == 0:
            continue
        t = (nd - (n0 * px + n1 * py + n2 * pz)) / nr
        if not 0 <= t <= 1:
            continue
        hit = (px + rx * t, py + ry * t, pz + rz * t)
        if start is None:
            start = hit
        else:
            end = hit
            if not veq(end, start):
                break
    if start is None or end is None or length(sub(end, start)) < EPS:
        return None
    return start, end


def clip(A: _Poly, B: _Poly) -> Segment | None:
    """The intersection segment of two convex planar polygons, or None."""
    if len(A.pts) < 3 or len(B.pts) < 3:
        return None
    sa = _edge_segment(A, B)
    if sa is None:
        return None
    sb = _edge_segment(B, A)
    if sb is None:
        return None
    ax = _dominant(sub(sa[1], sa[0]))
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


def _normal3(a: Vec, b: Vec, c: Vec) -> tuple[Vec, float]:
    """The unit normal of (c - b) x (a - b) (zero when degenerate), written out, and a stand-in for its length that compares
    with EPS as the length does: 0 for the zero vector, 1 for a unit vector of a finite normal
    (its length is 1 within rounding), the length itself where the normal overflowed or is NaN."""
    ux, uy, uz = c[0] - b[0], c[1] - b[1], c[2] - b[2]
    vx, vy, vz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    x, y, z = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    if not (abs(x) >= EPS or abs(y) >= EPS) and abs(z) < EPS:  # veq(v, ZERO), NaN included
        return ZERO, 0.0
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < EPS:  # unit()'s zero
        return ZERO, 0.0
    s = 1 / norm
    v = (x * s, y * s, z * s)
    return v, 1.0 if norm < math.inf else length(v)


def segseg3(p0: Vec, p1: Vec, p2: Vec, p3: Vec) -> list[Vec]:
    """Geometry3D::intersectSegmentSegment, with its case order (and its collinear bug, §10.7).

    BOOGA first computes the four normals ns = normal3(p0,p1,p2), normal3(p1,p0,p3),
    normal3(p2,p3,p1), normal3(p3,p2,p0) and d = their lengths; the tests below use d only
    against EPS and the normals only in whether the non-zero ones all agree. They are pure, so
    they are computed lazily: most segment pairs of a face do not cross, and their first two
    normals already point opposite ways."""
    d01, d23 = sub(p0, p1), sub(p2, p3)
    l0, l1 = length(d01), length(d23)
    if l0 < EPS and l1 < EPS:
        return [p0] if veq(d01, d23) else []
    if l0 < EPS:
        return [p0] if _normal3(p2, p3, p1)[1] < EPS else []
    if l1 < EPS:
        return [p2] if _normal3(p0, p1, p2)[1] < EPS else []
    v0, d0 = _normal3(p0, p1, p2)
    v1, d1 = _normal3(p1, p0, p3)
    if d0 >= EPS and d1 >= EPS and not veq(v0, v1):
        return []
    nz = [v for v, dk in ((v0, d0), (v1, d1)) if dk >= EPS]
    d = [d0, d1]
    for a, b, c in ((p2, p3, p1), (p3, p2, p0)):
        v, dk = _normal3(a, b, c)
        if dk >= EPS:
            for w in nz:
                if not veq(w, v):
                    return []
            nz.append(v)
        d.append(dk)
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
        t = divide(g[i1] * w[i0] - g[i0] * w[i1], e[i1] * g[i0] - e[i0] * g[i1])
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


def _veq2(a: Vec, b: Vec, c: Vec, d: Vec) -> bool:
    """veq(a, b) or veq(c, d), inlined into one call: the tests of a face's loops over the other
    planes and over its segment pairs."""
    if not (abs(a[0] - b[0]) >= EPS or abs(a[1] - b[1]) >= EPS) and abs(a[2] - b[2]) < EPS:
        return True
    return not (abs(c[0] - d[0]) >= EPS or abs(c[1] - d[1]) >= EPS) and abs(c[2] - d[2]) < EPS


def _split(S: list[Segment], points: list[Vec]) -> None:
    """Split every segment (e, f) that passes through a point c (c not at either end, and
    unit(e − c) ≈ unit(c − f)) into (f, c), (e, c), point by point.

    BOOGA restarts its scan of S after every split; the segments before the split are unchanged
    (so they fail again) and both new ones end at c (|c − c| = 0 fails the first test), so going
    on after them gives the same list. For the same reason a point's pass changes nothing when
    the same point has already had one since the last split (the points come from both
    orders of every segment pair, so about 40% repeat): those are skipped."""
    sqrt = math.sqrt
    unchanged_by: set[Vec] = set()  # points already passed since S last changed
    for c in points:
        if c in unchanged_by:
            continue
        unchanged_by.add(c)
        cx, cy, cz = c
        idx = 0
        while idx < len(S):
            e, f = S[idx]
            idx += 1
            # length(sub(e, c)) > EPS and length(sub(f, c)) > EPS and veq(unit(sub(e, c)),
            # unit(sub(c, f))), inlined with the same operations (|c − f| = |f − c| exactly):
            # the innermost loop of the roof's segment graph.
            ax, ay, az = e[0] - cx, e[1] - cy, e[2] - cz
            na = sqrt(ax * ax + ay * ay + az * az)
            if not na > EPS:
                continue
            bx, by, bz = cx - f[0], cy - f[1], cz - f[2]
            nb = sqrt(bx * bx + by * by + bz * bz)
            if not nb > EPS:
                continue
            sa, sb = 1 / na, 1 / nb
            if abs(ax * sa - bx * sb) >= EPS or abs(ay * sa - by * sb) >= EPS or not abs(az * sa - bz * sb) < EPS:
                continue
            S[idx - 1] = (e, c)
            S.insert(idx - 1, (f, c))
            idx += 1
            unchanged_by = {c}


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
        vx, vy, vz = v
        for idx, (e, f) in enumerate(S):
            # veq(f, v), then veq(e, v), inlined: the walk scans all segments at every step.
            if not (abs(f[0] - vx) >= EPS or abs(f[1] - vy) >= EPS) and abs(f[2] - vz) < EPS:
                o = e
            elif not (abs(e[0] - vx) >= EPS or abs(e[1] - vy) >= EPS) and abs(e[2] - vz) < EPS:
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
    small_polys = [_Poly(P) for P in small]
    big_polys = [_Poly(P) for P in big]
    normals = [normal(P) for P in small]
    for i, P in enumerate(small):
        face = _face(i, P, small, small_polys, big_polys, normals)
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


def _face(i: int, P: Loop, small: list[Loop], small_polys: list[_Poly], big_polys: list[_Poly],
          normals: list[Vec]) -> Loop | None:
    """Face i: P clipped by every other plane (the segments walked into its outline).
    `small_polys`, `big_polys` and `normals` are the building's polygons' clip data and normals."""
    if len(P) < 3:
        return None
    S: list[Segment] = [(P[1], P[2]), (P[0], P[-1])]
    nP = normals[i]
    mP = neg(nP)
    Pi = small_polys[i]
    for j, Q in enumerate(small):
        if j == i or len(Q) < 2 or _veq2(Q[0], P[1], Q[1], P[0]):
            continue
        nQ = normals[j]
        if _veq2(nQ, nP, nQ, mP):
            continue
        seg = _choose(clip(Pi, small_polys[j]), clip(Pi, big_polys[j]))
        if seg is not None and not veq(seg[0], seg[1]):
            S.append(seg)
    points: list[Vec] = []
    for p in range(len(S)):
        sp0, sp1 = S[p]
        for q in range(p + 1, len(S)):
            sq0, sq1 = S[q]
            if _veq2(sp0, sq0, sp0, sq1) or _veq2(sp1, sq0, sp1, sq1):  # the segments share an end
                continue
            points += segseg3(sp0, sp1, sq0, sq1)
            points += segseg3(sq0, sq1, sp0, sp1)
    _split(S, points)
    return _walk(P, S)
