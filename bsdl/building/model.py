"""One building being expanded: its polygons, its front objects with their faces, and the
derived loops every part reads (front lookup, top polygon, front polygon; reference §3.3)."""

from __future__ import annotations

from .. import nodes as n
from .geometry import EPS, Loop, Vec, add, length, remove_collinear, sub
from .parts import FACES, FRONTS, BuildingSpec, FaceSpec, FrontSpec, Report, objects, read_face, read_front


class Building:
    """The building's data as its parts see it (BOOGA's Building object)."""

    def __init__(self, spec: BuildingSpec, report: Report) -> None:
        self.part = spec.part
        self.H = spec.height
        self.polygons = spec.polygons
        self.z0 = spec.z0
        self.report = report
        # Front objects in object order, each with its face children (parsed once: fronts read their
        # faces' parameters for holes, tunnels read other fronts).
        self.fronts: list[FrontSpec] = []
        self.faces_of: dict[int, list[FaceSpec]] = {}
        self.face_of: dict[int, FaceSpec] = {}
        for child in self.part.items:
            if isinstance(child, n.BuildingPart) and child.keyword in FRONTS:
                front = read_front(child, report)
                self.fronts.append(front)
                faces = []
                for grand in child.items:
                    if isinstance(grand, n.BuildingPart) and grand.keyword in FACES:
                        face = self.read_face(grand)
                        faces.append(face)
                self.faces_of[id(front)] = faces
        self.front_by_part = {id(f.part): f for f in self.fronts}

    def read_face(self, part: n.BuildingPart) -> FaceSpec:
        """The parsed face of a face part (read once, shared by fronts and tunnels)."""
        face = self.face_of.get(id(part))
        if face is None:
            user = objects(part)
            face = read_face(part, user[-1] if user else None, self.report)
            self.face_of[id(part)] = face
        return face

    @property
    def has_faces(self) -> bool:
        """Whether any front object has a face child (then there are no default walls)."""
        return any(self.faces_of[id(f)] for f in self.fronts)

    def polygon(self, i: int) -> Loop:
        """Polygon i (0: footprint, then the holes); empty for an invalid index."""
        return self.polygons[i] if 0 <= i < len(self.polygons) else []

    def valid(self, k: int, i: int) -> bool:
        """Whether (k, i) names an edge of a polygon."""
        return 0 <= i < len(self.polygons) and 0 <= k < len(self.polygons[i])

    def edge(self, k: int, i: int) -> tuple[Vec, Vec]:
        """The end points of edge (k, i)."""
        P = self.polygons[i]
        return P[k], P[(k + 1) % len(P)]

    def edge_length(self, k: int, i: int) -> float:
        """The length X of edge (k, i)."""
        a, b = self.edge(k, i)
        return length(sub(b, a))

    def front(self, i: int, k: int) -> FrontSpec | None:
        """The first `fronttri` on edge (k, i), else the first `frontrect` (never a `front`)."""
        for kind in ("fronttri", "frontrect"):
            for f in self.fronts:
                if f.kind == kind and f.k == k and f.i == i:
                    return f
        return None

    def any_front(self, k: int, i: int) -> FrontSpec | None:
        """A tunnel's other front: fronttri, then frontrect, then any other front object."""
        found = self.front(i, k)
        if found is None:
            found = next((f for f in self.fronts if f.k == k and f.i == i), None)
        return found

    def _profile(self, v: Vec, u: Vec, points: list[tuple[float, float]]) -> Loop:
        return [add(v, (u[0] * px, u[1] * px, self.H * py)) for px, py in points]

    def top(self, i: int) -> Loop:
        """The top polygon of polygon i: its vertices lifted by H plus the peaks of its fronts."""
        P = self.polygon(i)
        out: Loop = []
        for k, v in enumerate(P):
            out.append(add(v, (0.0, 0.0, self.H)))
            front = self.front(i, k)
            if front is not None:
                u = sub(P[(k + 1) % len(P)], v)
                out += self._profile(v, u, front.top_points())
        return remove_collinear(out)

    def front_polygon(self, i: int, k: int) -> Loop:
        """The default wall of edge (k, i) in building coordinates."""
        a, b = self.edge(k, i)
        front = self.front(i, k)
        if front is not None:
            loop = self._profile(a, sub(b, a), front.outline())
        else:
            loop = [a, b, add(b, (0.0, 0.0, self.H)), add(a, (0.0, 0.0, self.H))]
        return remove_collinear(loop)

    @property
    def flat(self) -> bool:
        """Height below EPS: every part but the default walls decomposes to nothing."""
        return self.H < EPS
