"""Bottoms (reference §7): bottomflat, bottomborder (plinth or cornice ring) and bottomuser, at
the footprint height; the bottom's own transform T(0,0,height) is set by the caller."""

from __future__ import annotations

from .. import nodes as n
from .emit import Emitter
from .geometry import EPS, ledge, offset
from .model import Building


def bottomflat(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """The footprint polygon with all building holes."""
    return em.polygon(b.polygon(0), b.polygons[1:])


def bottomborder(b: Building, part: n.BuildingPart, em: Emitter) -> n.Object:
    """The plinth slab (closed, or open: §10.4) and the border ring of width w."""
    L = w = hb = db = 0.0
    if len(part.params) == 4:
        L, w, hb, db = (float(x) for x in part.params)
    is_open = False
    for key, _ in part.attributes:
        if key in ("open", "close"):
            is_open = key == "open"
    P0 = ledge(L, b.polygon(0))
    items: list[n.Object] = []
    if not is_open:
        items.append(em.extrude(db, P0, [ledge(L, h) for h in b.polygons[1:]]))
    elif L > EPS + hb:  # sic: the ledge is compared with the border height (§10.4)
        items.append(em.extrude(db, P0, [b.polygon(0)]))
    if w > EPS:
        items.append(em.extrude(hb, P0, [offset(-w, P0)]))
    return em.group("list", items)
