"""The building keywords' parameters and attributes, read from the parser's BuildingPart nodes
with BOOGA's defaults, clamps and admission rules (building-reference §2, §4.4)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .. import nodes as n
from ..values import Value
from .geometry import EPS, Loop, Vec, equal, veq

FRONTS = ("front", "frontrect", "fronttri")
FACES = ("facewall", "faceitem", "facearbour", "facetunnel")
ROOFS = ("roofflat", "roofborder", "rooflayer", "roofpoint", "roofplane", "roofuser")
BOTTOMS = ("bottomflat", "bottomborder", "bottomuser")
BUILDING_OBJECTS = FRONTS + FACES + ROOFS + BOTTOMS + ("snatch",)

Report = Callable[[str, n.Node], None]
"""How a part reports one of BOOGA's messages: (text, node whose location it carries)."""


def attr(part: n.BuildingPart, name: str) -> tuple[Value, ...] | None:
    """The values of the last attribute `name` on a part, or None if it is not there."""
    found = None
    for key, values in part.attributes:
        if key == name:
            found = values
    return found


def real_attr(part: n.BuildingPart, name: str, default: float) -> float:
    """A real attribute's value, or `default`."""
    values = attr(part, name)
    return float(values[0]) if values else default


def index(value: Value) -> int:
    """An index parameter: a real truncated toward zero (C's `(long)x`)."""
    return int(float(value))


def v3(value: Value) -> Vec:
    """A 3-vector parameter."""
    return (float(value[0]), float(value[1]), float(value[2]))


def v2(value: Value) -> tuple[float, float]:
    """A 2-vector parameter."""
    return (float(value[0]), float(value[1]))


def objects(part: n.BuildingPart) -> list[n.Object]:
    """A part's object children that are not building objects (its user object)."""
    return [c for c in part.items if not is_building_object(c)]


def is_building_object(node: n.Object) -> bool:
    """Whether a node is a front, face, roof, bottom or snatch."""
    return isinstance(node, n.BuildingPart) and node.keyword in BUILDING_OBJECTS


# ------------------------------------------------------------------------------------ building


@dataclass
class BuildingSpec:
    """`building (H, v...) { hole (...); off; ... }` after BOOGA's vertex checks."""

    part: n.BuildingPart
    height: float
    polygons: list[Loop]  # 0: footprint, then the holes
    on: bool

    @property
    def z0(self) -> float:
        """The z of footprint vertex 0 (the base of roof heights)."""
        return self.polygons[0][0][2] if self.polygons[0] else 0.0


def read_building(part: n.BuildingPart, report: Report) -> BuildingSpec:
    """The footprint and holes, dropping what Building::addVertex / addHole reject."""
    height = float(part.params[0])
    footprint: Loop = []
    for value in part.params[1:]:
        v = v3(value)
        if footprint and veq(v, footprint[-1]):
            report(f"[Building::addVertex] two consecutive vertices ({_fmt(v)}) must not have the same value", part)
        elif footprint and abs(v[2] - footprint[0][2]) > EPS:
            report(f"[Building::addVertex] the ({_fmt(v)}) has not the same z-value", part)
        else:
            footprint.append(v)
    polygons = [footprint]
    on = True
    for key, values in part.attributes:
        if key == "off":
            on = False
        elif key == "hole":
            hole = points_attribute([v3(v) for v in values], "BuildingAttrHole", part, report)
            if hole is None:
                continue
            if len(hole) < 3:
                report("[Building::addHole] hole has less then 3 vertices", part)
            elif any(not equal(h[2], hole[0][2]) for h in hole):
                report(f"[Building::addHole] the hole {len(polygons)}) has not the same z-value", part)
            else:
                polygons.append(hole)
    return BuildingSpec(part, height, polygons, on)


def points_attribute(points: list, maker: str, part: n.BuildingPart, report: Report) -> list | None:
    """A `hole (...)` attribute's points, or None (reported) if two consecutive ones are equal:
    BOOGA's attribute makers reject the whole attribute then."""
    dup = next((points[j] for j in range(1, len(points)) if veq(points[j], points[j - 1])), None)
    if dup is None:
        return points
    report(f"[{maker}::make] two consecutive vertices ({_fmt(dup)}) must not have the same value", part)
    return None


def _fmt(v: tuple[float, ...]) -> str:
    return ", ".join(f"{x:g}" for x in v)


# -------------------------------------------------------------------------------------- fronts


@dataclass
class FrontSpec:
    """A front object on edge k of polygon i (`front`, `frontrect` or `fronttri`)."""

    part: n.BuildingPart
    k: int
    i: int
    on: bool = True
    wall: bool = True
    bottom: float = 0.0  # frontrect
    top: float = 1.0
    points: list[tuple[float, float]] = field(default_factory=list)  # fronttri, admitted and sorted

    @property
    def kind(self) -> str:
        """front, frontrect or fronttri."""
        return self.part.keyword

    def bottom_points(self) -> list[tuple[float, float]]:
        """The normalised bottom profile points, left to right."""
        if self.kind == "frontrect":
            return [(0.0, self.bottom), (1.0, self.bottom)]
        if self.kind == "fronttri":
            return [(0.0, 0.0), *[p for p in self.points if p[1] < 0.5], (1.0, 0.0)]
        return [(0.0, 0.0), (1.0, 0.0)]

    def top_points(self) -> list[tuple[float, float]]:
        """The normalised top profile points, left to right."""
        if self.kind == "frontrect":
            return [(0.0, self.top), (1.0, self.top)]
        if self.kind == "fronttri":
            return [(0.0, 1.0), *[p for p in self.points if p[1] > 0.5], (1.0, 1.0)]
        return [(0.0, 1.0), (1.0, 1.0)]

    def outline(self) -> list[tuple[float, float]]:
        """The normalised front outline: bottom points, then the top points reversed."""
        return self.bottom_points() + self.top_points()[::-1]


