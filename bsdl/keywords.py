"""The BSDL 3D keyword registry: every keyword and attribute of the reference with its signature.

This is the data half of BOOGA's `BSDLParserInit.C` registrations; `bsdl/builder/` holds the
behaviour. Roles say what a built specifier is, `accepts` what a keyword takes as children.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .signatures import Signature


@dataclass(frozen=True, slots=True)
class AttrSpec:
    """An attribute (lives in the namespace `3D::<keyword>`); `block` says what its block holds."""

    name: str
    signatures: tuple[Signature, ...]
    block: str | None = None  # "material", "object", "curve", "nurbs"
    repeatable: bool = False


@dataclass(frozen=True, slots=True)
class KeywordSpec:
    """A 3D-level keyword: its role, positional signatures, attributes and accepted children."""

    name: str
    family: str
    role: str  # object, material, transform, viewing, action, name, precision, attr
    signatures: tuple[Signature, ...]
    attrs: dict[str, AttrSpec] = field(default_factory=dict)
    accepts: frozenset[str] = frozenset()
    max_objects: int | None = 0  # 0 none, None any, n at most n (the last n win)
    ignore_params: bool = False


def _sig(*alternatives: str) -> tuple[Signature, ...]:
    return tuple(Signature.parse(a) for a in alternatives) or (Signature(()),)


def _attr(name: str, *sig: str, block: str | None = None, repeatable: bool = False) -> AttrSpec:
    return AttrSpec(name, _sig(*sig) if sig else (Signature(()),), block, repeatable)


def _attrs(*specs: AttrSpec) -> dict[str, AttrSpec]:
    return {a.name: a for a in specs}


OBJECT_CHILDREN = frozenset({"material", "transform", "name"})
PRIMITIVE_CHILDREN = OBJECT_CHILDREN | {"precision"}
FN = "S:function? R:start? R:end? R:step?"
ON_OFF = (_attr("on"), _attr("off"))
NURBS_EVAL = (_attr("evaluation", "S:method"), _attr("diameter", "R:diameter"))
COLOR_ATTRS = {
    "ambient": _attr("ambient", "C:colour"),
    "diffuse": _attr("diffuse", "C:colour"),
    "specular": _attr("specular", "C:colour"),
}

KEYWORDS: dict[str, KeywordSpec] = {}


def _kw(name: str, family: str, role: str, sig: tuple[Signature, ...], attrs: dict[str, AttrSpec] | None = None,
        accepts: frozenset[str] = OBJECT_CHILDREN, max_objects: int | None = 0, ignore_params: bool = False) -> None:
    KEYWORDS[name] = KeywordSpec(name, family, role, sig, attrs or {}, accepts, max_objects, ignore_params)


# transforms
_kw("translate", "transform", "transform", _sig("V:offset"), accepts=frozenset())
_kw("scale", "transform", "transform", _sig("V:factors"), accepts=frozenset())
_kw("rotate", "transform", "transform", _sig("R:angle V:axis"), accepts=frozenset())
_kw("rotateX", "transform", "transform", _sig("R:angle"), accepts=frozenset())
_kw("rotateY", "transform", "transform", _sig("R:angle"), accepts=frozenset())
_kw("rotateZ", "transform", "transform", _sig("R:angle"), accepts=frozenset())
_kw("matrix", "transform", "transform", _sig("M:rows"), accepts=frozenset())
_kw("transform", "transform", "transform", _sig(""), accepts=frozenset({"transform"}))

# materials (textures)
MATERIAL_CHILDREN = frozenset({"transform", "name"})
_kw("constant", "material", "material", _sig("C:colour?"), accepts=MATERIAL_CHILDREN)
_kw("matte", "material", "material", _sig(""), _attrs(COLOR_ATTRS["ambient"], COLOR_ATTRS["diffuse"]), MATERIAL_CHILDREN)
_kw("phong", "material", "material", _sig(""),
    _attrs(*COLOR_ATTRS.values(), _attr("specpow", "R:exponent")), MATERIAL_CHILDREN)
_kw("whitted", "material", "material", _sig(""),
    _attrs(COLOR_ATTRS["ambient"], COLOR_ATTRS["diffuse"], _attr("reflectivity", "R:reflectivity"),
           _attr("transparency", "R:transparency"), _attr("refractionIndex", "R:index")),
    frozenset())
_kw("checker", "material", "material", _sig(""),
    _attrs(_attr("even", block="material"), _attr("odd", block="material")), MATERIAL_CHILDREN)
_kw("texture", "material", "material", _sig(""), accepts=MATERIAL_CHILDREN | {"material"})
_kw("shader", "material", "material", _sig("S:program A:argument*"), accepts=MATERIAL_CHILDREN)
_kw("polygonmapper", "material", "material",
    _sig("S:image? R:xratio? R:yratio? R:beta? 2:displacement? V:normal?"),
    _attrs(COLOR_ATTRS["ambient"], COLOR_ATTRS["specular"], _attr("specpow", "R:exponent"),
           _attr("reflectivity", "R:reflectivity")), MATERIAL_CHILDREN)

# camera and viewings
_kw("camera", "camera", "object", _sig(""),
    _attrs(_attr("background", "C:colour"), *ON_OFF), frozenset({"viewing", "transform", "material", "name"}))
VIEWING_ATTRS = _attrs(
    _attr("eye", "V:position"), _attr("lookat", "V:position"), _attr("up", "V:direction"),
    _attr("fov", "R:horizontal R:vertical?"), _attr("resolution", "R:width R:height"), _attr("eyesep", "R:separation"),
)
_kw("perspective", "camera", "viewing", _sig(""), VIEWING_ATTRS, frozenset({"name"}))
_kw("orthographic", "camera", "viewing", _sig(""), VIEWING_ATTRS, frozenset({"name"}))

# lights
_kw("pointLight", "light", "object", _sig("R:luminance C:colour"),
    _attrs(_attr("position", "V:position"), _attr("radius", "R:radius"), *ON_OFF))
_kw("ambientLight", "light", "object", _sig("R:luminance C:colour"), _attrs(*ON_OFF))
_kw("light", "light", "object", _sig("R:luminance C:colour"), _attrs(*ON_OFF), OBJECT_CHILDREN | {"object"}, None)

# primitives
OPEN_CLOSE = _attrs(_attr("open"), _attr("close"))
HOLE = _attrs(_attr("hole", "V:vertex+", repeatable=True))
_kw("sphere", "primitive", "object", _sig("R:radius V:centre"), accepts=PRIMITIVE_CHILDREN)
_kw("box", "primitive", "object", _sig("V:corner V:opposite"), accepts=PRIMITIVE_CHILDREN)
_kw("cylinder", "primitive", "object", _sig("R:radius V:start V:end"), OPEN_CLOSE, PRIMITIVE_CHILDREN)
_kw("cone", "primitive", "object", _sig("R:start_radius V:start R:end_radius V:end"), OPEN_CLOSE, PRIMITIVE_CHILDREN)
_kw("disc", "primitive", "object", _sig("R:radius V:centre V:normal"), accepts=PRIMITIVE_CHILDREN)
_kw("torus", "primitive", "object", _sig("R:swept_radius R:tube_radius V:centre V:normal"), accepts=PRIMITIVE_CHILDREN)
_kw("triangle", "primitive", "object",
    _sig("V:v1 V:v2 V:v3", "V:v1 V:n1 V:v2 V:n2 V:v3 V:n3"), accepts=PRIMITIVE_CHILDREN)
_kw("polygon", "primitive", "object", _sig("V:vertex+"), HOLE, PRIMITIVE_CHILDREN)
_kw("polyextrude", "primitive", "object", _sig("R:height V:vertex+"), HOLE, PRIMITIVE_CHILDREN)
_kw("text", "primitive", "object", _sig("R:height R:radius S:text"), _attrs(_attr("font", "S:font")), PRIMITIVE_CHILDREN)
_kw("beziercurve", "primitive", "object", _sig("R:radius V:p0 V:p1 V:p2 V:p3"), accepts=PRIMITIVE_CHILDREN)
_kw("interpolationcurve", "primitive", "object", _sig("R:radius V:point+"), accepts=PRIMITIVE_CHILDREN)
_kw("bezierpatch", "primitive", "object", _sig("V:control_point*"), accepts=PRIMITIVE_CHILDREN)
_kw("nullobject", "primitive", "object", _sig(""), accepts=PRIMITIVE_CHILDREN)

# NURBS
_kw("nurbs", "nurbs", "object", _sig("S:type"),
    _attrs(_attr("uknots", "R:degree R:knot*"), _attr("vknots", "R:degree R:knot*"), _attr("vectors", "A:item+"),
           _attr("weights", "R:item+"), *NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbscircle", "nurbs", "object", _sig("R:radius V:centre V:normal"), _attrs(*NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbsline", "nurbs", "object", _sig("V:start V:end"), _attrs(*NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbspolyline", "nurbs", "object", _sig("V:point+"), _attrs(*NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbssquare", "nurbs", "object", _sig("R:length V:centre V:normal"), _attrs(*NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbssphere", "nurbs", "object", _sig("R:radius V:centre"), accepts=PRIMITIVE_CHILDREN)
_kw("nurbstorus", "nurbs", "object", _sig("R:swept_radius R:tube_radius V:centre V:normal"), accepts=PRIMITIVE_CHILDREN)
_kw("nurbsinterpolation", "nurbs", "object", _sig(""),
    _attrs(_attr("datapoints", "A:item+"), *NURBS_EVAL), PRIMITIVE_CHILDREN)
_kw("nurbsrevolution", "nurbs", "object", _sig(""), _attrs(_attr("section", block="nurbs")), PRIMITIVE_CHILDREN)
for _name in ("nurbssweeping", "nurbsswinging"):
    _kw(_name, "nurbs", "object", _sig(""),
        _attrs(_attr("section", block="nurbs"), _attr("path", block="nurbs")), PRIMITIVE_CHILDREN)

# aggregates and proxies
GROUP_CHILDREN = OBJECT_CHILDREN | {"object"}
_kw("list", "aggregate", "object", _sig(""), accepts=GROUP_CHILDREN, max_objects=None)
_kw("grid", "aggregate", "object", _sig("V:resolution"), accepts=GROUP_CHILDREN, max_objects=None)
_kw("levelOfDetail", "aggregate", "object", _sig("R:distance+"), accepts=GROUP_CHILDREN, max_objects=None)
_kw("triangleList", "aggregate", "object", _sig("V:resolution?"), accepts=GROUP_CHILDREN, max_objects=None)
_kw("multiobject", "aggregate", "object", _sig("A:count_and_offset+"), accepts=GROUP_CHILDREN, max_objects=1)
_kw("switch", "aggregate", "object", _sig(""),
    _attrs(_attr("on", block="object"), _attr("off", block="object")), OBJECT_CHILDREN)
_kw("file", "proxy", "object", _sig("S:filename"))
_kw("url", "proxy", "object", _sig("S:url"))
_kw("name", "structure", "name", _sig("S:name"), accepts=frozenset())
_kw("precision", "structure", "precision", _sig("R:precision"), accepts=frozenset())

# animation
_kw("action", "animation", "action", _sig("R:startframe R:endframe R:times? R:wait?"),
    _attrs(
        _attr("scalefactor", "V:factor " + FN), _attr("shearfactor", "2:factor " + FN),
        _attr("direction", "V:offset " + FN), _attr("alpha", "R:angle " + FN), _attr("morphing", "R:value " + FN),
        _attr("cycling", FN), _attr("center", "V:centre"), _attr("axis", "V:axis"),
        _attr("tumblepath", FN, block="curve"), _attr("tumblecenter", block="curve"),
        _attr("tumbledirection", block="curve"),
    ), frozenset())
ANIMATION_CHILDREN = GROUP_CHILDREN | {"action"}
for _name in ("grow", "move", "shear", "turn", "tumble"):
    _kw(_name, "animation", "object", _sig("A:ignored*"), _attrs(*ON_OFF), ANIMATION_CHILDREN, 1, True)
_kw("cycle", "animation", "object", _sig("A:ignored*"), _attrs(*ON_OFF), ANIMATION_CHILDREN, None, True)
_kw("morph", "animation", "object", _sig("A:ignored*"), _attrs(*ON_OFF), ANIMATION_CHILDREN, None, True)

# building system: parsed into BuildingPart nodes (geometry is later work)
_B_HEIGHT = _attr("height", "R:height")
_B_LEDGE = _attr("ledgeoff")
_B_WALL = (_attr("wallon"), _attr("walloff"))
_B_FACE = (_attr("numberofpoints", "R:count"), *_B_WALL, _attr("bezierparm1", "R:value"),
           _attr("bezierparm2", "R:value"), _attr("columnwidth", "R:width"))
_kw("building", "building", "object", _sig("R:height V:footprint+"),
    _attrs(_attr("hole", "V:vertex+", repeatable=True), _attr("off")), GROUP_CHILDREN, None)
_kw("bottomborder", "building", "object", _sig("", "R:ledge R:border_width R:border_height R:border_depth"),
    _attrs(_B_HEIGHT, _attr("open"), _attr("close")))
_kw("bottomflat", "building", "object", _sig(""), _attrs(_B_HEIGHT))
_kw("bottomuser", "building", "object", _sig(""), _attrs(_B_HEIGHT), GROUP_CHILDREN, 1)
_kw("roofborder", "building", "object", _sig("", "R:ledge R:border_width R:border_height R:border_depth"),
    _attrs(_B_HEIGHT))
_kw("roofflat", "building", "object", _sig("R:ledge?"), _attrs(_B_HEIGHT))
_kw("rooflayer", "building", "object", _sig("V:layer*"), _attrs(_B_HEIGHT, _B_LEDGE))
_kw("roofplane", "building", "object", _sig("R:ledge R:angle"), _attrs(_B_HEIGHT, _B_LEDGE))
_kw("roofpoint", "building", "object", _sig("R:ledge V:point*"), _attrs(_B_HEIGHT, _B_LEDGE))
_kw("roofuser", "building", "object", _sig(""), _attrs(_B_HEIGHT), GROUP_CHILDREN, 1)
_kw("snatch", "building", "object", _sig("2:position"), accepts=GROUP_CHILDREN, max_objects=1)
_kw("front", "building", "object", _sig("R:front R:polygon?"), _attrs(_attr("off")), GROUP_CHILDREN, None)
_kw("frontrect", "building", "object", _sig("R:front R:polygon? R:bottom? R:top?"),
    _attrs(*_B_WALL, _attr("off")), GROUP_CHILDREN, None)
_kw("fronttri", "building", "object", _sig("R:front R:polygon? 2:point*"),
    _attrs(*_B_WALL, _attr("off")), GROUP_CHILDREN, None)
_kw("facewall", "building", "object", _sig("2:from 2:to"), accepts=OBJECT_CHILDREN | {"attr"})
_kw("facetunnel", "building", "object",
    _sig("2:from 2:to 2:other_from 2:other_to R:front R:polygon"), _attrs(*_B_FACE),
    OBJECT_CHILDREN | {"attr"})
_kw("facearbour", "building", "object", _sig("2:from 2:to R:columns"),
    _attrs(*_B_FACE, _attr("columndepth", "R:depth"), _attr("arbourdepth", "R:depth")), OBJECT_CHILDREN | {"attr"})
_kw("faceitem", "building", "object", _sig("2:from 2:to R:columns R:rows"),
    _attrs(_attr("displacement", "2:offset"), _attr("hole", "2:vertex*", repeatable=True), *_B_WALL,
           *(_attr(n) for n in ("leftcolumn", "rightcolumn", "bothcolumn", "insidecolumn",
                                "bottomrow", "toprow", "bothrow", "insiderow"))),
    OBJECT_CHILDREN | {"attr", "object"}, 1)
_kw("depth", "building", "attr", _sig("R:depth"), accepts=frozenset())

THREE_D = "3D"
GLOBAL = ""
