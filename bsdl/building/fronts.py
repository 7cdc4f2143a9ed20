"""Fronts (reference §4): the wall polygon of a `frontrect` or `fronttri` in its front frame,
with the holes cut for its filled faces (and the tunnel ends arriving on its edge)."""

from __future__ import annotations

from .. import nodes as n
from .emit import Emitter
from .faces import alternative_holes, end_face, in_front
from .geometry import HOLE_EPS, INSIDE, Loop, normal, polygon_in_polygon, remove_collinear
from .model import Building
from .parts import FaceSpec, FrontSpec


def _rect_hole(x0: float, y0: float, x1: float, y1: float, X: float, Y: float) -> Loop | None:
    """The face rectangle scaled to the front, 0.1 % smaller on every side; None if it is not
    oriented counter-clockwise (a face whose `from` is not below-left of its `to`)."""
    x0, x1, y0, y1 = x0 * X, x1 * X, y0 * Y, y1 * Y
    dx = (x1 - x0) * HOLE_EPS
    dy = (y1 - y0) * HOLE_EPS
    rect = remove_collinear([(x0 + dx, y0 + dy, 0.0), (x1 - dx, y0 + dy, 0.0), (x1 - dx, y1 - dy, 0.0),
                             (x0 + dx, y1 - dy, 0.0)])
    return rect if normal(rect)[2] > 0 else None


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def _inside(Q: Loop, outline: list[tuple[float, float]], X: float, Y: float) -> bool:
    if X == 0 or Y == 0:  # a zero-length front: C's division gives inf/NaN, never inside
        return False
    return polygon_in_polygon([(q[0] / X, q[1] / Y) for q in Q], outline) == INSIDE


def wall_faces(b: Building, front: FrontSpec) -> list[tuple[FaceSpec, int, int]]:
    """The faces a front cuts holes for, with the edge each belongs to: first the ends of tunnels
    (from any front object) arriving on this edge, then the front's own faces."""
    out = []
    for other in b.fronts:
        for face in b.faces_of[id(other)]:
            if face.kind == "facetunnel" and face.other_k == front.k and face.other_i == front.i:
                out.append((end_face(face), face.other_k, face.other_i))
    out += [(face, front.k, front.i) for face in b.faces_of[id(front)]]
    return out


def wall_holes(b: Building, front: FrontSpec, X: float, Y: float) -> list[Loop]:
    """The holes a front's wall gets for its filled faces (§4.5)."""
    holes: list[Loop] = []
    outline = front.outline()
    for face, k, i in wall_faces(b, front):
        if not face.filled:
            continue
        (x0, y0), (x1, y1) = face.frm, face.to
        if front.kind == "frontrect":
            bot, top = front.bottom, front.top
            flag = True
            if any((x0 < 0, x0 > 1, y0 < bot, y0 > top, x1 < 0, x1 > 1, y1 < bot, y1 > top)):
                for Q in alternative_holes(b, face, k, i):
                    flag = False
                    if _inside(Q, outline, X, Y):
                        holes.append(Q)
            if flag:
                rect = _rect_hole(_clamp(x0, 0, 1), _clamp(y0, bot, top), _clamp(x1, 0, 1), _clamp(y1, bot, top),
                                  X, Y)
                if rect is not None:
                    holes.append(rect)
        elif in_front(face, front):
            rect = _rect_hole(x0, y0, x1, y1, X, Y)
            if rect is not None:
                holes.append(rect)
        else:
            holes += [Q for Q in alternative_holes(b, face, k, i) if _inside(Q, outline, X, Y)]
    return holes


def front_wall(b: Building, front: FrontSpec, em: Emitter) -> n.Object:
    """The front's subject in its frame: its wall polygon with holes, or a null object."""
    if front.kind == "front" or not front.wall:
        return em.null()
    X = b.edge_length(front.k, front.i)
    Y = b.H
    W = [(X * px, Y * py, 0.0) for px, py in front.outline()]
    return em.polygon(W, wall_holes(b, front, X, Y))
