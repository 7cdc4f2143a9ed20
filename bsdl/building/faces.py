"""Faces on a front (reference §5): facewall, faceitem (cells and repeated objects),
facearbour (an arcade) and facetunnel (a passage to another front), plus the hole outlines a
front cuts for a face that does not fit inside it ("alternative holes")."""

from __future__ import annotations

from .. import nodes as n
from .bounds import booga_box
from .emit import Emitter, moved
from .geometry import (
    EPS,
    HOLE_EPS,
    INSIDE,
    Loop,
    Vec,
    add,
    bezier,
    bilinear,
    front_frame,
    invert,
    mul,
    polygon_in_polygon,
    reverse,
    sub,
    transform_point,
    translation,
)
from .model import Building
from .parts import FaceSpec, FrontSpec


def in_front(face: FaceSpec, front: FrontSpec | None) -> bool:
    """Front::isFaceInFront: `front` takes everything, `frontrect` compares the corners, `fronttri`
    tests the rectangle against its outline; no front, no."""
    if front is None:
        return False
    (fx, fy), (tx, ty) = face.frm, face.to
    if front.kind == "frontrect":
        return fx >= 0 and tx <= 1 and fy >= front.bottom and ty <= front.top
    if front.kind == "fronttri":
        rect = [(fx, fy), (tx, fy), (tx, ty), (fx, ty)]
        return polygon_in_polygon(rect, front.outline()) == INSIDE
    return True


class FaceGeometry:
    """The quantities of §5.1 for a face on edge (k, i): X, Y and the corners A…D."""

    def __init__(self, b: Building, face: FaceSpec, k: int, i: int) -> None:
        self.X = b.edge_length(k, i)
        self.Y = b.H
        (fx, fy), (tx, ty) = face.frm, face.to
        X, Y = self.X, self.Y
        self.A: Vec = (fx * X, fy * Y, 0.0)
        self.B: Vec = (tx * X, fy * Y, 0.0)
        self.C: Vec = (tx * X, ty * Y, 0.0)
        self.D: Vec = (fx * X, ty * Y, 0.0)


# ------------------------------------------------------------------------------------ faceitem


def _item_steps(face: FaceSpec, g: FaceGeometry) -> tuple[Vec, Vec]:
    """(d, s): the cell step (multiply first, then divide) and the object's displacement."""
    (fx, fy), (tx, ty) = face.frm, face.to
    d = ((g.X * (tx - fx)) / face.columns, (g.Y * (ty - fy)) / face.rows, 0.0)
    s = ((g.X / face.columns) * face.displacement[0] * (tx - fx),
         (g.Y / face.rows) * face.displacement[1] * (ty - fy), 0.0)
    return d, s


def _cell_origin(d: Vec, g: FaceGeometry, i: int, j: int) -> Vec:
    return add((d[0] * i, d[1] * j, 0.0), g.A)


def _object_hole(face: FaceSpec, s: Vec) -> Loop:
    """Hobj: the explicit hole, else the object's box shrunk by 0.1 %, shifted by s."""
    if face.hole_points:
        return [add((q[0], q[1], 0.0), s) for q in face.hole_points]
    if face.obj is None:
        return []
    lo, hi = booga_box(face.obj)
    delta = sub(hi, lo)
    lo2 = add(lo, mul(delta, HOLE_EPS))
    hi2 = sub(hi, mul(delta, HOLE_EPS))
    rect = [(lo2[0], lo2[1], 0.0), (hi2[0], lo2[1], 0.0), (hi2[0], hi2[1], 0.0), (lo2[0], hi2[1], 0.0)]
    return [add(p, s) for p in rect]


def faceitem(b: Building, face: FaceSpec, front: FrontSpec | None, k: int, i: int, em: Emitter) -> n.Object:
    """The cell walls and object copies of a face item (§5.3)."""
    g = FaceGeometry(b, face, k, i)
    d, s = _item_steps(face, g)
    hobj = _object_hole(face, s)
    inside = in_front(face, front)
    cell = None
    if face.hole and inside and hobj:
        cell = em.polygon([(0.0, 0.0, 0.0), (d[0], 0.0, 0.0), (d[0], d[1], 0.0), (0.0, d[1], 0.0)], [hobj])
    items: list[n.Object] = []
    nc, nr = face.columns, face.rows
    for ci in range(nc + 1):
        col_ok = face.left if ci == 0 else (face.right if ci == nc else True)
        for rj in range(nr + 1):
            row_ok = face.bottom if rj == 0 else (face.top if rj == nr else True)
            v = _cell_origin(d, g, ci, rj)
            if face.obj is not None and col_ok and row_ok:
                items.append(moved(face.obj, add(v, s)))
            if cell is not None and ci < nc and rj < nr:
                items.append(em.shared("cell", cell, translation(v)))
    if face.wall and inside and cell is None:
        items.append(em.polygon([g.A, g.B, g.C, g.D]))
    return em.group("list", items)