def read_front(part: n.BuildingPart, report: Report) -> FrontSpec:
    """A front's indices, on/off and wall flags, rectangle bounds or admitted profile points."""
    p = part.params
    front = FrontSpec(part, index(p[0]), index(p[1]) if len(p) > 1 else 0)
    for key, _ in part.attributes:
        if key == "off":
            front.on = False
        elif key == "wallon":
            front.wall = True
        elif key == "walloff":
            front.wall = False
    if part.keyword == "frontrect":
        front.bottom = min(float(p[2]), 0.0) if len(p) > 2 else 0.0
        front.top = max(float(p[3]), 1.0) if len(p) > 3 else 1.0
    elif part.keyword == "fronttri":
        for value in p[2:]:
            _admit(front.points, v2(value), part, report)
    return front


def _admit(points: list[tuple[float, float]], v: tuple[float, float], part: n.BuildingPart,
           report: Report) -> None:
    """FrontTriangle::addVertex: keep bottom points then top points, each by increasing x."""
    x, y = v
    if x <= -EPS or x >= 1 + EPS or EPS <= y <= 1 - EPS:
        report(f"[FrontTriangle::addVertex] the ({_fmt(v)}) is out of bounds", part)
        return
    if any(veq(v, c) for c in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))):
        report(f"[FrontTriangle::addVertex] the vertex ({_fmt(v)}) is a corner of the front", part)
        return
    pos = len(points)
    for j, q in enumerate(points):
        if (q[0] > x and (q[1] < 0.5) == (y < 0.5)) or (q[1] > 0.5 and y < 0.5):
            pos = j
            break
    if pos > 0 and veq(points[pos - 1], v):
        report(f"[FrontTriangle::addVertex] two consecutive vertices ({_fmt(v)}) must not have the same value",
               part)
        return
    points.insert(pos, v)


# --------------------------------------------------------------------------------------- faces


@dataclass
class FaceSpec:
    """A face with its rectangle (normalised front coordinates) and its kind's parameters."""

    part: n.BuildingPart | None  # None for a tunnel's end face
    kind: str
    frm: tuple[float, float]
    to: tuple[float, float]
    depth: float = 0.0
    columns: int = 1
    rows: int = 1
    wall: bool = False
    # faceitem
    hole: bool = False
    hole_points: list[tuple[float, float]] = field(default_factory=list)
    displacement: tuple[float, float] = (0.0, 0.0)
    left: bool = True
    right: bool = False
    bottom: bool = True
    top: bool = False
    obj: n.Object | None = None
    # facearbour / facetunnel
    arbourdepth: float = 5.0
    columndepth: float = 0.1
    columnwidth: float = 0.2
    p1: float = 1.0
    p2: float = 0.5
    points: int = 7
    other_from: tuple[float, float] = (0.0, 0.0)
    other_to: tuple[float, float] = (0.0, 0.0)
    other_k: int = 0
    other_i: int = 0

    @property
    def filled(self) -> bool:
        """Whether its front cuts a hole for it: always, except a faceitem without wall."""
        return self.wall or self.kind != "faceitem"


_COLUMNS = {"leftcolumn": (True, False), "rightcolumn": (False, True), "bothcolumn": (True, True),
            "insidecolumn": (False, False)}
_ROWS = {"bottomrow": (True, False), "toprow": (False, True), "bothrow": (True, True),
         "insiderow": (False, False)}


def read_face(part: n.BuildingPart, user_object: n.Object | None, report: Report) -> FaceSpec:
    """A face's rectangle, depth and kind parameters with BOOGA's defaults and clamps."""
    p = part.params
    face = FaceSpec(part, part.keyword, v2(p[0]), v2(p[1]))
    face.depth = real_attr(part, "depth", 0.0)
    kind = part.keyword
    if kind in ("facearbour", "facetunnel"):
        face.wall = True
    if kind == "faceitem":
        face.columns = max(1, int(float(p[2])))
        face.rows = max(1, int(float(p[3])))
        face.obj = user_object
        for key, values in part.attributes:
            if key in ("wallon", "walloff"):  # `walloff` is registered with the wall-on class (§10.1)
                face.wall = True
            elif key == "hole":
                pts = points_attribute([v2(v) for v in values], "FaceItemAttrHole", part, report)
                if pts is None:
                    continue
                face.hole = face.wall = True
                face.hole_points = pts
            elif key == "displacement":
                face.displacement = v2(values[0])
            elif key in _COLUMNS:
                face.left, face.right = _COLUMNS[key]
            elif key in _ROWS:
                face.bottom, face.top = _ROWS[key]
    elif kind == "facearbour":
        face.columns = max(1, int(float(p[2])))
        face.arbourdepth = real_attr(part, "arbourdepth", 5.0)
        face.columndepth = real_attr(part, "columndepth", 0.1)
    elif kind == "facetunnel":
        face.other_from, face.other_to = v2(p[2]), v2(p[3])
        face.other_k, face.other_i = index(p[4]), index(p[5])
    if kind in ("facearbour", "facetunnel"):
        for key, _ in part.attributes:
            if key in ("wallon", "walloff"):
                face.wall = key == "wallon"
        face.columnwidth = real_attr(part, "columnwidth", 0.2)
        face.p1 = max(0.0, real_attr(part, "bezierparm1", 1.0))
        face.p2 = max(0.0, real_attr(part, "bezierparm2", 0.5))
        face.points = max(3, int(real_attr(part, "numberofpoints", 7.0)))
    return face
