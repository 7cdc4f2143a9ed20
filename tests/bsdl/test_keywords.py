"""Every keyword family of bsdl/keywords.py (reference 4-11): what each builds, defaults,
validation, children, definitions and instances, attribute lookup."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import bsdl
from bsdl import nodes as n
from bsdl.info import derived_fov, first_camera, iter_nodes
from bsdl.keywords import KEYWORDS

ORIGIN = "[0,0,0]"


@pytest.fixture
def parse_scene(write_scene):  # noqa: ANN001, ANN201 - conftest's fixture, for the language alone
    """parse_scene(text, name=..., **options) -> Scene, stopping after the language: building
    parts stay BuildingPart nodes (their expansion is tested in test_building_*.py)."""

    def parse(text: str, name: str = "scene.bsdl3", **options: object) -> bsdl.Scene:
        return bsdl.parse(write_scene(text, name), expand=False, **options)

    return parse


def apply(m: n.Mat4, p: tuple[float, float, float]) -> tuple[float, ...]:
    """A node transform (row-major 4x4, column-vector convention) applied to a point."""
    v = (*p, 1.0)
    return tuple(sum(m[r * 4 + c] * v[c] for c in range(4)) for r in range(3))


def messages(scene: bsdl.Scene) -> list[str]:
    return [w.message for w in scene.warnings]


def one(parse_scene, body: str) -> tuple[n.Object | None, list[str]]:
    """Parse `using 3D;` + body; return the only top-level object (or None) and the messages."""
    scene = parse_scene(f"using 3D;\n{body}\n")
    assert len(scene.objects) <= 1
    return (scene.objects[0] if scene.objects else None), messages(scene)


def keywords_in(scene: bsdl.Scene) -> set[str]:
    """Keywords of every node in the scene, including materials, viewings and actions."""
    found: set[str] = set()

    def material(m: n.Material | None) -> None:
        if m is None:
            return
        found.add(m.keyword)
        if isinstance(m, n.TextureList):
            for x in m.items:
                material(x)
        if isinstance(m, n.Checker):
            material(m.even)
            material(m.odd)

    for node, _ in iter_nodes(scene.objects):
        found.add(node.keyword)
        for m in node.materials:
            material(m)
        if isinstance(node, n.Camera) and node.viewing is not None:
            found.add(node.viewing.keyword)
        if isinstance(node, n.Animation):
            found.update(a.keyword for a in node.actions)
        if isinstance(node, n.BuildingPart):
            found.update(name for name, _ in node.attributes)
            found.update(part.keyword for part, _ in iter_nodes(node.items))
        for attr in ("section", "path"):
            if isinstance(getattr(node, attr, None), n.Node):
                found.add(getattr(node, attr).keyword)
    return found


# ------------------------------------------------------------------------------ every keyword

S = "sphere(1, [0,0,0])"
SNIPPETS: dict[str, str] = {
    "translate": f"{S} {{ translate [1,2,3]; }};",
    "scale": f"{S} {{ scale [1,2,3]; }};",
    "rotate": f"{S} {{ rotate (30, [1,1,0]); }};",
    "rotateX": f"{S} {{ rotateX 30; }};",
    "rotateY": f"{S} {{ rotateY 30; }};",
    "rotateZ": f"{S} {{ rotateZ 30; }};",
    "matrix": f"{S} {{ matrix [[1,0,0],[0,2,0],[0,0,1]]; }};",
    "transform": f"{S} {{ transform {{ translate [1,0,0]; }}; }};",
    "constant": f"{S} {{ constant [1,1,1]; }};",
    "matte": f"{S} {{ matte {{ diffuse [0,1,0]; }}; }};",
    "phong": f"{S} {{ phong {{ specpow 10; }}; }};",
    "whitted": f"{S} {{ whitted {{ reflectivity 0.5; }}; }};",
    "checker": f"{S} {{ checker {{ even {{ matte; }}; odd {{ constant; }}; }}; }};",
    "texture": f"{S} {{ texture {{ matte; }}; }};",
    "shader": f'{S} {{ shader ("prog.bsl", 1); }};',
    "polygonmapper": f"{S} {{ polygonmapper {{ ambient [.1,.1,.1]; }}; }};",
    "camera": "camera { perspective { eye [0,-5,1]; }; };",
    "perspective": "camera { perspective { eye [0,-5,1]; }; };",
    "orthographic": "camera { orthographic { eye [0,-5,1]; }; };",
    "pointLight": "pointLight (1, [1,1,1]) { position [0,0,10]; };",
    "ambientLight": "ambientLight (0.3, [1,1,1]);",
    "light": f"light (1, [1,1,1]) {{ {S}; }};",
    "sphere": f"{S};",
    "box": "box([0,0,0], [1,1,1]);",
    "cylinder": "cylinder(1, [0,0,0], [0,0,1]);",
    "cone": "cone(1, [0,0,0], 0.5, [0,0,1]);",
    "disc": "disc(1, [0,0,0], [0,0,1]);",
    "torus": "torus(2, 0.5, [0,0,0], [0,0,1]);",
    "triangle": "triangle([0,0,0], [1,0,0], [0,1,0]);",
    "polygon": "polygon([0,0,0], [1,0,0], [0,1,0]);",
    "polyextrude": "polyextrude(1, [0,0,0], [1,0,0], [0,1,0]);",
    "text": 'text(10, 1, "BSDL");',
    "beziercurve": "beziercurve(0.1, [0,0,0], [1,0,0], [1,1,0], [0,1,0]);",
    "interpolationcurve": "interpolationcurve(0.1, [0,0,0], [1,0,0], [1,1,0]);",
    "bezierpatch": "bezierpatch([0,0,0], [1,0,0], [0,1,0], [1,1,0]);",
    "nullobject": "nullobject;",
    "nurbs": 'nurbs "curve" { uknots (3,0,0,0,1,1,1); vectors (4,[0,0,0],[1,0,0],[1,1,0],[0,1,0]); };',
    "nurbscircle": "nurbscircle(1, [0,0,0], [0,0,1]);",
    "nurbsline": "nurbsline([0,0,0], [1,0,0]);",
    "nurbspolyline": "nurbspolyline([0,0,0], [1,0,0], [1,1,0]);",
    "nurbssquare": "nurbssquare(1, [0,0,0], [0,0,1]);",
    "nurbssphere": "nurbssphere(1, [0,0,0]);",
    "nurbstorus": "nurbstorus(2, 0.5, [0,0,0], [0,0,1]);",
    "nurbsinterpolation": "nurbsinterpolation { datapoints (3, [0,0,0], [1,0,0], [1,1,0]); };",
    "nurbsrevolution": 'nurbsrevolution { section { nurbs "curve" { uknots (1,0,1); vectors (2,[1,0,0],[1,0,1]); }; }; };',
    "nurbssweeping": 'nurbssweeping { section { nurbs "curve" { uknots (1,0,1); vectors (2,[1,0,0],[1,0,1]); }; }; '
    'path { nurbs "curve" { uknots (1,0,1); vectors (2,[0,0,0],[0,1,0]); }; }; };',
    "nurbsswinging": 'nurbsswinging { section { nurbs "curve" { uknots (1,0,1); vectors (2,[1,0,0],[1,0,1]); }; }; '
    'path { nurbs "curve" { uknots (1,0,1); vectors (2,[0,0,0],[0,1,0]); }; }; };',
    "list": f"list {{ {S}; }};",
    "grid": f"grid([2,2,2]) {{ {S}; }};",
    "levelOfDetail": f"levelOfDetail(10) {{ {S}; }};",
    "triangleList": "triangleList { triangle([0,0,0], [1,0,0], [0,1,0]); };",
    "multiobject": f"multiobject(3, [1,0,0]) {{ {S}; }};",
    "switch": f"switch {{ on {{ {S}; }}; }};",
    "file": 'file "other.bsdl3";',
    "url": 'url "http://example.org/scene.bsdl3";',
    "name": f'{S} {{ name "ball"; }};',
    "precision": f"{S} {{ precision 0.1; }};",
    "action": f"grow {{ action (0, 10) {{ scalefactor [2,2,2]; }}; {S}; }};",
    "grow": f"grow {{ action (0, 10) {{ scalefactor [2,2,2]; }}; {S}; }};",
    "move": f"move {{ action (0, 10) {{ direction [1,0,0]; }}; {S}; }};",
    "shear": f"shear {{ action (0, 10) {{ shearfactor [1,0]; }}; {S}; }};",
    "turn": f"turn {{ action (0, 10) {{ alpha 90; }}; {S}; }};",
    "tumble": "tumble { action (0, 10) { tumblepath { interpolationcurve(0.1, [0,0,0], [1,0,0], [1,1,0]); }; }; "
    f"{S}; }};",
    "cycle": f"cycle {{ action (0, 3, 0) {{ cycling; }}; {S}; box([0,0,0], [1,1,1]); }};",
    "morph": f"morph {{ action (0, 10) {{ morphing 1; }}; {S}; sphere(2, [0,0,0]); }};",
    "building": "building (10, [0,0,0], [10,0,0], [10,10,0], [0,10,0]) { roofflat; };",
    "bottomborder": "building (10, [0,0,0], [10,0,0], [10,10,0]) { bottomborder (1, 1, 1, 1); };",
    "bottomflat": "building (10, [0,0,0], [10,0,0], [10,10,0]) { bottomflat { height 1; }; };",
    "bottomuser": f"building (10, [0,0,0], [10,0,0], [10,10,0]) {{ bottomuser {{ {S}; }}; }};",
    "roofborder": "building (10, [0,0,0], [10,0,0], [10,10,0]) { roofborder (1, 1, 1, 1); };",
    "roofflat": "building (10, [0,0,0], [10,0,0], [10,10,0]) { roofflat 1; };",
    "rooflayer": "building (10, [0,0,0], [10,0,0], [10,10,0]) { rooflayer ([1,1,1], [2,2,2]) { ledgeoff; }; };",
    "roofplane": "building (10, [0,0,0], [10,0,0], [10,10,0]) { roofplane (1, 30); };",
    "roofpoint": "building (10, [0,0,0], [10,0,0], [10,10,0]) { roofpoint (1, [5,5,15]); };",
    "roofuser": f"building (10, [0,0,0], [10,0,0], [10,10,0]) {{ roofuser {{ {S}; }}; }};",
    "snatch": f"building (10, [0,0,0], [10,0,0], [10,10,0]) {{ snatch [1,1] {{ {S}; }}; }};",
    "front": f"building (10, [0,0,0], [10,0,0], [10,10,0]) {{ front (1) {{ {S}; }}; }};",
    "frontrect": "building (10, [0,0,0], [10,0,0], [10,10,0]) { frontrect (1, 1) { walloff; }; };",
    "fronttri": "building (10, [0,0,0], [10,0,0], [10,10,0]) { fronttri (1) { wallon; }; };",
    "facewall": "building (10, [0,0,0], [10,0,0], [10,10,0]) { front 1 { facewall ([0,0], [1,1]); }; };",
    "facetunnel": "building (10, [0,0,0], [10,0,0], [10,10,0]) { front 1 { "
    "facetunnel ([0,0], [1,1], [2,0], [3,1], 2, 1) { numberofpoints 5; }; }; };",
    "facearbour": "building (10, [0,0,0], [10,0,0], [10,10,0]) { front 1 { facearbour ([0,0], [1,1], 3); }; };",
    "faceitem": f"building (10, [0,0,0], [10,0,0], [10,10,0]) {{ front 1 {{ faceitem ([0,0], [1,1], 2, 2) "
    f"{{ bothcolumn; {S}; }}; }}; }};",
    "depth": "building (10, [0,0,0], [10,0,0], [10,10,0]) { front 1 { facewall ([0,0], [1,1]) { depth 0.5; }; }; };",
}


def test_every_keyword_has_a_snippet() -> None:
    assert set(SNIPPETS) == set(KEYWORDS)


@pytest.mark.parametrize("keyword", sorted(KEYWORDS))
def test_every_keyword_parses_without_warnings(keyword: str, parse_scene, write_scene) -> None:
    write_scene("using 3D;\nbox([0,0,0], [1,1,1]);\n", "other.bsdl3")
    write_scene("surface prog(real a = 1) { Col = [a, a, a]; }\n", "prog.bsl")
    scene = parse_scene(f"using 3D;\n{SNIPPETS[keyword]}\n")
    allowed = ("network proxies are not fetched",)  # url: parsed, renders nothing
    assert [m for m in messages(scene) if not any(a in m for a in allowed)] == []
    assert len(scene.objects) == 1
    spec = KEYWORDS[keyword]
    obj = scene.objects[0]
    if spec.role == "transform":
        assert obj.transform != n.IDENTITY
    elif spec.role == "name":
        assert obj.name == "ball"
    elif spec.role == "precision":
        assert obj.precision == 0.1
    else:
        assert keyword in keywords_in(scene)


# ------------------------------------------------------------------------------ transforms


def test_rotate_y_is_left_handed(parse_scene) -> None:
    """BOOGA's rotateY turns x towards +z (reference 6): rotateY a == rotate (-a, [0,1,0])."""
    obj, warnings = one(parse_scene, f"{S} {{ rotateY 90; }};")
    assert apply(obj.transform, (1, 0, 0)) == pytest.approx((0, 0, 1))
    assert apply(obj.transform, (0, 0, 1)) == pytest.approx((-1, 0, 0))
    assert apply(obj.transform, (0, 1, 0)) == pytest.approx((0, 1, 0))
    other, _ = one(parse_scene, f"{S} {{ rotate (-90, [0,1,0]); }};")
    assert other.transform == pytest.approx(obj.transform)


