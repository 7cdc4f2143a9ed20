"""A VRML 1.0 ASCII reader for BSDL's `file "name.wrl"` proxy.

The original parsed a proxy whose name contains `.wrl` as VRML 1.0 and turned it into BOOGA
objects; this module does the same, returning BSDL nodes (bsdl.nodes) that the proxy contains.
What it keeps: grouping (Separator, Group, TransformSeparator, Switch, LOD, WWWAnchor),
DEF/USE, Material and MaterialBinding, the transforms, Sphere, Cube, Cylinder, Cone and
Coordinate3 + IndexedFaceSet, and the lights. Cameras, textures, text, lines and points are read
and dropped with one warning per node type. VRML materials become `phong` with specpow 0, as in
the original (booga-shading.md §15).

Lights, as the original's VRML reader makes them (framework/component/src/VRMLYacc.y and
VRMLObject.C): every PointLight, SpotLight and DirectionalLight becomes a BSDL point light at a
literal position (the VRML transforms do not move it), luminance = intensity, radius 1; a
SpotLight is a point light at its location (direction, dropOffRate and cutOffAngle unused); a
DirectionalLight is a point light at -100000 x direction with a sphere of radius 100000. **A
file without a light that is on gets four white point lights** of luminance 1 at
(1e5, 1e5, 1e5), (-1e5, 1e5, -1e5), (-1e5, -1e5, 1e5) and (1e5, -1e5, -1e5), appended after its
shapes. They sit in the proxy like any object, so they light the whole scene the proxy is in:
on average one extra unit of Kd-weighted light on every matte and phong surface
(proxies/file3d's oracle picture: 86.3 % of its pixels within 3/255 without them, 99.98 % with).

Transforms accumulate in the children's order, each acting on the shapes after it: in the
column-vector convention of bsdl.nodes (p_world = M @ p) the current matrix becomes M @ T.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from . import nodes as n
from .builder.matrices import matmul, rotation, scaling, translation
from .errors import (
    BSDLError,
    BSDLLimitError,
    BSDLNameError,
    BSDLSyntaxError,
    BSDLTypeError,
    BSDLUnsupportedError,
    BSDLValueError,
    Diagnostics,
    Loc,
    decode_source,
)

# Deeper nesting than this is junk, refused before Python's own recursion limit trips.
_MAX_DEPTH = 200
# DEF/USE can multiply shapes exponentially (a USE of a node full of USEs): refuse beyond this.
_MAX_SHAPES = 1_000_000

# Field kinds.
_FLOAT, _LONG, _VEC3, _ROT, _MATRIX, _ENUM, _BITMASK, _MFFLOAT, _MFLONG, _MFVEC3, _STRING, _BOOL = range(12)

_BINDINGS = ("DEFAULT", "OVERALL", "PER_PART", "PER_PART_INDEXED", "PER_FACE", "PER_FACE_INDEXED",
             "PER_VERTEX", "PER_VERTEX_INDEXED")
_ENUMS: dict[tuple[str, str], tuple[str, ...]] = {
    ("MaterialBinding", "value"): _BINDINGS,
    ("Separator", "renderCulling"): ("ON", "OFF", "AUTO"),
    ("WWWAnchor", "map"): ("NONE", "POINT"),
}
_BITMASKS: dict[tuple[str, str], tuple[str, ...]] = {
    ("Cylinder", "parts"): ("SIDES", "TOP", "BOTTOM", "ALL"),
    ("Cone", "parts"): ("SIDES", "BOTTOM", "ALL"),
}

# Supported node types: their fields and whether they have children.
_FIELDS: dict[str, dict[str, int]] = {
    "Separator": {"renderCulling": _ENUM},
    "Group": {},
    "TransformSeparator": {},
    "Switch": {"whichChild": _LONG},
    "LOD": {"range": _MFFLOAT, "center": _VEC3},
    "WWWAnchor": {"name": _STRING, "description": _STRING, "map": _ENUM},
    "Material": {"ambientColor": _MFVEC3, "diffuseColor": _MFVEC3, "specularColor": _MFVEC3,
                 "emissiveColor": _MFVEC3, "shininess": _MFFLOAT, "transparency": _MFFLOAT},
    "MaterialBinding": {"value": _ENUM},
    "Transform": {"translation": _VEC3, "rotation": _ROT, "scaleFactor": _VEC3, "scaleOrientation": _ROT,
                  "center": _VEC3},
    "Translation": {"translation": _VEC3},
    "Rotation": {"rotation": _ROT},
    "Scale": {"scaleFactor": _VEC3},
    "MatrixTransform": {"matrix": _MATRIX},
    "Sphere": {"radius": _FLOAT},
    "Cube": {"width": _FLOAT, "height": _FLOAT, "depth": _FLOAT},
    "Cylinder": {"parts": _BITMASK, "radius": _FLOAT, "height": _FLOAT},
    "Cone": {"parts": _BITMASK, "bottomRadius": _FLOAT, "height": _FLOAT},
    "Coordinate3": {"point": _MFVEC3},
    "IndexedFaceSet": {"coordIndex": _MFLONG, "materialIndex": _MFLONG, "normalIndex": _MFLONG,
                       "textureCoordIndex": _MFLONG},
    "PointLight": {"on": _BOOL, "intensity": _FLOAT, "color": _VEC3, "location": _VEC3},
    "SpotLight": {"on": _BOOL, "intensity": _FLOAT, "color": _VEC3, "location": _VEC3, "direction": _VEC3,
                  "dropOffRate": _FLOAT, "cutOffAngle": _FLOAT},
    "DirectionalLight": {"on": _BOOL, "intensity": _FLOAT, "color": _VEC3, "direction": _VEC3},
}
_LIGHTS = {"PointLight", "SpotLight", "DirectionalLight"}
# The original's stand-ins for lights it cannot model (VRMLObject.C): how far away a directional
# light is put (along -direction) and the radius of its sphere ("very big").
_FAR = 100000.0
# A file without a light that is on gets these ("some nice lights", VRMLYacc.y), luminance 1, white.
_DEFAULT_LIGHTS = ((_FAR, _FAR, _FAR), (-_FAR, _FAR, -_FAR), (-_FAR, -_FAR, _FAR), (_FAR, -_FAR, -_FAR))
_GROUPS = {"Separator", "Group", "TransformSeparator", "Switch", "LOD", "WWWAnchor"}
# Read and dropped: the cameras (the original keeps them and adds a default one to a file without
# one; they matter only where no camera of the scene comes first in its document order), and what
# BOOGA's VRML reader itself ignores.
_IGNORED = {"PerspectiveCamera", "OrthographicCamera", "Info", "ShapeHints", "Normal", "NormalBinding", "Texture2",
            "Texture2Transform", "TextureCoordinate2", "AsciiText", "FontStyle", "IndexedLineSet", "PointSet",
            "WWWInline"}

_DEFAULT_MATERIAL: dict[str, tuple] = {
    "ambientColor": ((0.2, 0.2, 0.2),),
    "diffuseColor": ((0.8, 0.8, 0.8),),
    "specularColor": ((0.0, 0.0, 0.0),),
}

_TOKEN = re.compile(r'(?P<ws>[ \t\r\n]+)|(?P<comment>#[^\n]*)|(?P<str>"(?:\\.|[^"\\])*")'
                    r'|(?P<punct>[{}\[\](),|])|(?P<word>[^ \t\r\n{}\[\](),|"#]+)|(?P<bad>")', re.S)


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # "word", "str", "punct", "eof"
    text: str
    loc: Loc


@dataclass(slots=True)
class _VNode:
    type: str
    loc: Loc
    fields: dict[str, tuple[Any, Loc]] = field(default_factory=dict)
    children: list[_VNode] = field(default_factory=list)


def _tokenize(text: str, path: str) -> list[_Tok]:
    tokens: list[_Tok] = []
    line, line_start = 1, 0
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        start = m.start()
        loc = Loc(path, line, start - line_start + 1)
        if kind == "bad":
            raise BSDLSyntaxError("unterminated string", loc)
        if kind in ("word", "str", "punct"):
            tokens.append(_Tok(kind, m.group(), loc))
        newlines = m.group().count("\n")
        if newlines:  # whitespace and strings may span lines
            line += newlines
            line_start = m.start() + m.group().rindex("\n") + 1
    tokens.append(_Tok("eof", "", Loc(path, line, len(text) - line_start + 1)))
    return tokens


class _Parser:
    """Recursive descent over the tokens: nodes with their fields and children, DEF/USE resolved."""

    def __init__(self, tokens: list[_Tok], diagnostics: Diagnostics) -> None:
        self.tokens = tokens
        self.pos = 0
        self.defs: dict[str, _VNode] = {}
        self.diagnostics = diagnostics
        self.warned: set[str] = set()

    def peek(self) -> _Tok:
        return self.tokens[self.pos]

    def next(self) -> _Tok:
        tok = self.tokens[self.pos]
        if tok.kind != "eof":
            self.pos += 1
        return tok

    def expect(self, text: str, what: str) -> _Tok:
        tok = self.next()
        if tok.text != text or tok.kind != "punct":
            raise self.unexpected(tok, what)
        return tok

    @staticmethod
    def unexpected(tok: _Tok, what: str) -> BSDLSyntaxError:
        shown = "end of file" if tok.kind == "eof" else repr(tok.text)
        return BSDLSyntaxError(f"unexpected {shown}: expected {what}", tok.loc)

    def parse_file(self) -> list[_VNode]:
        out: list[_VNode] = []
        while self.peek().kind != "eof":
            node = self.parse_node(0)
            if node is not None:
                out.append(node)
        return out

    def parse_node(self, depth: int) -> _VNode | None:
        """One node (None for an ignored one); DEF binds it after it is read, USE shares it."""
        if depth > _MAX_DEPTH:
            raise BSDLLimitError(f"VRML nodes nested deeper than {_MAX_DEPTH}", self.peek().loc)
        tok = self.next()
        if tok.kind != "word":
            raise self.unexpected(tok, "a node type, DEF or USE")
        if tok.text == "USE":
            name = self.next()
            if name.kind != "word":
                raise self.unexpected(name, "a DEF name after USE")
            if name.text not in self.defs:
                raise BSDLNameError(f"USE {name.text}: no node was DEFined with that name before", name.loc)
            return self.defs[name.text]
        def_name: str | None = None
        if tok.text == "DEF":
            name = self.next()
            if name.kind != "word":
                raise self.unexpected(name, "a name after DEF")
            def_name = name.text
            tok = self.next()
            if tok.kind != "word":
                raise self.unexpected(tok, "a node type after DEF " + def_name)
        node = self.parse_body(tok, depth)
        if def_name is not None and node is not None:
            self.defs[def_name] = node
        return node

    def parse_body(self, type_tok: _Tok, depth: int) -> _VNode | None:
        kind = type_tok.text
        if kind in _IGNORED:
            self.expect("{", f"'{{' after {kind}")
            self.skip_block()
            if kind not in self.warned:
                self.warned.add(kind)
                self.diagnostics.warn(f"VRML {kind} nodes are ignored (no geometry or material from them)",
                                      type_tok.loc, BSDLUnsupportedError)
            return None
        if kind not in _FIELDS:
            raise BSDLNameError(f"unknown VRML 1.0 node type {kind!r}", type_tok.loc)
        specs = _FIELDS[kind]
        node = _VNode(kind, type_tok.loc)
        self.expect("{", f"'{{' after {kind}")
        while True:
            tok = self.peek()
            if tok.kind == "punct" and tok.text == "}":
                self.next()
                return node
            if tok.kind != "word":
                raise self.unexpected(tok, f"a field of {kind} or '}}'")
            if tok.text in specs:
                self.next()
                node.fields[tok.text] = (self.parse_value(kind, tok.text, specs[tok.text]), tok.loc)
            elif kind in _GROUPS:
                child = self.parse_node(depth + 1)
                if child is not None:
                    node.children.append(child)
            else:
                raise BSDLTypeError(f"{kind} has no field {tok.text!r}", tok.loc,
                                    hint="fields: " + (", ".join(specs) or "none"))

    def skip_block(self) -> None:
        """Skip an ignored node's body up to its matching brace."""
        depth = 1
        while depth:
            tok = self.next()
            if tok.kind == "eof":
                raise self.unexpected(tok, "'}'")
            if tok.kind == "punct" and tok.text in "{}":
                depth += 1 if tok.text == "{" else -1

    # ---------------------------------------------------------------------------- values

    def number(self, integer: bool = False) -> float:
        tok = self.next()
        try:
            if tok.kind != "word":
                raise ValueError
            value = float(int(tok.text, 0)) if integer else float(tok.text)
        except ValueError:
            raise self.unexpected(tok, "an integer" if integer else "a number") from None
        if not math.isfinite(value):
            raise BSDLValueError(f"number {tok.text!r} is not finite", tok.loc)
        return value

    def numbers(self, count: int) -> tuple[float, ...]:
        return tuple(self.number() for _ in range(count))

    def multi(self, read: Any) -> tuple:  # noqa: ANN401 - a reader of one value
        """An MF field: one value, or `[v, v, ...]` with optional commas."""
        tok = self.peek()
        if not (tok.kind == "punct" and tok.text == "["):
            return (read(),)
        self.next()
        out = []
        while True:
            tok = self.peek()
            if tok.kind == "punct" and tok.text == "]":
                self.next()
                return tuple(out)
            if tok.kind == "punct" and tok.text == "," and out:
                self.next()
                continue
            out.append(read())

    def parse_value(self, node: str, name: str, kind: int) -> Any:  # noqa: ANN401 - depends on kind
        if kind == _FLOAT:
            return self.number()
        if kind == _BOOL:  # SFBool: TRUE / FALSE or 1 / 0
            tok = self.next()
            if tok.kind == "word" and tok.text in ("TRUE", "FALSE", "1", "0"):
                return tok.text in ("TRUE", "1")
            raise self.unexpected(tok, "TRUE or FALSE")
        if kind == _LONG:
            return int(self.number(integer=True))
        if kind in (_VEC3, _ROT, _MATRIX):
            return self.numbers({_VEC3: 3, _ROT: 4, _MATRIX: 16}[kind])
        if kind == _MFFLOAT:
            return self.multi(self.number)
        if kind == _MFLONG:
            return self.multi(lambda: int(self.number(integer=True)))
        if kind == _MFVEC3:
            return self.multi(lambda: self.numbers(3))
        if kind == _STRING:
            tok = self.next()
            if tok.kind == "str":
                return tok.text[1:-1]
            if tok.kind == "word":
                return tok.text
            raise self.unexpected(tok, "a string")
        if kind == _ENUM:
            return self.enum_word(_ENUMS[(node, name)], f"{node}.{name}")
        # _BITMASK: one name, or `(A | B ...)`
        allowed = _BITMASKS[(node, name)]
        tok = self.peek()
        if not (tok.kind == "punct" and tok.text == "("):
            return frozenset({self.enum_word(allowed, f"{node}.{name}")})
        self.next()
        names = {self.enum_word(allowed, f"{node}.{name}")}
        while True:
            tok = self.next()
            if tok.kind == "punct" and tok.text == ")":
                return frozenset(names)
            if not (tok.kind == "punct" and tok.text == "|"):
                raise self.unexpected(tok, "'|' or ')'")
            names.add(self.enum_word(allowed, f"{node}.{name}"))

    def enum_word(self, allowed: tuple[str, ...], what: str) -> str:
        tok = self.next()
        if tok.kind != "word":
            raise self.unexpected(tok, f"a value of {what}")
        if tok.text not in allowed:
            raise BSDLValueError(f"{what}: {tok.text!r} is not one of {', '.join(allowed)}", tok.loc)
        return tok.text


