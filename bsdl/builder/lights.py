"""Builders of the lights: pointLight, ambientLight and the general light."""

from __future__ import annotations

from ..errors import BSDLValueError
from ..keywords import KeywordSpec
from ..nodes import AmbientLight, GeneralLight, Light, PointLight
from .core import EPS, Head, Item, SceneBuilder, _attr_value, _Children, _common, _obj, _param_loc, _Rejected, builds


@builds("pointLight", "ambientLight", "light")
def _light(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    luminance, color = p
    if luminance < 0:
        raise _Rejected(f"specifier {spec.name}: luminance must be >= 0", _param_loc(head, 0))
    common = dict(luminance=luminance, color=color, on=state.flag("on", "off", True), **_common(state))
    if spec.name == "pointLight":
        radius = 1.0
        item = state.attr("radius")
        if item is not None:
            if item.values[0] < EPS:
                b.warn("pointLight radius below 1e-5 ignored", b.source_map.refine(item.loc, item.keyword), BSDLValueError)
            else:
                radius = item.values[0]
        node: Light = PointLight(head.written, head.loc, position=_attr_value(state, "position", (0.0, 0.0, 0.0)),
                                     radius=radius, **common)
    elif spec.name == "ambientLight":
        node = AmbientLight(head.written, head.loc, **common)
    else:
        node = GeneralLight(head.written, head.loc, items=tuple(state.objects), **common)
    return _obj(head, node)
