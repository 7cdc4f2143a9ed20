"""The building expansion: every `building` subtree of a scene becomes ordinary nodes (lists,
polygons, triangles, extrusions, null objects) carrying the original's transforms and
textures, in the original's emission order (reference §3.1).

Tree shape, with the keywords that name the generated aggregates in pose paths:
`building` (the building's own transform and textures) holds `walls#0` (default walls) or a
null object at #0, then each child as `<keyword>#<i>` (`frontrect#1`, `roofpoint#2`, …) with
that part's own transform (front frame, T(0,0,−depth), T(0,0,height), snatch placement) and
textures; a front holds its wall `polygon` and its faces `<keyword>#<j>`; a face, roof or
bottom holds its subject (`list` or a primitive); face-item cells are `cell` instances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields, replace

from .. import nodes as n
from ..errors import BSDLError, BSDLStructureError, BSDLValueError, BSDLWarning
from . import bottoms, faces, roofs
from .emit import Emitter
from .fronts import front_wall
from .geometry import EPS, Matrix, SpikeError, front_frame, normal, translation
from .model import Building
from .parts import BOTTOMS, FACES, FRONTS, ROOFS, FrontSpec, is_building_object, read_building
from .roofplane import roofplane
from .snatch import snatch_transform

_ROOF_KINDS: dict[str, Callable] = {
    "roofflat": roofs.roofflat, "roofborder": roofs.roofborder, "rooflayer": roofs.rooflayer,
    "roofpoint": roofs.roofpoint, "roofplane": roofplane,
}


class BuildingSpikeError(BSDLValueError):
    """An offset across a 180° spike: the original exited with a fatal division by zero."""


class Expander:
    """One scene's expansion: rebuilt nodes memoised by identity (a define used many times is
    expanded once and stays shared), warnings collected in order."""

    def __init__(self, strict: bool = False) -> None:
        self.memo: dict[int, n.Object] = {}
        self.warnings: list[BSDLWarning] = []
        self.strict = strict

    def report(self, text: str, where: n.Node, category: type[BSDLError] = BSDLValueError) -> None:
        """Record one of BOOGA's messages as a warning at `where`'s location (raised if strict)."""
        warning = BSDLWarning(f"{where.keyword}: {text}", where.loc, category)
        if self.strict:
            raise warning.to_error()
        self.warnings.append(warning)

    # --------------------------------------------------------------------------- scene walk

    def rebuild(self, node: n.Object) -> n.Object:
        """`node` with every building below it expanded; the node itself if there is none."""
        done = self.memo.get(id(node))
        if done is not None:
            return done
        if isinstance(node, n.BuildingPart):
            result = self.building(node) if node.keyword == "building" else self.stray(node)
        else:
            result = node
            changes = {}
            for f in fields(node):
                value = getattr(node, f.name)
                if isinstance(value, n.Object):
                    new = self.rebuild(value)
                    if new is not value:
                        changes[f.name] = new
                elif isinstance(value, tuple) and value and isinstance(value[0], n.Object):
                    new_items = tuple(self.rebuild(v) for v in value)
                    if any(a is not b for a, b in zip(new_items, value, strict=True)):
                        changes[f.name] = new_items
            if changes:
                result = replace(node, **changes)
        self.memo[id(node)] = result
        return result

    def stray(self, part: n.BuildingPart) -> n.Object:
        """A building object outside any building: nothing to decompose against."""
        self.report("[BuildingObject::getSubject] no parent building", part, BSDLStructureError)
        return n.NullObject("nullobject", part.loc, name=part.name)

    # ----------------------------------------------------------------------------- building

    def building(self, part: n.BuildingPart) -> n.Object:
        """The expanded building: subject #0, then its children in BSDL order (§3.1)."""
        report = self.report
        spec = read_building(part, report)
        b = Building(spec, report)
        em = Emitter(part.loc, report, part)
        items: list[n.Object] = []
        try:
            if not spec.on:
                items.append(em.null())
            else:
                self.check(b)
                items.append(self.default_walls(b, em))
                children = list(part.items)
                built: list[n.Object | None] = [None] * len(children)
                # Snatches last: they ray-cast the finished roofs (any order that respects that
                # gives the same geometry, §3.1).
                for idx, child in enumerate(children):
                    if not _is_snatch(child):
                        built[idx] = self.child(b, child, idx + 1)
                roof_nodes = [] if b.flat else [built[idx] for idx, child in enumerate(children)
                                                 if isinstance(child, n.BuildingPart) and child.keyword in ROOFS]
                for idx, child in enumerate(children):
                    if _is_snatch(child):
                        built[idx] = self.snatch(b, child, idx + 1, roof_nodes)
                items += built
        except SpikeError as exc:
            raise BuildingSpikeError(f"building: {exc} (an outline turns back by 180°; the original exits here)",
                                     part.loc) from None
        # The building keeps the transform written on it (its parts' are replaced, §3.1).
        return replace(em.group("building", items, None, part), transform=part.transform)

    def check(self, b: Building) -> None:
        """Building::checkBuilding's warnings (nothing is corrected)."""
        part, P = b.part, b.polygons[0]
        if len(P) < 3:
            self.report("[Building::checkBuilding] degenerate building", part)
        if b.H <= EPS:
            self.report("[Building::checkBuilding] height is not positive", part)
        if normal(P)[2] <= 0:
            self.report("[Building::checkBuilding] orientation of the building is not positive", part)
        for hole in b.polygons[1:]:
            if normal(hole)[2] >= 0:
                self.report("[Building::checkBuilding] orientation of a hole is not negative", part)
                break
            if any(abs(h[2] - b.z0) > EPS for h in hole):
                self.report("[Building::checkBuilding] hole is not in the same plane as the buildings vertices",
                            part)
                break
        for child in part.items:
            if not is_building_object(child):
                self.report("[Building::checkBuilding] building has a non-BuildingObject", part,
                            BSDLStructureError)
            elif child.keyword in FACES:
                self.report("[Building::checkBuilding] building has a face which is not collected by a front",
                            part, BSDLStructureError)

    def default_walls(self, b: Building, em: Emitter) -> n.Object:
        """The building's subject: one wall per edge unless some front has a face (§3.4)."""
        if b.has_faces:
            return em.null()
        walls = []
        for i in range(len(b.polygons)):
            for k in range(len(b.polygons[i])):
                loop = b.front_polygon(i, k)
                if len(loop) > 2:
                    walls.append(em.polygon(loop))
        return em.group("walls#0", walls)

    def child(self, b: Building, child: n.Object, idx: int) -> n.Object:
        """One child of the building: a building object expanded, any other object as it is."""
        if not is_building_object(child):
            return self.rebuild(child)
        assert isinstance(child, n.BuildingPart)
        kw = child.keyword
        if kw in FRONTS:
            return self.front(b, b.front_by_part[id(child)], idx)
        if kw in BOTTOMS:
            return self.bottom(b, child, idx)
        if kw in ROOFS:
            return self.roof(b, child, idx)
        # a face directly in the building: no parent building
        em = Emitter(child.loc, self.report, child)
        self.report("[BuildingObject::getSubject] no parent building", child, BSDLStructureError)
        return replace(em.group(f"{kw}#{idx}", [em.null()], None, child), transform=child.transform)

    # ------------------------------------------------------------------------------ parts

    def front(self, b: Building, front: FrontSpec, idx: int) -> n.Object:
        """A front under its frame F(edge): wall (or null), then its faces and other objects."""
        part = front.part
        em = Emitter(part.loc, self.report, part)
        keyword = f"{part.keyword}#{idx}"
        if not b.valid(front.k, front.i):
            self.report(f"[Front::createSubject] front ({front.k},{front.i}) is out of bounds", part)
            subject, frame = em.null(), None
        elif b.flat or not front.on:
            subject, frame = em.null(), None
        else:
            frame = front_frame(*b.edge(front.k, front.i))
            subject = front_wall(b, front, em)
        items = [subject]
        if front.on:
            for j, grand in enumerate(part.items, start=1):
                if isinstance(grand, n.BuildingPart) and grand.keyword in FACES:
                    items.append(self.face(b, front, grand, j))
                else:
                    items.append(self.rebuild(grand))
        node = em.group(keyword, items, frame, part)
        return node if frame is not None else replace(node, transform=part.transform)

    def face(self, b: Building, front: FrontSpec, part: n.BuildingPart, idx: int) -> n.Object:
        """A face under T(0,0,-depth) in its front frame."""
        face = b.read_face(part)
        if face.obj is not None:
            face.obj = self.rebuild(face.obj)
        em = Emitter(part.loc, self.report, part)
        k, i = front.k, front.i
        keyword = f"{part.keyword}#{idx}"
        if not b.valid(k, i):
            self.report(f"[Face::createSubject] face of front ({k},{i}) is out of bounds", part)
            return replace(em.group(keyword, [em.null()], None, part), transform=part.transform)
        if b.flat:
            return replace(em.group(keyword, [em.null()], None, part), transform=part.transform)
        if face.kind == "facewall":
            subject = faces.facewall(b, face, k, i, em)
        elif face.kind == "faceitem":
            subject = faces.faceitem(b, face, front, k, i, em)
        elif face.kind == "facearbour":
            subject = faces.facearbour(b, face, k, i, em)
        else:
            subject = faces.facetunnel(b, face, front, k, i, em)
        return em.group(keyword, [subject], translation((0.0, 0.0, -face.depth)), part)

    def _lifted(self, b: Building, part: n.BuildingPart, idx: int, make: Callable[[Emitter], n.Object]) -> n.Object:
        """A roof or bottom: its subject under its own T(0,0,height) (or a null if H < EPS)."""
        em = Emitter(part.loc, self.report, part)
        keyword = f"{part.keyword}#{idx}"
        if b.flat:
            return replace(em.group(keyword, [em.null()], None, part), transform=part.transform)
        return em.group(keyword, [make(em)], translation((0.0, 0.0, roofs.height_of(part))), part)

    def roof(self, b: Building, part: n.BuildingPart, idx: int) -> n.Object:
        """A roof under T(0,0,height) (geometry in building coordinates)."""
        if part.keyword == "roofuser":
            return self._lifted(b, part, idx, lambda em: roofs.user_copy(part, b.z0 + b.H, em, self.rebuild))
        return self._lifted(b, part, idx, lambda em: _ROOF_KINDS[part.keyword](b, part, em))

    def bottom(self, b: Building, part: n.BuildingPart, idx: int) -> n.Object:
        """A bottom under T(0,0,height)."""
        if part.keyword == "bottomuser":
            return self._lifted(b, part, idx, lambda em: roofs.user_copy(part, b.z0, em, self.rebuild))
        make = bottoms.bottomflat if part.keyword == "bottomflat" else bottoms.bottomborder
        return self._lifted(b, part, idx, lambda em: make(b, part, em))

    def snatch(self, b: Building, part: n.BuildingPart, idx: int, roof_nodes: list[n.Object]) -> n.Object:
        """A snatch: a copy of its object at Rz(alpha)·T(hit) on the roofs, or a null."""
        em = Emitter(part.loc, self.report, part)
        keyword = f"{part.keyword}#{idx}"
        user = [c for c in part.items if not is_building_object(c)]
        transform: Matrix | None = None
        if not b.flat and roof_nodes:
            transform = snatch_transform(roof_nodes, (float(part.params[0][0]), float(part.params[0][1])),
                                         lambda text: self.report(text, part))
        if transform is None or not user:
            return replace(em.group(keyword, [em.null()], None, part), transform=part.transform)
        return em.group(keyword, [self.rebuild(user[-1])], transform, part)


def _is_snatch(node: n.Object) -> bool:
    return isinstance(node, n.BuildingPart) and node.keyword == "snatch"


def expand_buildings(scene: n.Scene, *, strict: bool = False) -> n.Scene:
    """The scene with every `building` turned into ordinary nodes (see the module docstring);
    the same object when the scene has no building. The original's messages are appended to
    the scene's warnings (`strict`: the first one is raised instead, as the parser's are); a
    fatal one raises a BSDLError."""
    ex = Expander(strict)
    objects = tuple(ex.rebuild(o) for o in scene.objects)
    if all(a is b for a, b in zip(objects, scene.objects, strict=True)) and not ex.warnings:
        return scene
    return replace(scene, objects=objects, warnings=tuple(scene.warnings) + tuple(ex.warnings))