# --------------------------------------------------------------------------------- evaluation


@dataclass(slots=True)
class _State:
    matrix: n.Mat4 = n.IDENTITY
    material: dict[str, tuple] = field(default_factory=lambda: dict(_DEFAULT_MATERIAL))
    binding: str = "DEFAULT"
    coords: tuple[n.Vec3, ...] = ()

    def copy(self) -> _State:
        return _State(self.matrix, self.material, self.binding, self.coords)


def _rot(r: tuple[float, ...]) -> n.Mat4:
    """SFRotation (axis x y z, angle in radians); a zero axis (VRML's 0 0 1 0 aside) is no turn."""
    m = rotation(math.degrees(r[3]), (r[0], r[1], r[2]))
    return n.IDENTITY if m is None else m


def _inverse_rot(r: tuple[float, ...]) -> n.Mat4:
    return _rot((r[0], r[1], r[2], -r[3]))


def _transform_matrix(node: _VNode) -> n.Mat4:
    f = {k: v for k, (v, _) in node.fields.items()}
    if node.type == "Translation":
        return translation(f.get("translation", (0.0, 0.0, 0.0)))
    if node.type == "Rotation":
        return _rot(f.get("rotation", (0.0, 0.0, 1.0, 0.0)))
    if node.type == "Scale":
        return scaling(f.get("scaleFactor", (1.0, 1.0, 1.0)))
    if node.type == "MatrixTransform":
        m = f.get("matrix", n.IDENTITY)
        # VRML writes the matrix in the row-vector convention (translation in the last row).
        return tuple(m[c * 4 + r] for r in range(4) for c in range(4))
    # Transform: T * C * R * SR * S * -SR * -C (VRML 1.0 spec), in the column convention.
    t = f.get("translation", (0.0, 0.0, 0.0))
    c = f.get("center", (0.0, 0.0, 0.0))
    r = f.get("rotation", (0.0, 0.0, 1.0, 0.0))
    sr = f.get("scaleOrientation", (0.0, 0.0, 1.0, 0.0))
    s = f.get("scaleFactor", (1.0, 1.0, 1.0))
    m = translation(t)
    for part in (translation(c), _rot(r), _rot(sr), scaling(s), _inverse_rot(sr), translation((-c[0], -c[1], -c[2]))):
        m = matmul(m, part)
    return m


