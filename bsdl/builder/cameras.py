"""Builders of the camera and its viewings (perspective, orthographic)."""

from __future__ import annotations

from ..errors import BSDLValueError
from ..keywords import KeywordSpec
from ..nodes import Camera, Viewing
from .core import EPS, Head, Item, SceneBuilder, _attr_value, _Children, _common, _cross, _length, _obj, _sub, builds


@builds("perspective", "orthographic")
def _viewing(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    fov_item = state.attr("fov")
    fov: tuple[float, ...] = (45.0,)
    if fov_item is not None:
        if any(v <= 0 for v in fov_item.values):
            b.warn("fov must be > 0 degrees", b.source_map.refine(fov_item.loc, fov_item.keyword), BSDLValueError)
        else:
            fov = tuple(fov_item.values)
    resolution = (512, 512)
    res_item = state.attr("resolution")
    if res_item is not None:
        w, h = res_item.values
        if w != int(w) or h != int(h):
            b.warn("non-integer resolution, rounded", b.source_map.refine(res_item.loc, res_item.keyword), BSDLValueError)
        if round(w) < 1 or round(h) < 1:
            b.warn("resolution must be at least 1x1", b.source_map.refine(res_item.loc, res_item.keyword), BSDLValueError)
        else:
            resolution = (int(round(w)), int(round(h)))
    eye = _attr_value(state, "eye", (0.0, -8.0, 0.0))
    lookat = _attr_value(state, "lookat", (0.0, 0.0, 0.0))
    up = _attr_value(state, "up", (0.0, 0.0, 1.0))
    view = _sub(lookat, eye)
    if _length(view) < EPS:
        b.warn("eye and lookat coincide: no view direction", head.where, BSDLValueError)
    elif _length(up) < EPS or _length(_cross(view, up)) < EPS * _length(view) * _length(up):
        b.warn("up is parallel to the view direction", head.where, BSDLValueError)
    node = Viewing(head.written, head.loc, eye=eye, lookat=lookat, up=up, fov=fov, resolution=resolution,
                     eyesep=_attr_value(state, "eyesep", 1.0), name=state.name)
    return Item("viewing", node, head.written, head.loc)


@builds("camera")
def _camera(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    viewing = state.viewings[-1] if state.viewings else Viewing("perspective", head.loc)
    if state.transform_given:
        b.warn("transforms on a camera have no effect in the original (it reads only eye, lookat and up); "
               "render-anim applies them unless --compat booga", head.where)
    node = Camera(head.written, head.loc, viewing=viewing, background=_attr_value(state, "background", (0.0, 0.0, 0.0)),
                    on=state.flag("on", "off", True), **_common(state))
    return _obj(head, node)
