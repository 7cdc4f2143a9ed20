"""Builders of the materials (textures): constant, matte, phong, whitted, checker, texture,
shader and polygonmapper, with the checks of their attributes."""

from __future__ import annotations

from typing import Any

from ..errors import BSDLStructureError, BSDLValueError
from ..keywords import KeywordSpec
from ..nodes import Checker, Constant, Material, Matte, Phong, PolygonMapper, Shader, TextureList, Whitted
from .core import Head, Item, SceneBuilder, _attr_value, _Children, _param_loc, _resolve_file, builds


def _material_base(state: _Children) -> dict[str, Any]:
    return {"transform": state.transform, "name": state.name}


def _unit_interval(b: SceneBuilder, state: _Children, name: str, default: float) -> float:
    item = state.attr(name)
    if item is None:
        return default
    value = item.values[0]
    if not 0.0 <= value <= 1.0:
        b.warn(f"set {name} within [0..1]", b.source_map.refine(item.loc, item.keyword), BSDLValueError)
        return default
    return value


def _specpow(b: SceneBuilder, state: _Children, default: int) -> int:
    item = state.attr("specpow")
    if item is None:
        return default
    value = item.values[0]
    if value < 1 or value != int(value):
        b.warn(f'failed constraint "integer >= 1" for 1. argument of specpow (got {value:g})', b.source_map.refine(item.loc, item.keyword), BSDLValueError)
        return default
    return int(value)


@builds("constant")
def _constant(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    color = p[0] if p else (0.0, 0.0, 0.0)
    return Item("material", Constant(head.written, head.loc, color=color, **_material_base(state)), head.written, head.loc)


@builds("matte")
def _matte(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = Matte(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                   diffuse=_attr_value(state, "diffuse", (1.0, 0.0, 0.0)), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("phong")
def _phong(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = Phong(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                   diffuse=_attr_value(state, "diffuse", (0.0, 0.0, 0.0)),
                   specular=_attr_value(state, "specular", (0.0, 0.0, 0.0)),
                   specpow=_specpow(b, state, 0), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("whitted")
def _whitted(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = Whitted(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                     diffuse=_attr_value(state, "diffuse", (0.0, 0.0, 0.0)),
                     reflectivity=_unit_interval(b, state, "reflectivity", 0.0),
                     transparency=_unit_interval(b, state, "transparency", 0.0),
                     refraction_index=_attr_value(state, "refractionIndex", 1.0))
    return Item("material", node, head.written, head.loc)


@builds("checker")
def _checker(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def side(name: str) -> Material | None:
        item = state.attr(name)
        if item is None or not item.items:
            b.warn(f"checker without {name} texture (the original crashes when a ray hits such a cell)",
                   head.where, BSDLStructureError)
            return None
        if len(item.items) > 1:
            b.warn(f"{name} takes one texture; the last one is used", b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
        return item.items[-1].value

    node = Checker(head.written, head.loc, even=side("even"), odd=side("odd"), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("texture")
def _texture(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = TextureList(head.written, head.loc, items=tuple(state.materials), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("shader")
def _shader(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    program = p[0]
    path = _resolve_file(b, program)
    if path is None:
        b.warn(f"shader program {program} not found (looked in {b.scene_dir} and the working directory)",
               _param_loc(head, 0), BSDLValueError)
    node = Shader(head.written, head.loc, program=program, program_path=path, arguments=tuple(p[1:]),
                    **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("polygonmapper")
def _polygonmapper(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    image = p[0] if p else None
    path = _resolve_file(b, image) if image else None
    if image and path is None:
        b.warn(f"image {image} not found (looked in {b.scene_dir} and the working directory)", _param_loc(head, 0),
               BSDLValueError)
    fields = dict(zip(("xratio", "yratio", "beta", "displacement", "normal"), p[1:]))
    if state.attr("ambient") is None:
        b.warn("polygonmapper without ambient: the original left it uninitialised; using [0,0,0]", head.where)
    node = PolygonMapper(head.written, head.loc, image=image, image_path=path,
                           ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                           specular=_attr_value(state, "specular", (0.0, 0.0, 0.0)),
                           specpow=_specpow(b, state, 1), reflectivity=_unit_interval(b, state, "reflectivity", 0.0),
                           **fields, **_material_base(state))
    return Item("material", node, head.written, head.loc)