class _Evaluator:
    """Walks the parsed nodes with VRML 1.0's traversal state and emits BSDL shapes."""

    def __init__(self, diagnostics: Diagnostics) -> None:
        self.diagnostics = diagnostics
        self.out: list[n.Object] = []
        self.visits = 0
        # One Phong per (Material state, value index), shared by the shapes that use it: renderers
        # key their texture caches on the objects. The state dict is kept alive with its Phong, so
        # its id cannot be reused while the entry exists.
        self.phongs: dict[tuple[int, int], tuple[dict, n.Phong]] = {}
        self.has_light = False  # a light that is on was read: no default lights (VRMLYacc.y's myHasLight)
        self.warned: set[str] = set()

    def children(self, nodes: list[_VNode], state: _State) -> None:
        for node in nodes:
            self.visit(node, state)

    def visit(self, node: _VNode, state: _State) -> None:
        self.visits += 1
        if self.visits > _MAX_SHAPES:  # DEF/USE chains multiply visits even where they emit nothing
            raise BSDLLimitError(f"VRML file makes more than {_MAX_SHAPES} node visits (DEF/USE multiplied)", node.loc)
        kind = node.type
        f = {k: v for k, (v, _) in node.fields.items()}
        if kind in ("Separator", "WWWAnchor"):
            self.children(node.children, state.copy())
        elif kind == "LOD":  # the ray tracer has no viewer distance: the most detailed child
            self.children(node.children[:1], state.copy())
        elif kind == "Group":
            self.children(node.children, state)
        elif kind == "TransformSeparator":
            saved = state.matrix
            self.children(node.children, state)
            state.matrix = saved
        elif kind == "Switch":
            which = f.get("whichChild", -1)
            if which == -3:  # SO_SWITCH_ALL
                self.children(node.children, state)
            elif 0 <= which < len(node.children):
                self.visit(node.children[which], state)
        elif kind == "Material":
            material = dict(_DEFAULT_MATERIAL)
            material.update({k: v for k, v in f.items() if k in _DEFAULT_MATERIAL and v})
            state.material = material
        elif kind == "MaterialBinding":
            state.binding = f.get("value", "DEFAULT")
        elif kind == "Coordinate3":
            state.coords = f.get("point", ((0.0, 0.0, 0.0),))
        elif kind in ("Transform", "Translation", "Rotation", "Scale", "MatrixTransform"):
            state.matrix = matmul(state.matrix, _transform_matrix(node))
        elif kind in _LIGHTS:
            self.light(node, f)
        else:
            self.shape(node, f, state)

    # ------------------------------------------------------------------------------- lights

    def light(self, node: _VNode, f: dict[str, Any]) -> None:
        """A VRML light as the original's point light: at its literal location (the current
        transform is not applied), luminance = intensity; a directional light far away along
        -direction with a sphere of radius 100000, as the original models it."""
        on = f.get("on", True)
        self.has_light |= on
        radius = 1.0
        if node.type == "DirectionalLight":
            d = f.get("direction")
            # The original's default (no direction field) is (0, 100000, 0), not VRML's -z.
            position = (0.0, _FAR, 0.0) if d is None else tuple(-_FAR * c + 0.0 for c in d)
            radius = _FAR
            self.warn_once(node, "VRML DirectionalLight is, as in the original, a point light at 100000 x -direction "
                                 "whose white sphere has radius 100000 (it may cover the model)")
        else:
            position = f.get("location", (0.0, 1.0, 0.0))
            if node.type == "SpotLight":
                self.warn_once(node, "VRML SpotLight is, as in the original, a point light at its location "
                                     "(direction, dropOffRate and cutOffAngle unused)")
        self.emit_light(node.loc, position, radius, f.get("intensity", 1.0), f.get("color", (1.0, 1.0, 1.0)), on)

    def emit_light(self, loc: Loc, position: n.Vec3, radius: float, luminance: float, color: n.Vec3,
                   on: bool) -> None:
        self.out.append(n.PointLight("pointLight", loc, position=tuple(position), radius=radius,
                                     luminance=luminance, color=tuple(color), on=on))

    def default_lights(self, loc: Loc) -> None:
        """The four lights the original adds to a file without a light that is on."""
        if not self.has_light:
            for position in _DEFAULT_LIGHTS:
                self.emit_light(loc, position, 1.0, 1.0, (1.0, 1.0, 1.0), True)

    def warn_once(self, node: _VNode, message: str) -> None:
        if node.type not in self.warned:
            self.warned.add(node.type)
            self.diagnostics.warn(message, node.loc, BSDLUnsupportedError)

    # ------------------------------------------------------------------------------- shapes

    def phong(self, state: _State, index: int, loc: Loc) -> n.Phong:
        key = (id(state.material), index)
        if key in self.phongs:
            return self.phongs[key][1]

        def pick(name: str) -> n.Vec3:
            values = state.material[name]
            return values[index] if 0 <= index < len(values) else values[0]

        phong = n.Phong("phong", loc, ambient=pick("ambientColor"), diffuse=pick("diffuseColor"),
                        specular=pick("specularColor"), specpow=0)
        self.phongs[key] = (state.material, phong)
        return phong

    def per_part(self, state: _State) -> bool:
        return state.binding in ("PER_PART", "PER_PART_INDEXED", "PER_FACE", "PER_FACE_INDEXED")

    def emit(self, cls: type, loc: Loc, state: _State, index: int, **params: Any) -> None:  # noqa: ANN401
        if len(self.out) >= _MAX_SHAPES:
            raise BSDLLimitError(f"VRML file makes more than {_MAX_SHAPES} shapes (DEF/USE multiplied)", loc)
        keyword = cls.__name__.lower()
        self.out.append(cls(keyword, loc, transform=state.matrix, materials=(self.phong(state, index, loc),),
                            **params))

    def shape(self, node: _VNode, f: dict[str, Any], state: _State) -> None:
        loc, kind = node.loc, node.type
        split = self.per_part(state)
        if kind == "Sphere":
            self.emit(n.Sphere, loc, state, 0, radius=f.get("radius", 1.0))
        elif kind == "Cube":
            w, h, d = (f.get(k, 2.0) / 2 for k in ("width", "height", "depth"))
            if not split:
                self.emit(n.Box, loc, state, 0, corner1=(-w, -h, -d), corner2=(w, h, d))
                return
            # Per-face materials: the six faces in VRML's order front, back, left, right, top, bottom.
            faces = (((-w, -h, d), (w, -h, d), (w, h, d), (-w, h, d)),
                     ((w, -h, -d), (-w, -h, -d), (-w, h, -d), (w, h, -d)),
                     ((-w, -h, -d), (-w, -h, d), (-w, h, d), (-w, h, -d)),
                     ((w, -h, d), (w, -h, -d), (w, h, -d), (w, h, d)),
                     ((-w, h, d), (w, h, d), (w, h, -d), (-w, h, -d)),
                     ((-w, -h, -d), (w, -h, -d), (w, -h, d), (-w, -h, d)))
            for i, face in enumerate(faces):
                self.emit(n.Polygon, loc, state, i, vertices=face)
        elif kind in ("Cylinder", "Cone"):
            self.round_shape(node, f, state, split)
        elif kind == "IndexedFaceSet":
            self.face_set(node, f, state)

    def round_shape(self, node: _VNode, f: dict[str, Any], state: _State, split: bool) -> None:
        cylinder = node.type == "Cylinder"
        parts = set(f.get("parts", {"ALL"}))
        if "ALL" in parts:
            parts = {"SIDES", "TOP", "BOTTOM"} if cylinder else {"SIDES", "BOTTOM"}
        r = f.get("radius" if cylinder else "bottomRadius", 1.0)
        h = f.get("height", 2.0) / 2
        start, end = (0.0, -h, 0.0), (0.0, h, 0.0)
        caps = {"TOP", "BOTTOM"} if cylinder else {"BOTTOM"}
        whole = parts == caps | {"SIDES"} and not split
        if "SIDES" in parts:
            if cylinder:
                self.emit(n.Cylinder, node.loc, state, 0, radius=r, start=start, end=end, closed=whole)
            else:
                self.emit(n.Cone, node.loc, state, 0, start_radius=r, start=start, end_radius=0.0, end=end,
                          closed=whole)
        if whole:
            return
        # Part indices as in VRML: sides 0, then top 1 and bottom 2 (a cone's bottom is 1).
        if "TOP" in parts:
            self.emit(n.Disc, node.loc, state, 1 if split else 0, radius=r, center=end, normal=(0.0, 1.0, 0.0))
        if "BOTTOM" in parts:
            index = (2 if cylinder else 1) if split else 0
            self.emit(n.Disc, node.loc, state, index, radius=r, center=start, normal=(0.0, -1.0, 0.0))

    def face_set(self, node: _VNode, f: dict[str, Any], state: _State) -> None:
        indices = f.get("coordIndex", (0,))
        index_loc = node.fields.get("coordIndex", (None, node.loc))[1]
        material_index = f.get("materialIndex", (-1,))
        faces: list[list[int]] = [[]]
        for i in indices:
            if i == -1:
                faces.append([])
            elif 0 <= i < len(state.coords):
                faces[-1].append(i)
            else:
                raise BSDLValueError(f"IndexedFaceSet: coordIndex {i} is outside the {len(state.coords)} points "
                                     "of the current Coordinate3", index_loc)
        faces = [face for face in faces if face]
        indexed = state.binding in ("PER_PART_INDEXED", "PER_FACE_INDEXED")
        short = 0
        for k, face in enumerate(faces):
            if len(face) < 3:
                short += 1
                continue
            if indexed:
                mat = material_index[k] if k < len(material_index) else -1
            else:
                mat = k if self.per_part(state) else 0
            points = tuple(state.coords[i] for i in face)
            if len(points) == 3:
                self.emit(n.Triangle, node.loc, state, mat, vertices=points)
            else:
                self.emit(n.Polygon, node.loc, state, mat, vertices=points)
        if short:
            self.diagnostics.warn(f"IndexedFaceSet: {short} face(s) with fewer than 3 points dropped", node.loc,
                                  BSDLValueError)


