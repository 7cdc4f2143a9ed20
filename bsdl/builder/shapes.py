"""Builders of the shapes: the primitives (sphere, box, ..., text, curves and patches) and the
NURBS keywords, with their degeneracy checks."""

from __future__ import annotations

from typing import Any

from ..errors import BSDLStructureError, BSDLTypeError, BSDLValueError, Loc
from ..keywords import KeywordSpec
from ..nodes import (
    BezierCurve,
    BezierPatch,
    Box,
    Cone,
    Cylinder,
    Disc,
    InterpolationCurve,
    NullObject,
    Nurbs,
    NurbsShape,
    Object,
    PolyExtrude,
    Polygon,
    Sphere,
    Text,
    Torus,
    Triangle,
)
from .core import (
    EPS,
    Head,
    Item,
    SceneBuilder,
    _attr_value,
    _Children,
    _cross,
    _length,
    _obj,
    _param_loc,
    _prim,
    _Rejected,
    _sub,
    builds,
)


@builds("sphere")
def _sphere(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier sphere: degenerate sphere (radius < 1e-5)", _param_loc(head, 0))
    return _obj(head, Sphere(head.written, head.loc, radius=p[0], center=p[1], **_prim(state)))


@builds("box")
def _box(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, Box(head.written, head.loc, corner1=p[0], corner2=p[1], **_prim(state)))


@builds("cylinder")
def _cylinder(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier cylinder: degenerate cylinder (radius < 1e-5)", _param_loc(head, 0))
    if _length(_sub(p[1], p[2])) < EPS:
        b.warn("degenerate cylinder: start and end coincide", head.where, BSDLValueError)
    node = Cylinder(head.written, head.loc, radius=p[0], start=p[1], end=p[2],
                      closed=state.flag("close", "open", False), **_prim(state))
    return _obj(head, node)


@builds("cone")
def _cone(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    r0, start, r1, end = p
    closed = state.flag("close", "open", False)
    if abs(r0 - r1) < EPS:
        b.warn("cone with equal radii: a cylinder is made instead", head.where, BSDLValueError)
        node: Object = Cylinder("cylinder", head.loc, radius=r0, start=start, end=end, closed=closed, **_prim(state))
        return _obj(head, node)
    if max(r0, r1) < EPS or r0 < 0 or r1 < 0:
        raise _Rejected("specifier cone: degenerate cone", head.where)
    node = Cone(head.written, head.loc, start_radius=r0, start=start, end_radius=r1, end=end, closed=closed,
                  **_prim(state))
    return _obj(head, node)


def _reject_flat(head: Head, keyword: str, p: list, radius_problem: str, normal_index: int) -> None:
    """A disc or torus whose radius (parameter 0) is about zero or whose normal is zero is
    rejected, as the original rejected it."""
    if p[0] < EPS:
        raise _Rejected(f"specifier {keyword}: {radius_problem}", _param_loc(head, 0))
    if _length(p[normal_index]) < EPS:
        raise _Rejected(f"specifier {keyword}: zero normal", _param_loc(head, normal_index))


@builds("disc")
def _disc(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    _reject_flat(head, "disc", p, "zero radius", 2)
    return _obj(head, Disc(head.written, head.loc, radius=p[0], center=p[1], normal=p[2], **_prim(state)))


@builds("torus")
def _torus(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    _reject_flat(head, "torus", p, "degenerate torus (swept radius < 1e-5)", 3)
    node = Torus(head.written, head.loc, swept_radius=p[0], tube_radius=p[1], center=p[2], normal=p[3], **_prim(state))
    return _obj(head, node)


@builds("triangle")
def _triangle(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) == 6:
        verts, normals = (p[0], p[2], p[4]), (p[1], p[3], p[5])
    else:
        verts, normals = (p[0], p[1], p[2]), None
    face = _cross(_sub(verts[1], verts[0]), _sub(verts[2], verts[0]))
    if _length(face) < EPS * EPS:
        raise _Rejected("specifier triangle: degenerate triangle", head.where)
    if normals is not None:
        avg = tuple(sum(nrm[i] for nrm in normals) for i in range(3))
        if sum(a * f for a, f in zip(avg, face)) < 0:
            # The original swaps the vertex order when the given normals face the other way.
            verts, normals = (verts[0], verts[2], verts[1]), (normals[0], normals[2], normals[1])
    return _obj(head, Triangle(head.written, head.loc, vertices=verts, normals=normals, **_prim(state)))


def _clean_ring(b: SceneBuilder, head: Head, ring: list, what: str, loc: Loc) -> tuple:
    out: list = []
    for i, v in enumerate(ring):
        if out and _length(_sub(v, out[-1])) < EPS:
            b.warn(f"{what}: vertex {i + 1} equals the previous one and is dropped", loc, BSDLValueError)
            continue
        out.append(v)
    return tuple(out)


def _holes(b: SceneBuilder, head: Head, state: _Children) -> tuple:
    return tuple(_clean_ring(b, head, list(item.values), "hole", item.loc) for item in state.all("hole"))


@builds("polygon")
def _polygon(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    verts = _clean_ring(b, head, p, "specifier polygon", head.loc)
    if len(verts) < 3:
        raise _Rejected("specifier polygon: fewer than 3 distinct vertices", head.where)
    return _obj(head, Polygon(head.written, head.loc, vertices=verts, holes=_holes(b, head, state), **_prim(state)))


@builds("polyextrude")
def _polyextrude(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    verts = _clean_ring(b, head, p[1:], "specifier polyextrude", head.loc)
    if len(verts) < 3:
        raise _Rejected("specifier polyextrude: fewer than 3 distinct vertices", head.where)
    node = PolyExtrude(head.written, head.loc, height=p[0], vertices=verts, holes=_holes(b, head, state),
                         **_prim(state))
    return _obj(head, node)


FONTS = ("ROMAN", "MONO_ROMAN")


@builds("text")
def _text(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    font = "ROMAN"
    for item in state.all("font"):
        if item.values[0] in FONTS:
            font = item.values[0]
        else:
            b.warn(f"unknown font {item.values[0]!r}, font unchanged", b.source_map.refine(item.loc, item.keyword), BSDLValueError,
                   hint="fonts: " + ", ".join(FONTS))
    node = Text(head.written, head.loc, height=p[0], radius=p[1], text=p[2], font=font, **_prim(state))
    return _obj(head, node)


@builds("beziercurve")
def _beziercurve(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, BezierCurve(head.written, head.loc, radius=p[0], points=tuple(p[1:]), **_prim(state)))


@builds("interpolationcurve")
def _interpolationcurve(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) < 3:
        raise _Rejected("specifier interpolationcurve: at least 2 points required", head.where, BSDLTypeError)
    return _obj(head, InterpolationCurve(head.written, head.loc, radius=p[0], points=tuple(p[1:]), **_prim(state)))


@builds("bezierpatch")
def _bezierpatch(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if not p or len(p) > 16:
        raise _Rejected(f"specifier bezierpatch: between 1 and 16 parameter(s) required, {len(p)} provided",
                        head.loc, BSDLTypeError)
    return _obj(head, BezierPatch(head.written, head.loc, points=tuple(p), **_prim(state)))


@builds("nullobject")
def _nullobject(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, NullObject(head.written, head.loc, **_prim(state)))


# NURBS


def _nurbs_eval(b: SceneBuilder, state: _Children) -> dict[str, Any]:
    method = _attr_value(state, "evaluation", "basisfuns")
    if method not in ("basisfuns", "cornercut", "deboor"):
        b.warn(f"unknown NURBS evaluation {method!r}, using basisfuns", state.attr("evaluation").loc, BSDLValueError)
        method = "basisfuns"
    return {"evaluation": method, "diameter": _attr_value(state, "diameter", 1.0)}


@builds("nurbs")
def _nurbs(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    kind = p[0]
    if kind not in ("curve", "surface"):
        raise _Rejected(f'specifier nurbs: type must be "curve" or "surface", got {kind!r}', _param_loc(head, 0))
    uk, vk = state.attr("uknots"), state.attr("vknots")
    vectors, weights = state.attr("vectors"), state.attr("weights")
    node = Nurbs(head.written, head.loc, kind=kind,
                   uknots=tuple(uk.values) if uk else (), vknots=tuple(vk.values) if vk else (),
                   vectors=tuple(vectors.values) if vectors else (), weights=tuple(weights.values) if weights else (),
                   **_nurbs_eval(b, state), **_prim(state))
    if not node.uknots or not node.vectors:
        b.warn("nurbs without uknots or vectors: the NURBS is invalid", head.where, BSDLValueError)
    return _obj(head, node)


@builds("nurbscircle", "nurbsline", "nurbspolyline", "nurbssquare", "nurbssphere", "nurbstorus",
        "nurbsinterpolation", "nurbsrevolution", "nurbssweeping", "nurbsswinging")
def _nurbs_shape(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def curve(name: str) -> Nurbs | None:
        item = state.attr(name)
        if item is None:
            if name in spec.attrs:
                b.warn(f"{spec.name} without {name} curve", head.where, BSDLStructureError)
            return None
        found = [c.value for c in item.items if isinstance(c.value, Nurbs)]
        if not found:
            b.warn(f"{name} needs a nurbs curve", b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
            return None
        return found[-1]

    extra: dict[str, Any] = {}
    if "evaluation" in spec.attrs:
        extra.update(_nurbs_eval(b, state))
    data = state.attr("datapoints")
    node = NurbsShape(head.written, head.loc, params=tuple(p), datapoints=tuple(data.values) if data else (),
                        section=curve("section") if "section" in spec.attrs else None,
                        path=curve("path") if "path" in spec.attrs else None, **extra, **_prim(state))
    return _obj(head, node)
