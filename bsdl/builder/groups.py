"""Builders of the groups: the aggregates (list, grid, triangleList, levelOfDetail, multiobject,
switch), the proxies (file, url) and the structural children `name` and `precision`.

A `file` proxy's scene is parsed by the parser through the builder's `load_file` (see
core.FileLoader), so the builder never imports the parser.
"""

from __future__ import annotations

import os

from ..errors import BSDLLimitError, BSDLStructureError, BSDLTypeError, BSDLUnsupportedError, BSDLValueError
from ..keywords import KeywordSpec
from ..nodes import (
    FileProxy,
    Grid,
    LevelOfDetail,
    List,
    MultiObject,
    Object,
    Switch,
    Triangle,
    TriangleList,
    UrlProxy,
    Vec3,
)
from ..signatures import convert
from .core import (
    EPS,
    Head,
    Item,
    SceneBuilder,
    _Children,
    _common,
    _length,
    _obj,
    _param_loc,
    _Rejected,
    _resolve_file,
    builds,
)


@builds("list")
def _list(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, List(head.written, head.loc, items=tuple(state.objects), **_common(state)))


@builds("grid", "triangleList")
def _grid(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    res = p[0] if p else (1.0, 1.0, 1.0)
    if any(round(x) < 1 for x in res):
        raise _Rejected(f"specifier {spec.name}: resolution components must be >= 1", _param_loc(head, 0))
    res = tuple(float(round(x)) for x in res)
    if spec.name == "triangleList":
        bad = [o for o in state.objects if not isinstance(o, Triangle)]
        for o in bad:
            b.warn_at(f"triangleList accepts only triangle objects, not {o.keyword}", o, BSDLStructureError)
        objs = tuple(o for o in state.objects if isinstance(o, Triangle))
        return _obj(head, TriangleList(head.written, head.loc, items=objs, resolution=res, **_common(state)))
    return _obj(head, Grid(head.written, head.loc, items=tuple(state.objects), resolution=res, **_common(state)))


@builds("levelOfDetail")
def _lod(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, LevelOfDetail(head.written, head.loc, items=tuple(state.objects), distances=tuple(p),
                                      **_common(state)))


@builds("multiobject")
def _multiobject(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) % 2:
        raise _Rejected("specifier multiobject: parameters come in (count, offset) pairs", head.where, BSDLTypeError,
                        hint="signature: multiobject (Real n1, Vector3D d1 [, Real n2, Vector3D d2 ...])")
    replicas: list[tuple[int, Vec3]] = []
    for i in range(0, len(p), 2):
        count, offset = convert(p[i], "R"), convert(p[i + 1], "V")
        loc = _param_loc(head, i)
        if count is None or offset is None:
            b.warn(f"multiobject: pair {i // 2 + 1} needs a Real count and a Vector3D offset", loc, BSDLTypeError)
        elif count <= 1 or _length(offset) < EPS:
            b.warn(f"multiobject: pair {i // 2 + 1} rejected (count must be > 1 and the offset non-zero)", loc,
                   BSDLValueError)
        else:
            replicas.append((int(count), offset))
    child = state.objects[-1] if state.objects else None
    return _obj(head, MultiObject(head.written, head.loc, replicas=tuple(replicas), child=child, **_common(state)))


@builds("switch")
def _switch(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def pick(name: str) -> Object | None:
        item = state.attr(name)
        return item.items[-1].value if item is not None and item.items else None

    return _obj(head, Switch(head.written, head.loc, on_object=pick("on"), off_object=pick("off"), **_common(state)))


@builds("file")
def _file(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    filename = p[0]
    path = _resolve_file(b, filename)
    content: Object | None = None
    if path is None:
        b.warn(f"file {filename} not found (looked in {b.scene_dir} and the working directory)", _param_loc(head, 0),
               BSDLValueError)
    elif ".wrl" in filename:  # as the original: any name containing .wrl is read as VRML 1.0
        b.includes.append(path)
        from ..vrml import read_vrml  # here: bsdl.vrml imports the builder's matrices (a cycle at import)

        content = List("list", head.loc, items=tuple(read_vrml(path, b.diagnostics)))
    elif os.path.abspath(path) in b.proxy_stack:
        raise _Rejected(f"file {filename} includes itself (recursive file proxy)", _param_loc(head, 0), BSDLLimitError)
    elif b.load_file is None:
        b.warn(f"file {filename}: not loaded (this builder was given no file loader)", _param_loc(head, 0),
               BSDLUnsupportedError)
    else:
        objects = b.load_file(path, b.table, b.diagnostics, b.proxy_stack)  # shares our names, as in the original
        b.includes.append(path)
        content = List("list", head.loc, items=tuple(objects))
    node = FileProxy(head.written, head.loc, filename=filename, path=path, content=content, **_common(state))
    return _obj(head, node)


@builds("url")
def _url(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    b.warn(f"url {p[0]}: network proxies are not fetched; it renders nothing", head.where, BSDLUnsupportedError)
    return _obj(head, UrlProxy(head.written, head.loc, url=p[0], **_common(state)))


@builds("name")
def _name(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return Item("name", p[0], head.written, head.loc)


@builds("precision")
def _precision(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < 0:
        raise _Rejected("specifier precision: must be >= 0", _param_loc(head, 0))
    return Item("precision", p[0], head.written, head.loc)