def faceitem_holes(b: Building, face: FaceSpec, k: int, i: int) -> list[Loop]:
    """The object holes cut straight into the front when the item does not fit in it."""
    g = FaceGeometry(b, face, k, i)
    d, s = _item_steps(face, g)
    hobj = _object_hole(face, s)
    if len(hobj) < 3:
        return []
    return [[add(p, _cell_origin(d, g, ci, rj)) for p in hobj]
            for ci in range(face.columns) for rj in range(face.rows)]


# ----------------------------------------------------------------------------------- facewall


def facewall(b: Building, face: FaceSpec, k: int, i: int, em: Emitter) -> n.Object:
    """The wall piece [A, B, C, D]."""
    g = FaceGeometry(b, face, k, i)
    return em.polygon([g.A, g.B, g.C, g.D])


# --------------------------------------------------------------------------------- facearbour


def _arch(c0: Vec, x_left: float, x_right: float, face: FaceSpec, ye: float) -> Loop:
    """One arbour column's opening: the jamb feet (if p2 > 0) around the Bézier arch."""
    left = add(c0, (x_left, 0.0, 0.0))
    right = add(c0, (x_right, 0.0, 0.0))
    b0 = add(left, (0.0, face.p2 * ye, 0.0))
    b1 = add(left, (0.0, face.p1 * ye, 0.0))
    b2 = add(right, (0.0, face.p1 * ye, 0.0))
    b3 = add(right, (0.0, face.p2 * ye, 0.0))
    out = [left] if face.p2 > 0 else []
    out += [bezier(b0, b1, b2, b3, j / face.points) for j in range(face.points + 1)]
    if face.p2 > 0:
        out.append(right)
    return out


def facearbour(b: Building, face: FaceSpec, k: int, i: int, em: Emitter) -> n.Object:
    """The arcade slab, back wall and ceiling of an arbour (§5.4)."""
    g = FaceGeometry(b, face, k, i)
    (fx, fy), (tx, ty) = face.frm, face.to
    ad, cd, cw = face.arbourdepth, face.columndepth, face.columnwidth
    if ad <= EPS:
        return em.null()
    xe = (g.X / face.columns) * (tx - fx)
    ye = (g.Y / 1) * (ty - fy)
    zp = (0.0, 0.0, (-cd) * ad)
    c0 = add(g.A, zp)
    outline = [c0]
    for col in range(face.columns):
        outline += _arch(c0, col * xe + cw * xe, (col + 1) * xe - cw * xe, face, ye)
    outline += [add(g.B, zp), add(g.C, zp), add(g.D, zp)]
    items: list[n.Object] = [em.extrude(cd * ad, outline)]
    if face.wall:
        back = (0.0, 0.0, -ad)
        items.append(em.polygon([add(g.A, back), add(g.B, back), add(g.C, back), add(g.D, back)]))
        items.append(em.polygon([add(g.C, back), add(g.D, back), g.D, g.C]))
    return em.group("list", items)


# --------------------------------------------------------------------------------- facetunnel


def _bezier_controls(a: tuple[float, ...], ex: float, ey: float, face: FaceSpec) -> list[Vec]:
    """B0…B3 of a tunnel opening from corner a with extent (ex, ey)."""
    cw = face.columnwidth
    a3 = (a[0], a[1], 0.0)
    return [add(a3, (cw * ex, face.p2 * ey, 0.0)), add(a3, (cw * ex, face.p1 * ey, 0.0)),
            add(a3, ((1 - cw) * ex, face.p1 * ey, 0.0)), add(a3, ((1 - cw) * ex, face.p2 * ey, 0.0))]


def _opening(B: list[Vec], a_y: float, face: FaceSpec) -> Loop:
    """A tunnel's alternative hole: [(B3_x, a_y), (B0_x, a_y) if p2 > 0, the arch]."""
    out: Loop = [(B[3][0], a_y, 0.0)]
    if face.p2 > 0:
        out.append((B[0][0], a_y, 0.0))
    return out + [bezier(*B, j / face.points) for j in range(face.points + 1)]


def tunnel_holes(b: Building, face: FaceSpec, k: int, i: int) -> list[Loop]:
    """The tunnel's own alternative hole (the arch opening in its front's frame)."""
    g = FaceGeometry(b, face, k, i)
    (fx, fy), (tx, ty) = face.frm, face.to
    B = _bezier_controls(g.A, g.X * (tx - fx), g.Y * (ty - fy), face)
    return [_opening(B, g.A[1], face)]