@pytest.mark.parametrize(
    ("spec", "point", "image"),
    [
        ("rotateX 90", (0, 1, 0), (0, 0, 1)),  # right-handed: y turns towards z
        ("rotateZ 90", (1, 0, 0), (0, 1, 0)),  # x turns towards y
        ("rotate (90, [0,0,1])", (1, 0, 0), (0, 1, 0)),
        ("rotate (90, [0,0,7])", (1, 0, 0), (0, 1, 0)),  # the axis is normalised
        ("rotate (120, [1,1,1])", (1, 0, 0), (0, 1, 0)),
        ("translate [1,2,3]", (1, 1, 1), (2, 3, 4)),
        ("scale [2,3,4]", (1, 1, 1), (2, 3, 4)),
        ("matrix [[0,1,0],[-1,0,0],[0,0,1],[5,0,0]]", (1, 0, 0), (5, 1, 0)),  # rows: images of x, y, z; translation
        ("matrix [[2,0,0],[0,2,0],[0,0,2]]", (1, 1, 1), (2, 2, 2)),
    ],
)
def test_transforms(spec: str, point: tuple, image: tuple, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ {spec}; }};")
    assert warnings == []
    assert apply(obj.transform, point) == pytest.approx(image)


def test_first_listed_transform_applies_first(parse_scene) -> None:
    a, _ = one(parse_scene, f"{S} {{ scale [2,1,1]; translate [1,0,0]; }};")
    assert apply(a.transform, (1, 0, 0)) == pytest.approx((3, 0, 0))
    b, _ = one(parse_scene, f"{S} {{ translate [1,0,0]; scale [2,1,1]; }};")
    assert apply(b.transform, (1, 0, 0)) == pytest.approx((4, 0, 0))
    c, _ = one(parse_scene, f"{S} {{ scale [2,2,2]; rotateZ 90; translate [0,0,1]; }};")
    assert apply(c.transform, (1, 0, 0)) == pytest.approx((0, 2, 1))


