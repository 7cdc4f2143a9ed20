"""Builder of the building system's keywords (building, front*, roof*, bottom*, face*, ...): each
becomes a BuildingPart, kept as parsed for the building expansion to turn into geometry."""

from __future__ import annotations

from ..keywords import KEYWORDS, KeywordSpec
from ..nodes import BuildingPart
from .core import Head, Item, SceneBuilder, _Children, _common, _obj, builds


@builds(*[k for k, s in KEYWORDS.items() if s.family == "building"])
def _building(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if spec.role == "attr":  # `depth`, a 3D-level keyword used inside face keywords
        return Item("attr", spec.name, head.written, head.loc, tuple(p))
    attrs = tuple((item.value, item.values) for item in state.attrs)
    node = BuildingPart(head.written, head.loc, params=tuple(p), attributes=attrs, items=tuple(state.objects),
                          **_common(state))
    return _obj(head, node)