def tunnel_end_holes(b: Building, face: FaceSpec) -> list[Loop]:
    """The alternative hole of a tunnel's end face, in the other front's frame."""
    (fx, fy), (tx, ty) = face.other_from, face.other_to
    B = _bezier_controls((fx, fy), tx - fx, ty - fy, face)
    X2 = b.edge_length(face.other_k, face.other_i)
    loop = _opening(B, fy, face)
    return [[(p[0] * X2, p[1] * b.H, 0.0) for p in loop]]


def end_face(face: FaceSpec) -> FaceSpec:
    """The filled dummy face a tunnel leaves on its other front."""
    return FaceSpec(None, "tunnelend", face.other_from, face.other_to, columnwidth=face.columnwidth,
                    p1=face.p1, p2=face.p2, points=face.points, other_from=face.other_from,
                    other_to=face.other_to, other_k=face.other_k, other_i=face.other_i)


def facetunnel(b: Building, face: FaceSpec, front: FrontSpec | None, k: int, i: int, em: Emitter) -> n.Object:
    """The passage to the other face: both ends, the vault quads, the floor (§5.5)."""
    g = FaceGeometry(b, face, k, i)
    (fx, fy), (tx, ty) = face.frm, face.to
    E = (g.X * (tx - fx), g.Y * (ty - fy))
    cw, p1, p2, npts = face.columnwidth, face.p1, face.p2, face.points
    A = g.A
    B = [add(A, (cw * E[0], p2 * E[1], 0.0)), add(A, (cw * E[0], p1 * E[1], 0.0)),
         add(A, ((1 - cw) * E[0], p1 * E[1], 0.0)), add(A, ((1 - cw) * E[0], p2 * E[1], 0.0))]
    G = invert(front_frame(*b.edge(k, i)))
    ok, oi = face.other_k, face.other_i
    S1: Loop = [A]
    if p2 > 0:
        S1.append((B[0][0], A[1], 0.0))
    S1 += [bezier(*B, j / npts) for j in range(npts + 1)]
    if p2 > 0:
        S1.append((B[3][0], A[1], 0.0))
    S1 += [g.B, g.C, g.D]
    if G is None or not b.valid(ok, oi):
        b.report("[FaceTunnel::doCreateSubject] the other face is not opposite", face.part)
        return em.polygon(S1)
    u00, u10 = b.edge(ok, oi)
    u01 = add(u00, (0.0, 0.0, b.H))
    u11 = add(u10, (0.0, 0.0, b.H))

    def L(u: float, v: float) -> Vec:
        """A point (u, v) of the other face's edge, in this front's frame."""
        return transform_point(bilinear(u00, u10, u01, u11, u, v), G)

    (ofx, ofy), (otx, oty) = face.other_from, face.other_to
    c0, c1, c2, c3 = L(ofx, ofy), L(otx, ofy), L(otx, oty), L(ofx, oty)
    ex, ey = otx - ofx, oty - ofy
    D0 = L(ofx + cw * ex, ofy + p2 * ey)
    D1 = L(ofx + cw * ex, ofy + p1 * ey)
    D2 = L(ofx + (1 - cw) * ex, ofy + p1 * ey)
    D3 = L(ofx + (1 - cw) * ex, ofy + p2 * ey)
    S2: Loop = [c1]
    if p2 > 0:
        S2.append((D3[0], c0[1], c0[2]))
    S2 += [bezier(D3, D2, D1, D0, j / npts) for j in range(npts + 1)]
    if p2 > 0:
        S2.append((D0[0], c0[1], c0[2]))
    S2 += [c0, c3, c2]
    if c0[2] > -EPS or c1[2] > -EPS or c0[0] < c1[0]:
        b.report("[FaceTunnel::doCreateSubject] the other face is not opposite", face.part)
        return em.polygon(S1)
    other_front = b.any_front(ok, oi)
    items: list[n.Object] = []
    if in_front(face, front):
        items.append(em.polygon(S1))
    if in_front(end_face(face), other_front):
        items.append(em.polygon(reverse(S2)))
    for j in range(1, len(S1) - 4):
        items.append(em.polygon([S1[j], S2[j], S2[j + 1], S1[j + 1]]))
    if face.wall:
        m = len(S1)
        items.append(em.polygon([S1[m - 4], S2[m - 4], S2[1], S1[1]]))
    return em.group("list", items)


def alternative_holes(b: Building, face: FaceSpec, k: int, i: int) -> list[Loop]:
    """The holes a front cuts for a filled face that sticks out of it."""
    if face.kind == "faceitem":
        return faceitem_holes(b, face, k, i)
    if face.kind == "facetunnel":
        return tunnel_holes(b, face, k, i)
    if face.kind == "tunnelend":
        return tunnel_end_holes(b, face)
    return []