def test_transform_group_and_defined_transform(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ndefine T transform { translate [1,0,0]; rotateZ 90; };\n"
        f"{S} {{ T; }};\n{S} {{ T; T; }};\n{S} {{ transform {{ scale [2,2,2]; translate [0,0,1]; }}; translate [1,0,0]; }};\n"
    )
    assert scene.warnings == ()
    a, b, c = scene.objects
    assert apply(a.transform, (0, 0, 0)) == pytest.approx((0, 1, 0))
    assert apply(b.transform, (0, 0, 0)) == pytest.approx((-1, 1, 0))
    assert apply(c.transform, (1, 0, 0)) == pytest.approx((3, 0, 1))


@pytest.mark.parametrize(
    ("spec", "fragment"),
    [
        ("scale 2", "expecting Vector3D value as 1. parameter"),
        ("rotate (90, [0,0,0])", "zero rotation axis"),
        ("matrix [[1,0,0],[1,0,0],[0,0,1]]", "singular transformation matrix"),
        ("matrix [1,2,3]", "expecting TransMatrix3D value"),
        ("rotateX [1,0,0]", "expecting Real value"),
        ("translate (1, 2, 3)", "1 parameter(s) required, 3 provided"),
    ],
)
def test_bad_transforms_are_dropped(spec: str, fragment: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ {spec}; translate [0,0,1]; }};")
    assert apply(obj.transform, (0, 0, 0)) == pytest.approx((0, 0, 1))
    assert len(warnings) == 1 and fragment in warnings[0]


def test_transforms_on_textures(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ checker {{ even {{ matte; }}; odd {{ constant; }}; scale [.1,.1,.1]; }}; }};")
    assert apply(obj.materials[0].transform, (1, 1, 1)) == pytest.approx((0.1, 0.1, 0.1))
    assert obj.transform == n.IDENTITY


# ------------------------------------------------------------------------------ materials


def test_constant_defaults_to_black(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ constant; constant [0.5, 1, 2]; }};")
    assert [m.color for m in obj.materials] == [(0.0, 0.0, 0.0), (0.5, 1.0, 2.0)]


def test_matte_defaults_to_red_diffuse(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ matte; }};")
    (matte,) = obj.materials
    assert isinstance(matte, n.Matte)
    assert (matte.ambient, matte.diffuse) == ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))


def test_phong_defaults_and_attributes(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ phong; phong {{ ambient [.1,.1,.1]; diffuse [.2,.3,.4]; specular [1,1,1]; specpow 30; }}; }};")
    default, set_ = obj.materials
    assert (default.diffuse, default.specular, default.specpow) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0)
    assert (set_.ambient, set_.diffuse, set_.specular, set_.specpow) == (
        (0.1, 0.1, 0.1), (0.2, 0.3, 0.4), (1.0, 1.0, 1.0), 30)


@pytest.mark.parametrize("value", ["2.5", "0", "-3"])
def test_phong_specpow_must_be_integer_at_least_one(value: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ phong {{ specpow {value}; }}; }};")
    assert obj.materials[0].specpow == 0  # the attribute is rejected, the prototype value stays
    assert len(warnings) == 1 and "failed constraint" in warnings[0]


def test_whitted_attributes_and_ranges(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        f"{S} {{ whitted {{ ambient [.1,0,0]; diffuse [0,.5,0]; reflectivity 0.25; transparency 1; refractionIndex 1.5; }}; }};",
    )
    w = obj.materials[0]
    assert (w.ambient, w.diffuse, w.reflectivity, w.transparency, w.refraction_index) == (
        (0.1, 0.0, 0.0), (0.0, 0.5, 0.0), 0.25, 1.0, 1.5)
    assert warnings == []


@pytest.mark.parametrize(("attr", "value"), [("reflectivity", "1.5"), ("reflectivity", "-0.1"), ("transparency", "2")])
def test_whitted_out_of_range(attr: str, value: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ whitted {{ {attr} {value}; }}; }};")
    assert getattr(obj.materials[0], attr) == 0.0
    assert warnings == [f"set {attr} within [0..1]"]


def test_whitted_takes_only_its_attributes(parse_scene) -> None:
    obj, warnings = one(parse_scene, f'{S} {{ whitted {{ diffuse [1,1,1]; translate [1,0,0]; name "w"; }}; }};')
    assert obj.materials[0].diffuse == (1.0, 1.0, 1.0)
    assert len(warnings) == 2
    assert all("not accepted inside whitted" in w for w in warnings)


def test_negative_colour_component_is_rejected(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ matte {{ diffuse [1,-1,0]; }}; constant [0,-1,0]; }};")
    assert [type(m) for m in obj.materials] == [n.Matte]
    assert obj.materials[0].diffuse == (1.0, 0.0, 0.0)
    assert len(warnings) == 2 and all("negative component for color value" in w for w in warnings)


def test_checker_even_and_odd(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ checker {{ even {{ constant [1,1,1]; }}; odd {{ matte; }}; }}; }};")
    checker = obj.materials[0]
    assert isinstance(checker.even, n.Constant) and checker.even.color == (1.0, 1.0, 1.0)
    assert isinstance(checker.odd, n.Matte)
    assert warnings == []


def test_checker_missing_side_warns(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ checker {{ even {{ matte; }}; }}; }};")
    assert obj.materials[0].odd is None
    assert len(warnings) == 1 and "odd" in warnings[0]


def test_texture_list_in_order(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ texture {{ matte; constant [1,1,1]; scale [2,2,2]; }}; }};")
    tl = obj.materials[0]
    assert isinstance(tl, n.TextureList)
    assert [type(m) for m in tl.items] == [n.Matte, n.Constant]
    assert apply(tl.transform, (1, 1, 1)) == pytest.approx((2, 2, 2))


def test_several_textures_on_one_object_keep_their_order(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ matte; constant; phong; }};")
    assert [type(m) for m in obj.materials] == [n.Matte, n.Constant, n.Phong]


def test_shader_program_path_is_resolved_next_to_the_scene(parse_scene, write_scene, tmp_path: Path) -> None:
    write_scene("surface s(real a = 1) { Col = [a, a, a]; }\n", "shaders/s.bsl")
    obj, warnings = one(parse_scene, f'{S} {{ shader ("shaders/s.bsl", 0.5, [1,2,3]); }};')
    sh = obj.materials[0]
    assert isinstance(sh, n.Shader)
    assert sh.program == "shaders/s.bsl"
    assert Path(sh.program_path).resolve() == (tmp_path / "shaders" / "s.bsl").resolve()
    assert sh.arguments == (0.5, (1.0, 2.0, 3.0))
    assert warnings == []


def test_shader_program_missing_warns(parse_scene) -> None:
    obj, warnings = one(parse_scene, f'{S} {{ shader "nothere.bsl"; }};')
    assert obj.materials[0].program_path is None
    assert len(warnings) == 1 and "nothere.bsl" in warnings[0]


def test_polygonmapper_parameters_and_attributes(parse_scene, write_scene) -> None:
    write_scene("P3\n1 1\n255\n0 0 0\n", "img.ppm")
    obj, warnings = one(
        parse_scene,
        f'{S} {{ polygonmapper ("img.ppm", 2, 3, 45, [0.5, 0.25], [0,0,1]) '
        "{ ambient [.1,.1,.1]; specular [1,1,1]; specpow 4; reflectivity 0.5; }; };",
    )
    pm = obj.materials[0]
    assert (pm.image, pm.xratio, pm.yratio, pm.beta, pm.displacement, pm.normal) == (
        "img.ppm", 2.0, 3.0, 45.0, (0.5, 0.25), (0.0, 0.0, 1.0))
    assert pm.image_path is not None
    assert (pm.ambient, pm.specular, pm.specpow, pm.reflectivity) == ((0.1, 0.1, 0.1), (1.0, 1.0, 1.0), 4, 0.5)
    assert warnings == []


