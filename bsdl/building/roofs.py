"""Roofs (reference §6) except `roofplane` (see roofplane.py): roofflat, roofborder, rooflayer,
roofpoint (Triangle plus BOOGA's diagonal flips) and roofuser. Geometry is in building
coordinates; the roof's own transform T(0,0,height) is set by the caller."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from .. import nodes as n
from .emit import Emitter, moved
from .geometry import EPS, Loop, area, ledge, offset, remove_collinear, reverse, to_mat4, translation, veq
from .model import Building
from .parts import attr, objects, real_attr, v3
from .triangulate import triangulate


def ledge_of(part: n.BuildingPart) -> float:
    """A roof's ledge parameter (default 0)."""
    return float(part.params[0]) if part.params else 0.0


def roofflat(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """The ledged footprint with ledged holes, lifted by H by its own transform."""
    L = ledge_of(part)
    poly = em.polygon(ledge(L, b.polygon(0)), [ledge(L, h) for h in b.polygons[1:]])
    return replace(poly, transform=to_mat4(translation((0.0, 0.0, b.H))))


def roofborder(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """The roof slab and the parapet ring (§6.3)."""
    if len(part.params) == 4:
        L, w, hb, db = (float(x) for x in part.params)
    else:
        # BOOGA leaves them uninitialised (reference §10.3): taken as 0, with a warning.
        b.report("roofborder without parameters: border width, height and depth are undefined in the "
                 "original; using 0", part)
        L = w = hb = db = 0.0
    P0 = ledge(L, b.polygon(0))
    items: list[n.Object] = [em.extrude(db, P0, [ledge(L, h) for h in b.polygons[1:]])]
    if w > EPS:
        items.append(em.extrude(hb, P0, [offset(-w, P0)]))
    return em.group("list", items, translation((0.0, 0.0, b.H)))



def rooflayer(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """Layer triangles for every loop, then the top polygon with its holes (§6.4)."""
    layers = [v3(p) for p in part.params]
    if not layers:
        return em.null()
    h = b.z0 + b.H
    triangles: list[n.Object] = []
    top_poly: n.Polygon | None = None
    holes: list[Loop] = []
    A0 = 0.0
    for i in range(len(b.polygons)):
        P = b.top(i)
        base = P
        top = P
        for lx, ly, lu in layers:
            Q = offset(lx, P)
            top = [(q[0], q[1], (ly + lu * h) + (1 - lu) * q[2]) for q in Q]
            m = len(base)
            for k in range(m):
                a, bb, c, d = base[k], base[(k + 1) % m], top[(k + 1) % m], top[k]
                if not veq(a, bb):
                    triangles.append(em.triangle(a, bb, c))
                if not veq(c, d):
                    triangles.append(em.triangle(a, c, d))
            base = top
        T = remove_collinear(top)
        if len(T) > 2:
            if i == 0:
                A0 = area(T)
                if A0 > EPS:
                    top_poly = em.polygon(T)
            elif top_poly is not None and not area(T) + EPS >= A0:
                holes.append(T)
    items = triangles
    if top_poly is not None:
        items.append(em.polygon(top_poly.vertices, holes))
    return em.group("list", items)


# ---------------------------------------------------------------------------------- roofpoint


def _loop_of(idx: int, sizes: list[int]) -> int | None:
    for loop in range(1, len(sizes)):
        if sizes[loop - 1] <= idx < sizes[loop]:
            return loop
    return None


def _neighbours(a: int, c: int, sizes: list[int]) -> bool:
    la, lc = _loop_of(a, sizes), _loop_of(c, sizes)
    if la is None or la != lc:
        return False
    d = abs(a - c)
    return d == 1 or d == sizes[la] - sizes[la - 1] - 1


def _flip(tris: list[list[int]], n_outline: int, sizes: list[int], b: Building, part: n.BuildingPart) -> None:
    """RoofPoint's re-triangulation: flip diagonals between non-adjacent outline points."""
    for t in range(len(tris)):
        i1, i2, i3 = tris[t]
        mesh = [x >= n_outline for x in (i1, i2, i3)]
        if sum(mesh) >= 2:
            continue
        if sum(mesh) == 1:
            c, a, bb = ((i1, i2, i3) if mesh[0] else (i2, i3, i1) if mesh[1] else (i3, i1, i2))
            if _neighbours(a, bb, sizes):
                continue
        else:
            f0, f1, f2 = _neighbours(i1, i2, sizes), _neighbours(i2, i3, sizes), _neighbours(i3, i1, sizes)
            if f0 and f1 and f2:
                continue
            flags = (f0, f1, f2)
            a = bb = c = -1
            if flags in ((True, False, False), (False, True, True)):
                a, bb, c = i1, i2, i3
            elif flags in ((False, True, False), (True, False, True)):
                a, bb, c = i2, i3, i1
            elif flags in ((False, False, True), (True, True, False)):
                a, bb, c = i3, i1, i2
        partner = None
        # The scan stops before the last triangle when t is the last one (BOOGA's loop bound).
        last = len(tris) - 1 if t == len(tris) - 1 else len(tris)
        for j in range(last):
            if j != t and a in tris[j] and bb in tris[j]:
                partner = j
                break
        if partner is None:
            b.report("[RoofPoint::doCreateSubject] gulp: cannot find the neighbour triangle", part)
            continue
        f = next(x for x in tris[partner] if x not in (a, bb))
        tris[partner] = [c, f, bb]
        tris[t] = [c, a, f]


def roofpoint(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """Triangle's triangulation of the ledged top, flipped at mesh points, plus the ledge ring (§6.5)."""
    L = ledge_of(part)
    ledge_on = attr(part, "ledgeoff") is None
    z = b.z0 + b.H
    P = ledge(L, b.top(0))
    Hh = [ledge(L, b.top(i)) for i in range(1, len(b.polygons))]
    M = [(m[0], m[1], m[2] + z) for m in (v3(p) for p in part.params[1:])]
    sizes = [0, len(P)]
    for h in Hh:
        sizes.append(sizes[-1] + len(h))

    def warn(text: str) -> None:
        b.report(text, part)

    result = triangulate(P, Hh, M, warn)
    if result is None:
        return em.group("list", [])
    pts, tri = result
    tris = [list(t) for t in tri]
    if M:
        _flip(tris, sizes[-1], sizes, b, part)
    items: list[n.Object] = [em.triangle(pts[t[0]], pts[t[1]], pts[t[2]]) for t in tris]
    if abs(L) > EPS and ledge_on:
        for i in range(len(b.polygons)):
            R = b.top(i)
            ring = (triangulate(reverse(ledge(L, R)), [R], (), warn) if i == 0
                    else triangulate(R, [reverse(ledge(L, R))], (), warn))
            if ring is not None:
                rp, rt = ring
                items += [em.triangle(rp[t[0]], rp[t[1]], rp[t[2]]) for t in rt]
    return em.group("list", items)


def user_copy(part: n.BuildingPart, z: float, em: Emitter, rebuild: Callable[[n.Object], n.Object]) -> n.Object:
    """roofuser / bottomuser: a copy of the (last) object with T(0,0,z) added; else null."""
    user = objects(part)
    if not user:
        return em.null()
    return moved(rebuild(user[-1]), (0.0, 0.0, z))


def height_of(part: n.BuildingPart) -> float:
    """A roof's or bottom's `height` attribute (default 0)."""
    return real_attr(part, "height", 0.0)