def read_vrml(path: str, diagnostics: Diagnostics) -> list[n.Object]:
    """Parse the VRML 1.0 ASCII file at `path` into BSDL objects (each shape with its world-in-file
    transform and a phong material, the lights as point lights, the original's four default
    lights last where the file has no light that is on); warnings go to `diagnostics`.

    Raises a BSDLError subclass, with file, line and column, for an unreadable file, a wrong
    header, a syntax error, an unknown node type or a bad field."""
    try:
        with open(path, "rb") as fh:
            text = decode_source(fh.read())
    except OSError as exc:
        raise BSDLError(f"cannot read VRML file {path}: {exc.strerror}", Loc(path, 0, 0)) from None
    first = text.split("\n", 1)[0].rstrip("\r")
    if not re.match(r"#VRML V1\.0 ascii(\s|$)", first):
        hint = "VRML 2.0 / VRML97 files are not supported" if first.startswith("#VRML V2.0") else None
        raise BSDLSyntaxError("not a VRML 1.0 file: the first line must be '#VRML V1.0 ascii'", Loc(path, 1, 1),
                              hint=hint)
    tokens = _tokenize(text, path)
    try:
        roots = _Parser(tokens, diagnostics).parse_file()
        evaluator = _Evaluator(diagnostics)
        # The file's top level behaves as one Separator (files often hold several root nodes).
        evaluator.children(roots, _State())
        evaluator.default_lights(Loc(path, 1, 1))
    except RecursionError:
        raise BSDLLimitError("VRML file too deeply nested to process", Loc(path, 0, 0)) from None
    return evaluator.out