def test_polygonmapper_without_parameters(parse_scene) -> None:
    obj, _ = one(parse_scene, f"{S} {{ polygonmapper {{ ambient [0,0,0]; }}; }};")
    pm = obj.materials[0]
    assert (pm.image, pm.xratio, pm.beta) == (None, 1.0, 0.0)


# ------------------------------------------------------------------------------ cameras


def test_camera_defaults(parse_scene) -> None:
    obj, warnings = one(parse_scene, "camera;")
    v = obj.viewing
    assert v.keyword == "perspective"
    assert (v.eye, v.lookat, v.up, v.fov, v.resolution, v.eyesep) == (
        (0.0, -8.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (45.0,), (512, 512), 1.0)
    assert (obj.background, obj.on) == ((0.0, 0.0, 0.0), True)
    assert derived_fov(v) == pytest.approx((45.0, 45.0))
    assert warnings == []


def test_viewing_attributes(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        "camera { orthographic { eye [1,2,3]; lookat [0,0,1]; up [0,1,0]; fov (30, 20); resolution (64, 48); eyesep 2; }; "
        "background [.5,.5,.5]; };",
    )
    v = obj.viewing
    assert v.keyword == "orthographic"
    assert (v.eye, v.lookat, v.up, v.fov, v.resolution, v.eyesep) == (
        (1.0, 2.0, 3.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (30.0, 20.0), (64, 48), 2.0)
    assert obj.background == (0.5, 0.5, 0.5)
    assert derived_fov(v) == (30.0, 20.0)  # two values: as given
    assert warnings == []


def test_derived_vertical_fov_gives_square_pixels(parse_scene) -> None:
    obj, _ = one(parse_scene, "camera { perspective { fov 40; resolution (300, 200); }; };")
    h, v = derived_fov(obj.viewing)
    assert h == 40.0
    assert v == pytest.approx(2 * math.degrees(math.atan(200 * math.tan(math.radians(20)) / 300)))
    assert v == pytest.approx(27.27807856709147)


def test_camera_last_viewing_wins_and_first_camera_that_is_on(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ncamera { perspective { eye [0,0,1]; }; off; };\n"
        "camera { perspective { eye [0,0,2]; }; orthographic { eye [0,0,3]; }; };\ncamera;\n"
    )
    cam = first_camera(scene)
    assert cam is scene.objects[1]
    assert (cam.viewing.keyword, cam.viewing.eye) == ("orthographic", (0.0, 0.0, 3.0))
    assert scene.objects[0].on is False


@pytest.mark.parametrize(
    ("attrs", "fragment"),
    [
        ("eye [0,0,0];", "eye and lookat coincide"),
        ("eye [0,0,5]; up [0,0,1];", "parallel"),
        ("fov 0;", "fov"),
        ("resolution (10.5, 20);", "non-integer resolution"),
    ],
)
def test_viewing_problems_warn(attrs: str, fragment: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"camera {{ perspective {{ {attrs} }}; }};")
    assert obj is not None
    assert any(fragment in w for w in warnings)


def test_non_integer_resolution_is_rounded(parse_scene) -> None:
    obj, _ = one(parse_scene, "camera { perspective { resolution (10.6, 20); }; };")
    assert obj.viewing.resolution == (11, 20)


def test_negative_background_is_rejected(parse_scene) -> None:
    obj, warnings = one(parse_scene, "camera { background [-1, 0, 0]; };")
    assert obj.background == (0.0, 0.0, 0.0)
    assert any("negative component for color value" in w for w in warnings)


# ------------------------------------------------------------------------------ lights


def test_point_light(parse_scene) -> None:
    obj, warnings = one(parse_scene, "pointLight (2, [1, .5, 0]) { position [0,0,100]; radius 3; off; };")
    assert isinstance(obj, n.PointLight)
    assert (obj.luminance, obj.color, obj.position, obj.radius, obj.on) == (
        2.0, (1.0, 0.5, 0.0), (0.0, 0.0, 100.0), 3.0, False)
    assert warnings == []


def test_point_light_defaults(parse_scene) -> None:
    obj, _ = one(parse_scene, "pointLight (1, [1,1,1]);")
    assert (obj.position, obj.radius, obj.on) == ((0.0, 0.0, 0.0), 1.0, True)


@pytest.mark.parametrize("keyword", ["pointLight", "ambientLight", "light"])
def test_light_parameters_are_required(keyword: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{keyword} {{ on; }};")
    assert obj is None
    assert warnings == [f"specifier {keyword}: 2 parameter(s) required, 0 provided"]


def test_point_light_tiny_radius_is_ignored_with_warning(parse_scene) -> None:
    obj, warnings = one(parse_scene, "pointLight (1, [1,1,1]) { radius 1e-6; };")
    assert obj.radius == 1.0
    assert len(warnings) == 1 and "radius" in warnings[0]


def test_ambient_and_general_light(parse_scene) -> None:
    scene = parse_scene(f"using 3D;\nambientLight (0.3, [1,1,1]) {{ off; }};\nlight (1, [1,0,0]) {{ {S}; box([0,0,0],[1,1,1]); }};\n")
    amb, gen = scene.objects
    assert isinstance(amb, n.AmbientLight) and amb.on is False and amb.luminance == 0.3
    assert isinstance(gen, n.GeneralLight)
    assert [type(o) for o in gen.items] == [n.Sphere, n.Box]


def test_light_colour_must_not_be_negative(parse_scene) -> None:
    obj, warnings = one(parse_scene, "ambientLight (1, [1,-1,1]);")
    assert obj is None and "negative component for color value" in warnings[0]


# ------------------------------------------------------------------------------ primitives


def test_sphere(parse_scene) -> None:
    obj, _ = one(parse_scene, "sphere(2, [1,2,3]);")
    assert (obj.radius, obj.center, obj.precision) == (2.0, (1.0, 2.0, 3.0), 0.5)


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        ("sphere(0, [0,0,0]);", "degenerate sphere"),
        ("sphere(1e-6, [0,0,0]);", "degenerate sphere"),
        ("sphere(-1, [0,0,0]);", "degenerate sphere"),
        ("sphere([0,0,0], 1);", "expecting Real value as 1. parameter"),
        ("sphere(1, 2);", "expecting Vector3D value as 2. parameter"),
        ("sphere 1;", "2 parameter(s) required, 1 provided"),
        ("sphere;", "2 parameter(s) required, 0 provided"),
        ("box([0,0,0]);", "2 parameter(s) required, 1 provided"),
        ("cylinder(0, [0,0,0], [0,0,1]);", "degenerate cylinder"),
        ("disc(0, [0,0,0], [0,0,1]);", "zero radius"),
        ("disc(1, [0,0,0], [0,0,0]);", "zero normal"),
        ("torus(0, 1, [0,0,0], [0,0,1]);", "degenerate torus"),
        ("torus(2, 1, [0,0,0], [0,0,0]);", "zero normal"),
        ("triangle([0,0,0], [1,0,0], [2,0,0]);", "degenerate triangle"),
        ("triangle([0,0,0], [1,0,0]);", "3 or 6 parameter(s) required, 2 provided"),
        ("triangle([0,0,0], [1,0,0], [0,1,0], [1,1,1]);", "3 or 6 parameter(s) required, 4 provided"),
        ("polygon;", "parameter(s) required, 0 provided"),
        ("polygon([0,0,0], [1,0,0]);", "fewer than 3"),
        ("polyextrude(1);", "parameter(s) required, 1 provided"),
        ('text(10, "a", "b");', "expecting Real value as 2. parameter"),
        ("beziercurve(0.1, [0,0,0], [1,0,0]);", "5 parameter(s) required, 3 provided"),
        ("interpolationcurve(0.1, [0,0,0]);", "at least 2 points"),
        ("bezierpatch;", "0 provided"),
        ("nullobject (1, 2);", "0 parameter(s) required, 2 provided"),
    ],
)
def test_primitive_validation(body: str, fragment: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, body)
    assert obj is None
    assert len(warnings) == 1
    assert fragment in warnings[0]


def test_box_corners_in_any_order(parse_scene) -> None:
    obj, _ = one(parse_scene, "box([1,1,1], [0,-1,0]);")
    assert (obj.corner1, obj.corner2) == ((1.0, 1.0, 1.0), (0.0, -1.0, 0.0))


def test_cylinder_open_by_default_close_and_last_wins(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ncylinder(1, [0,0,0], [0,0,1]);\ncylinder(1, [0,0,0], [0,0,1]) { close; };\n"
        "cylinder(1, [0,0,0], [0,0,1]) { close; open; };\ncone(1, [0,0,0], 0.5, [0,0,1]) { close; };\n"
    )
    assert [o.closed for o in scene.objects] == [False, True, False, True]


def test_cylinder_with_equal_ends_warns_but_is_made(parse_scene) -> None:
    obj, warnings = one(parse_scene, "cylinder(1, [0,0,0], [0,0,0]);")
    assert isinstance(obj, n.Cylinder)
    assert len(warnings) == 1 and "degenerate cylinder" in warnings[0]


def test_cone_with_equal_radii_becomes_cylinder(parse_scene) -> None:
    obj, warnings = one(parse_scene, "cone(1, [0,0,0], 1, [0,0,2]) { close; };")
    assert isinstance(obj, n.Cylinder) and not isinstance(obj, n.Cone)
    assert (obj.radius, obj.start, obj.end, obj.closed) == (1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 2.0), True)
    assert len(warnings) == 1 and "cylinder" in warnings[0]


