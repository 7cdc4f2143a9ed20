"""The ordinary scene nodes a building decomposes into (BOOGA's Polygon3D, Triangle3D,
PolygonExtrude, List3D, Shared3D, NullObject3D), made with the checks those classes apply."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from .. import nodes as n
from ..errors import Loc
from .geometry import Matrix, Vec, from_mat4, multiply, to_mat4, translation
from .parts import Report


class Emitter:
    """Makes generated nodes at one source location (the building part they come from)."""

    def __init__(self, loc: Loc, report: Report, where: n.Node) -> None:
        self.loc = loc
        self.report = report
        self.where = where

    def holes(self, holes: Sequence[Sequence[Vec]]) -> tuple[tuple[Vec, ...], ...]:
        """Polygon3D::addHole: a hole with fewer than 3 vertices is rejected."""
        kept = []
        for h in holes:
            if len(h) < 3:
                self.report("[Polygon3D::addHole] hole has less then 3 vertices", self.where)
            else:
                kept.append(tuple(h))
        return tuple(kept)

    def polygon(self, vertices: Sequence[Vec], holes: Sequence[Sequence[Vec]] = ()) -> n.Polygon:
        """A generated Polygon3D (vertices kept as given)."""
        return n.Polygon("polygon", self.loc, vertices=tuple(vertices), holes=self.holes(holes))

    def extrude(self, height: float, vertices: Sequence[Vec], holes: Sequence[Sequence[Vec]] = ()) -> n.PolyExtrude:
        """A generated PolygonExtrude (extruded along +z by `height`)."""
        return n.PolyExtrude("polyextrude", self.loc, height=height, vertices=tuple(vertices),
                             holes=self.holes(holes))

    def triangle(self, a: Vec, b: Vec, c: Vec) -> n.Triangle:
        """A generated Triangle3D (vertex order kept)."""
        return n.Triangle("triangle", self.loc, vertices=(a, b, c))

    def null(self) -> n.NullObject:
        """A generated NullObject3D leaf."""
        return n.NullObject("nullobject", self.loc)

    def group(self, keyword: str, items: Sequence[n.Object], transform: Matrix | None = None,
              part: n.Object | None = None) -> n.List:
        """A generated List3D; `part` lends it its textures and name (a building object's list)."""
        return n.List(keyword, self.loc, transform=to_mat4(transform) if transform else n.IDENTITY,
                      materials=part.materials if part is not None else (),
                      name=part.name if part is not None else None, items=tuple(items))

    def shared(self, keyword: str, target: n.Object, transform: Matrix) -> n.Instance:
        """A generated Shared3D instance of `target` at `transform`."""
        return n.Instance(keyword, self.loc, transform=to_mat4(transform), target=target)


def moved(obj: n.Object, shift: Sequence[float]) -> n.Object:
    """A copy of a user object with T(shift) added to its own transform (own := own * T)."""
    return replace(obj, transform=to_mat4(multiply(from_mat4(obj.transform), translation(shift))))