def test_cone(parse_scene) -> None:
    obj, _ = one(parse_scene, "cone(1, [0,0,0], 0, [0,0,2]);")
    assert isinstance(obj, n.Cone)
    assert (obj.start_radius, obj.end_radius, obj.closed) == (1.0, 0.0, False)


def test_disc_and_torus(parse_scene) -> None:
    scene = parse_scene("using 3D;\ndisc(2, [0,0,1], [0,1,0]);\ntorus(3, 0.5, [1,1,1], [0,0,1]);\n")
    disc, torus = scene.objects
    assert (disc.radius, disc.center, disc.normal) == (2.0, (0.0, 0.0, 1.0), (0.0, 1.0, 0.0))
    assert (torus.swept_radius, torus.tube_radius, torus.center, torus.normal) == (
        3.0, 0.5, (1.0, 1.0, 1.0), (0.0, 0.0, 1.0))


def test_triangle_with_normals_and_normal_swap(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ntriangle([0,0,0], [0,0,1], [1,0,0], [0,0,1], [0,1,0], [0,0,1]);\n"
        "triangle([0,0,0], [0,0,-1], [1,0,0], [0,0,-1], [0,1,0], [0,0,-1]);\n"
    )
    same, swapped = scene.objects
    assert same.vertices == ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert same.normals == ((0.0, 0.0, 1.0),) * 3
    # the given normals point to the other side: the vertex order is swapped
    assert swapped.vertices == ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    assert swapped.normals == ((0.0, 0.0, -1.0),) * 3
    assert scene.warnings == ()


def test_polygon_with_holes(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        "polygon([0,0,0], [4,0,0], [4,4,0], [0,4,0]) { hole([1,1,0], [2,1,0], [2,2,0]); hole([3,3,0], [3.5,3,0], [3.5,3.5,0]); };",
    )
    assert obj.vertices == ((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (4.0, 4.0, 0.0), (0.0, 4.0, 0.0))
    assert len(obj.holes) == 2
    assert obj.holes[0] == ((1.0, 1.0, 0.0), (2.0, 1.0, 0.0), (2.0, 2.0, 0.0))
    assert warnings == []


def test_polygon_duplicate_vertex_is_reported(parse_scene) -> None:
    obj, warnings = one(parse_scene, "polygon([0,0,0], [1,0,0], [1,0,0], [0,1,0]);")
    assert obj.vertices == ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert len(warnings) == 1 and "vertex 3" in warnings[0]


def test_polyextrude(parse_scene) -> None:
    obj, warnings = one(parse_scene, "polyextrude(2, [0,0,0], [1,0,0], [0,1,0]) { hole([.1,.1,0], [.2,.1,0], [.1,.2,0]); };")
    assert (obj.height, len(obj.vertices), len(obj.holes)) == (2.0, 3, 1)
    assert warnings == []


def test_text_and_font(parse_scene) -> None:
    scene = parse_scene(
        'using 3D;\ntext(5, 0.5, "Hi");\ntext(5, 0.5, "Hi") { font "MONO_ROMAN"; };\n'
        'text(5, 0.5, "Hi") { font "COMIC"; };\n'
    )
    assert [(o.height, o.radius, o.text, o.font) for o in scene.objects] == [
        (5.0, 0.5, "Hi", "ROMAN"), (5.0, 0.5, "Hi", "MONO_ROMAN"), (5.0, 0.5, "Hi", "ROMAN")]
    (warning,) = scene.warnings
    assert "COMIC" in warning.message and warning.loc.line == 4


def test_curves_and_patch(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\nbeziercurve(0.1, [0,0,0], [1,0,0], [1,1,0], [0,1,0]);\n"
        "interpolationcurve(0.2, [0,0,0], [1,0,0], [1,1,0], [2,2,2]);\n"
        "bezierpatch(" + ", ".join(f"[{i},{j},0]" for i in range(4) for j in range(4)) + ");\n"
        "bezierpatch(" + ", ".join(["[0,0,0]"] * 17) + ");\n"
    )
    bez, interp, patch = scene.objects
    assert (bez.radius, len(bez.points)) == (0.1, 4)
    assert (interp.radius, len(interp.points)) == (0.2, 4)
    assert len(patch.points) == 16
    (warning,) = scene.warnings
    assert "17 provided" in warning.message


def test_nullobject_and_precision(parse_scene) -> None:
    scene = parse_scene("using 3D;\nnullobject;\nnullobject { precision 0.1; };\nnullobject { precision -1; };\n")
    assert [o.precision for o in scene.objects] == [0.5, 0.1, 0.5]
    (warning,) = scene.warnings
    assert "precision" in warning.message


def test_precision_only_inside_primitives(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"list {{ precision 0.1; {S}; }};")
    assert isinstance(obj, n.List)
    assert len(warnings) == 1 and "precision" in warnings[0]


# ------------------------------------------------------------------------------ NURBS


def test_nurbs_curve(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        'nurbs "curve" { uknots (3,0,0,0,1,1,1); vectors (4,[0,0,0],[1,0,0],[1,1,0],[0,1,0]); weights (4,1,2,2,1); '
        'evaluation "deboor"; diameter 0.2; };',
    )
    assert isinstance(obj, n.Nurbs)
    assert obj.kind == "curve"
    assert obj.uknots == (3.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    assert obj.vectors[0] == 4.0 and obj.vectors[1:] == ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0))
    assert obj.weights == (4.0, 1.0, 2.0, 2.0, 1.0)
    assert (obj.evaluation, obj.diameter) == ("deboor", 0.2)
    assert warnings == []


def test_nurbs_surface_with_vknots(parse_scene) -> None:
    obj, _ = one(
        parse_scene,
        'nurbs "surface" { uknots (1,0,1); vknots (1,0,1); vectors (2,2,[0,0,0],[1,0,0],[0,1,0],[1,1,0]); };',
    )
    assert (obj.kind, obj.vknots) == ("surface", (1.0, 0.0, 1.0))


def test_nurbs_type_and_evaluation_validation(parse_scene) -> None:
    scene = parse_scene(
        'using 3D;\nnurbs "blob";\nnurbs "curve" { uknots (1,0,1); vectors (2,[0,0,0],[1,0,0]); evaluation "magic"; };\n'
        'nurbs "curve";\n'
    )
    assert len(scene.objects) == 2
    assert scene.objects[0].evaluation == "basisfuns"
    text = " | ".join(messages(scene))
    assert "blob" in text and "magic" in text and "invalid" in text


def test_nurbs_shapes_keep_their_parameters(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\nnurbscircle(1, [0,0,0], [0,0,1]) { evaluation \"cornercut\"; diameter 0.5; };\n"
        "nurbsline([0,0,0], [1,0,0]);\nnurbspolyline([0,0,0], [1,0,0], [1,1,0], [0,1,0]);\n"
        "nurbssquare(2, [0,0,0], [0,0,1]);\nnurbssphere(1, [1,1,1]);\nnurbstorus(2, 0.5, [0,0,0], [0,0,1]);\n"
        "nurbsinterpolation { datapoints (2, 2, [0,0,0], [1,0,0], [0,1,0], [1,1,0]); };\n"
    )
    assert all(isinstance(o, n.NurbsShape) for o in scene.objects)
    circle, line, poly, square, sph, tor, interp = scene.objects
    assert circle.params == (1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert (circle.evaluation, circle.diameter) == ("cornercut", 0.5)
    assert len(poly.params) == 4 and sph.params == (1.0, (1.0, 1.0, 1.0))
    assert interp.datapoints[:2] == (2.0, 2.0)
    assert scene.warnings == ()


def test_nurbs_revolution_needs_a_nurbs_section(parse_scene) -> None:
    scene = parse_scene(
        'using 3D;\nnurbsrevolution { section { nurbs "curve" { uknots (1,0,1); vectors (2,[1,0,0],[1,0,1]); }; }; };\n'
        "nurbsrevolution { section { nurbsline([0,0,0], [1,0,0]); }; };\n"
        "nurbsrevolution;\n"
    )
    ok, bad, missing = scene.objects
    assert isinstance(ok.section, n.Nurbs)
    assert bad.section is None and missing.section is None
    assert len(scene.warnings) == 2


def test_nurbs_attributes_only_in_nurbs(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"{S} {{ uknots (1,0,1); }};")
    assert obj is not None
    assert warnings == ["unknown specifier uknots in namespaces 3D::, ::"]


# ------------------------------------------------------------------------------ aggregates


def test_list_keeps_children_in_order(parse_scene) -> None:
    obj, _ = one(parse_scene, f"list {{ {S}; box([0,0,0],[1,1,1]); list {{ nullobject; }}; matte; translate [1,0,0]; }};")
    assert [type(o) for o in obj.items] == [n.Sphere, n.Box, n.List]
    assert isinstance(obj.materials[0], n.Matte)
    assert apply(obj.transform, (0, 0, 0)) == pytest.approx((1, 0, 0))


def test_grid_resolution_required_and_rounded(parse_scene) -> None:
    scene = parse_scene(f"using 3D;\ngrid([2.4, 1, 3]) {{ {S}; }};\ngrid {{ {S}; }};\ngrid([0, 1, 1]) {{ {S}; }};\n")
    (grid,) = scene.objects
    assert grid.resolution == (2.0, 1.0, 3.0)
    assert len(scene.warnings) == 2


def test_level_of_detail(parse_scene) -> None:
    scene = parse_scene(f"using 3D;\nlevelOfDetail(10, 20) {{ {S}; box([0,0,0],[1,1,1]); }};\nlevelOfDetail {{ {S}; }};\n")
    (lod,) = scene.objects
    assert lod.distances == (10.0, 20.0)
    assert [type(o) for o in lod.items] == [n.Sphere, n.Box]
    assert "at least 1 parameter(s) required, 0 provided" in scene.warnings[0].message


def test_triangle_list_accepts_only_triangles(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"triangleList {{ triangle([0,0,0],[1,0,0],[0,1,0]); {S}; }};")
    assert [type(o) for o in obj.items] == [n.Triangle]
    assert obj.resolution == (1.0, 1.0, 1.0)
    assert len(warnings) == 1 and "only triangle" in warnings[0]


def test_triangle_list_resolution(parse_scene) -> None:
    obj, _ = one(parse_scene, "triangleList [4,4,4] { triangle([0,0,0],[1,0,0],[0,1,0]); };")
    assert obj.resolution == (4.0, 4.0, 4.0)


def test_multiobject_pairs(parse_scene) -> None:
    obj, warnings = one(parse_scene, "multiobject(3, [1,0,0], 2, [0,1,0]) { sphere(0.1, [0,0,0]); };")
    assert obj.replicas == ((3, (1.0, 0.0, 0.0)), (2, (0.0, 1.0, 0.0)))
    assert isinstance(obj.child, n.Sphere)
    assert warnings == []


def test_multiobject_rejects_bad_pairs_one_by_one(parse_scene) -> None:
    obj, warnings = one(parse_scene, "multiobject(3, [1,0,0], 1, [0,1,0], 4, [0,0,0], 2, [0,0,1]) { sphere(0.1, [0,0,0]); };")
    assert obj.replicas == ((3, (1.0, 0.0, 0.0)), (2, (0.0, 0.0, 1.0)))
    assert len(warnings) == 2 and "pair 2" in warnings[0] and "pair 3" in warnings[1]


def test_multiobject_odd_parameter_count_is_rejected(parse_scene) -> None:
    obj, warnings = one(parse_scene, "multiobject(3, [1,0,0], 2) { sphere(0.1, [0,0,0]); };")
    assert obj is None and "pairs" in warnings[0]


def test_one_object_keywords_keep_the_last_object(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"multiobject(3, [1,0,0]) {{ {S}; box([0,0,0],[1,1,1]); }};")
    assert isinstance(obj.child, n.Box)
    assert len(warnings) == 1


def test_switch(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"switch {{ on {{ {S}; }}; off {{ box([0,0,0],[1,1,1]); }}; }};")
    assert isinstance(obj.on_object, n.Sphere) and isinstance(obj.off_object, n.Box)
    assert obj.children == (obj.on_object,)
    assert warnings == []


def test_file_proxy(parse_scene, write_scene, tmp_path: Path) -> None:
    write_scene("using 3D;\nsphere(1, [0,0,0]);\nbox([0,0,0],[1,1,1]);\n", "parts/part.bsdl3")
    obj, warnings = one(parse_scene, 'file "parts/part.bsdl3" { translate [1,0,0]; };')
    assert isinstance(obj, n.FileProxy)
    assert Path(obj.path).resolve() == (tmp_path / "parts" / "part.bsdl3").resolve()
    assert [type(o) for o in obj.content.items] == [n.Sphere, n.Box]
    assert obj.content.items[0].loc.file.endswith("part.bsdl3")
    assert apply(obj.transform, (0, 0, 0)) == pytest.approx((1, 0, 0))
    assert warnings == []


def test_file_proxy_shares_definitions_with_the_main_scene(parse_scene, write_scene) -> None:
    write_scene("using 3D;\ndefine ball sphere(2, [0,0,0]);\nball;\n", "part.bsdl3")
    scene = parse_scene('using 3D;\ndefine ball sphere(1, [0,0,0]);\nfile "part.bsdl3";\n')
    proxy = scene.objects[0]
    (instance,) = proxy.content.items
    assert instance.target.radius == 1.0  # the main scene's definition: nothing is overwritten
    (warning,) = scene.warnings
    assert "definition failed" in warning.message and warning.loc.file.endswith("part.bsdl3")


def test_file_proxy_missing(parse_scene) -> None:
    obj, warnings = one(parse_scene, 'file "nothere.bsdl3";')
    assert obj.content is None and obj.path is None
    assert len(warnings) == 1 and "nothere.bsdl3" in warnings[0]


def test_file_proxy_recursion_is_refused(write_scene) -> None:
    write_scene('using 3D;\nfile "b.bsdl3";\nsphere(1, [0,0,0]);\n', "a.bsdl3")
    b = write_scene('using 3D;\nfile "a.bsdl3";\nbox([0,0,0],[1,1,1]);\n', "b.bsdl3")
    scene = bsdl.parse(b)
    proxy_a, box = scene.objects
    assert isinstance(box, n.Box)
    # inside a.bsdl3 the proxy back to b.bsdl3 is dropped, the sphere stays
    assert [type(o) for o in proxy_a.content.items] == [n.Sphere]
    (warning,) = scene.warnings
    assert "recursive" in warning.message
    assert isinstance(warning.to_error(), bsdl.BSDLLimitError)
    with pytest.raises(bsdl.BSDLLimitError):
        bsdl.parse(b, strict=True)


def test_file_proxy_reads_an_empty_vrml_file(parse_scene, write_scene) -> None:
    # VRML 1.0 proxies are read by bsdl.vrml (tests/bsdl/test_vrml.py); an empty one holds only the
    # four point lights the original adds to a VRML file without a light.
    write_scene("#VRML V1.0 ascii\n", "thing.wrl")
    obj, warnings = one(parse_scene, 'file "thing.wrl";')
    assert obj.content is not None and len(obj.content.items) == 4
    assert all(isinstance(o, n.PointLight) for o in obj.content.items)
    assert warnings == []


def test_url_proxy(parse_scene) -> None:
    obj, warnings = one(parse_scene, 'url "http://example.org/x.bsdl3";')
    assert isinstance(obj, n.UrlProxy) and obj.url == "http://example.org/x.bsdl3"
    assert len(warnings) == 1


def test_name_almost_everywhere(parse_scene) -> None:
    scene = parse_scene(
        'using 3D;\nname "world";\nlist { name "group"; sphere(1, [0,0,0]) { name "ball"; matte { name "paint"; }; }; };\n'
        'camera { perspective { name "view"; }; name "cam"; };\n'
    )
    group, cam = scene.objects
    assert (group.name, group.items[0].name, group.items[0].materials[0].name) == ("group", "ball", "paint")
    assert (cam.name, cam.viewing.name) == ("cam", "view")
    assert scene.warnings == ()


# ------------------------------------------------------------------------------ animation


def test_grow_with_actions_and_attributes(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        'grow { action (10, 20, 2, 1) { scalefactor ([2,2,2], "sin", 0, 1, 0.1); center [1,0,0]; }; '
        f'{S}; name "g"; matte; off; }};',
    )
    assert isinstance(obj, n.Animation)
    assert (obj.keyword, obj.on, obj.name, len(obj.materials)) == ("grow", False, "g", 1)
    (action,) = obj.actions
    assert (action.startframe, action.endframe, action.times, action.wait) == (10.0, 20.0, 2.0, 1.0)
    assert action.kinds == ("scalefactor",)
    assert action.scalefactor == (2.0, 2.0, 2.0) and action.center == (1.0, 0.0, 0.0)
    f = action.function
    assert (f.name, f.start, f.end, f.step) == ("sin", 0.0, 1.0, 0.1)
    assert [type(o) for o in obj.items] == [n.Sphere]
    assert warnings == []


def test_action_defaults(parse_scene) -> None:
    obj, _ = one(parse_scene, f"move {{ action (0, 10) {{ direction [1,0,0]; }}; {S}; }};")
    a = obj.actions[0]
    assert (a.times, a.wait) == (1.0, 0.0)
    assert (a.function.name, a.function.start, a.function.end, a.function.step) == ("id", 0.0, 1.0, 0.0)


@pytest.mark.parametrize(
    ("body", "kind", "field", "value"),
    [
        ('move { action (0, 10) { direction ([1,2,3], "quad"); }; %s; };', "direction", "direction", (1.0, 2.0, 3.0)),
        ('shear { action (0, 10) { shearfactor ([1, 0.5], "step"); }; %s; };', "shearfactor", "shearfactor", (1.0, 0.5)),
        ('turn { action (0, 10) { alpha (90, "id"); axis [0,0,1]; }; %s; };', "alpha", "alpha", 90.0),
        ("morph { action (0, 10) { morphing 1; }; %s; sphere(2, [0,0,0]); };", "morphing", "morphing", 1.0),
        ("cycle { action (0, 3, 0) { cycling; }; %s; };", "cycling", "kinds", ("cycling",)),
    ],
)
def test_animation_kinds(body: str, kind: str, field: str, value: object, parse_scene) -> None:
    obj, warnings = one(parse_scene, body % S)
    (action,) = obj.actions
    assert kind in action.kinds
    assert getattr(action, field) == value
    assert warnings == []


def test_tumble_curves(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        'tumble { action (0, 10) { tumblepath ("id", 0, 1) { interpolationcurve(0.1, [0,0,0], [1,0,0], [1,1,0]); }; '
        'tumblecenter { nurbs "curve" { uknots (1,0,1); vectors (2,[0,0,0],[0,0,1]); }; }; }; '
        f"{S}; }};",
    )
    a = obj.actions[0]
    assert isinstance(a.tumblepath.curve, n.InterpolationCurve)
    assert isinstance(a.tumblecenter.curve, n.Nurbs)
    assert a.tumbledirection is None
    assert warnings == []


def test_cycle_takes_many_objects_and_morph_two(parse_scene) -> None:
    scene = parse_scene(
        f"using 3D;\ncycle {{ action (0, 3) {{ cycling; }}; {S}; box([0,0,0],[1,1,1]); nullobject; }};\n"
        f"morph {{ action (0, 10) {{ morphing 1; }}; {S}; sphere(2, [0,0,0]); sphere(3, [0,0,0]); }};\n"
    )
    cycle, morph = scene.objects
    assert len(cycle.items) == 3
    assert [o.radius for o in morph.items] == [1.0, 2.0]
    assert len(scene.warnings) == 1 and "morph" in scene.warnings[0].message


def test_actions_are_sorted_by_startframe_stably(parse_scene) -> None:
    obj, _ = one(
        parse_scene,
        "grow { action (10, 20) { scalefactor [1,1,1]; }; action (0, 10) { scalefactor [2,2,2]; }; "
        "action (10, 15) { scalefactor [3,3,3]; }; action (5, 6) { scalefactor [4,4,4]; }; "
        f"action (10, 11) {{ scalefactor [5,5,5]; }}; {S}; }};",
    )
    assert [(a.startframe, a.scalefactor[0]) for a in obj.actions] == [
        (0.0, 2.0), (5.0, 4.0), (10.0, 1.0), (10.0, 3.0), (10.0, 5.0)]


@pytest.mark.parametrize("params", ["(0)", "(0, 1, 2, 3, 4)"])
def test_action_parameter_count(params: str, parse_scene) -> None:
    obj, warnings = one(parse_scene, f"grow {{ action {params} {{ scalefactor [1,1,1]; }}; {S}; }};")
    assert obj.actions == ()
    assert "between 2 and 4 parameter(s) required" in warnings[0]


def test_animation_ignores_its_parameters(parse_scene) -> None:
    obj, warnings = one(parse_scene, f'move (1, "x", [1,2,3]) {{ action (0, 1) {{ direction [1,0,0]; }}; {S}; }};')
    assert isinstance(obj, n.Animation)
    assert warnings == []


def test_unknown_modelling_function_is_reported(parse_scene) -> None:
    """Reference 11: any other function name is a recoverable error (and `id` is used)."""
    obj, warnings = one(parse_scene, f'move {{ action (0, 10) {{ direction ([1,0,0], "bogus"); }}; {S}; }};')
    assert obj is not None
    assert any("bogus" in w for w in warnings)


def test_action_attributes_only_inside_action(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"grow {{ scalefactor [1,1,1]; {S}; }};")
    assert obj.actions == ()
    assert warnings == ["unknown specifier scalefactor in namespaces 3D::, ::"]


# ------------------------------------------------------------------------------ building system


def test_building_keywords_parse_into_building_parts(parse_scene) -> None:
    obj, warnings = one(
        parse_scene,
        "building (10, [0,0,0], [10,0,0], [10,10,0], [0,10,0]) { hole([2,2,0], [3,2,0], [3,3,0]); "
        "roofflat { height 2; }; bottomflat; frontrect (1) { walloff; facewall ([0,0], [1,1]) { depth 0.5; }; }; };",
    )
    assert isinstance(obj, n.BuildingPart) and obj.keyword == "building"
    assert obj.params[0] == 10.0 and len(obj.params) == 5
    assert obj.attributes == (("hole", ((2.0, 2.0, 0.0), (3.0, 2.0, 0.0), (3.0, 3.0, 0.0))),)
    roof, bottom, front = obj.items
    assert (roof.keyword, roof.attributes) == ("roofflat", (("height", (2.0,)),))
    assert bottom.keyword == "bottomflat"
    assert front.attributes == (("walloff", ()),)
    (wall,) = front.items
    assert (wall.keyword, wall.params, wall.attributes) == ("facewall", ((0.0, 0.0), (1.0, 1.0)), (("depth", (0.5,)),))
    assert warnings == []


def test_roofpoint_needs_parameters(parse_scene) -> None:
    obj, warnings = one(parse_scene, "building (10, [0,0,0], [10,0,0], [10,10,0]) { roofpoint; };")
    assert obj.items == ()
    assert "roofpoint" in warnings[0]


# ------------------------------------------------------------------------------ define and instances


def test_define_object_makes_instances_sharing_the_definition(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ndefine ball sphere(1, [0,0,0]) { matte { diffuse [1,0,0]; }; };\n"
        "ball;\nball { matte { diffuse [0,0,1]; }; translate [1,0,0]; name \"b2\"; };\n"
    )
    a, b = scene.objects
    assert isinstance(a, n.Instance) and isinstance(b, n.Instance)
    assert a.definition == b.definition == "ball"
    assert a.target is b.target  # geometry shared
    assert isinstance(a.target, n.Sphere)
    # the definition's own texture is kept below the instance (and therefore wins)
    assert a.target.materials[0].diffuse == (1.0, 0.0, 0.0)
    assert b.materials[0].diffuse == (0.0, 0.0, 1.0)
    assert apply(b.transform, (0, 0, 0)) == pytest.approx((1, 0, 0))
    assert (a.name, b.name) == (None, "b2")
    assert a.transform == n.IDENTITY
    assert scene.warnings == ()


def test_define_adds_nothing_to_the_scene(parse_scene) -> None:
    scene = parse_scene("using 3D;\ndefine ball sphere(1, [0,0,0]);\ndefine red matte;\n")
    assert scene.objects == ()


def test_defined_texture_and_transform_are_copied(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ndefine red matte { diffuse [1,0,0]; };\ndefine up translate [0,0,1];\n"
        f"{S} {{ red; up; }};\n{S} {{ red {{ scale [2,2,2]; }}; }};\n"
    )
    first, second = scene.objects
    assert first.materials[0].diffuse == (1.0, 0.0, 0.0)
    assert apply(first.transform, (0, 0, 0)) == pytest.approx((0, 0, 1))
    assert apply(second.materials[0].transform, (1, 1, 1)) == pytest.approx((2, 2, 2))
    assert first.materials[0].transform == n.IDENTITY


def test_defined_texture_takes_no_attributes(parse_scene) -> None:
    obj, warnings = one(parse_scene, f"define red matte {{ diffuse [1,0,0]; }};\n{S} {{ red {{ diffuse [0,1,0]; }}; }};")
    assert obj.materials[0].diffuse == (1.0, 0.0, 0.0)
    assert warnings == ["unknown specifier diffuse in namespaces 3D::, ::"]


def test_instance_takes_no_parameters(parse_scene) -> None:
    obj, warnings = one(parse_scene, "define ball sphere(1, [0,0,0]);\nball (1, 2);")
    assert obj is None
    assert warnings == ["specifier ball: 0 parameter(s) required, 2 provided"]


def test_builtin_keywords_cannot_be_redefined(parse_scene) -> None:
    scene = parse_scene("using 3D;\ndefine sphere box([0,0,0],[1,1,1]);\nsphere(1, [0,0,0]);\n")
    assert isinstance(scene.objects[0], n.Sphere)
    assert "definition failed: specifier 3D::sphere already exists" in scene.warnings[0].message


def test_definition_redefinition_keeps_the_first(parse_scene) -> None:
    scene = parse_scene("using 3D;\ndefine b sphere(1, [0,0,0]);\ndefine b sphere(2, [0,0,0]);\nb;\n")
    assert scene.objects[0].target.radius == 1.0
    assert "definition failed" in scene.warnings[0].message


def test_define_only_at_top_level(parse_error) -> None:
    err = parse_error(f"using 3D;\nlist {{ define b {S}; }};\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, len("list { ") + 1)


def test_definition_in_a_user_namespace(parse_scene) -> None:
    scene = parse_scene(f"define lib namespace;\nusing 3D;\ndefine lib::ball {S};\nlib::ball;\nball;\n")
    assert isinstance(scene.objects[0], n.Instance)
    assert len(scene.objects) == 1
    assert "unknown specifier ball" in scene.warnings[0].message


def test_attributes_are_looked_up_in_the_parent_namespace_as_written(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ndefine lamp pointLight (1, [1,1,1]) { position [1,2,3]; };\n"
        "lamp { position [0,0,1]; };\n"
        "pointLight (1, [1,1,1]) { position [4,5,6]; };\n"
    )
    instance, light = scene.objects
    assert instance.target.position == (1.0, 2.0, 3.0)
    assert light.position == (4.0, 5.0, 6.0)
    (warning,) = scene.warnings
    assert warning.message == "unknown specifier position in namespaces 3D::, ::"
    assert (warning.loc.line, warning.loc.column) == (3, len("lamp { ") + 1)


def test_attributes_with_scoped_parent_in_another_namespace(parse_scene) -> None:
    scene = parse_scene("define X namespace;\nusing X;\n3D::pointLight (1, [1,1,1]) { position [1,2,3]; };\n")
    assert scene.objects[0].position == (1.0, 2.0, 3.0)
    assert scene.warnings == ()


@pytest.mark.parametrize("body", [f"{S} {{ position [1,2,3]; }};", "eye [0,0,0];", f"{S} {{ even {{ matte; }}; }};"])
def test_attributes_outside_their_keyword_are_unknown(body: str, parse_scene) -> None:
    scene = parse_scene(f"using 3D;\n{body}\n")
    assert len(scene.warnings) == 1
    assert scene.warnings[0].message.startswith("unknown specifier")


def test_children_not_accepted_are_dropped(parse_scene) -> None:
    scene = parse_scene(
        f"using 3D;\n{S} {{ {S}; }};\ncamera {{ {S}; }};\nmatte;\n"
    )
    assert [type(o) for o in scene.objects] == [n.Sphere, n.Camera]
    assert len(scene.warnings) == 3
    assert all(isinstance(w.to_error(), bsdl.BSDLStructureError) for w in scene.warnings)


def test_verbatim_is_not_implemented(parse_scene) -> None:
    scene = parse_scene('using 3D;\nx verbatim "anything";\nsphere(1, [0,0,0]);\n')
    assert len(scene.objects) == 1
    assert scene.warnings[0].message == "verbatim not yet implemented"
    assert isinstance(scene.warnings[0].to_error(), bsdl.BSDLUnsupportedError)
