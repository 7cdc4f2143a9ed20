"""`file "name.wrl"`: the proxy reads VRML 1.0 ASCII (bsdl.vrml) into BSDL shapes with phong
materials (specpow 0), transforms accumulated in the children's order."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl import nodes as n
from bsdl.pose import pose

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
HEADER = "#VRML V1.0 ascii\n"


def proxy_scene(write_scene, parse_scene, vrml: str, **options: object) -> bsdl.Scene:
    """Parse a scene whose only object is `file "model.wrl"` holding `vrml`."""
    write_scene(vrml, "model.wrl")
    return parse_scene('using 3D;\nfile "model.wrl";\n', **options)


def content(scene: bsdl.Scene) -> tuple[n.Object, ...]:
    """The proxy's shapes (its lights left out: see `lights`)."""
    return tuple(o for o in proxied(scene) if not isinstance(o, n.Light))


def lights(scene: bsdl.Scene) -> tuple[n.PointLight, ...]:
    return tuple(o for o in proxied(scene) if isinstance(o, n.Light))


def proxied(scene: bsdl.Scene) -> tuple[n.Object, ...]:
    (proxy,) = scene.objects
    assert isinstance(proxy, n.FileProxy)
    assert proxy.content is not None
    return proxy.content.items


# The original's lights for a VRML file without a light that is on (VRMLYacc.y).
DEFAULT_LIGHTS = [(1e5, 1e5, 1e5), (-1e5, 1e5, -1e5), (-1e5, -1e5, 1e5), (1e5, -1e5, -1e5)]


def test_corpus_vrml_proxy(monkeypatch: pytest.MonkeyPatch) -> None:
    scene_path = CORPUS / "proxies" / "file3d.bsdl3"
    if not scene_path.exists():
        pytest.skip("no corpus")
    monkeypatch.chdir(scene_path.parent)
    scene = bsdl.parse(scene_path)
    assert not [w for w in scene.warnings if "VRML" in w.message]
    (proxy,) = [o for o in scene.objects if isinstance(o, n.FileProxy) and ".wrl" in o.filename]
    sphere, *extra = proxy.content.items
    assert isinstance(sphere, n.Sphere) and sphere.radius == 2.0
    # No light in the file: the original's four default lights follow its shapes, and light the
    # whole scene (proxies_file3d's oracle picture needs them).
    assert [(type(o), o.position, o.radius, o.luminance, o.color, o.on) for o in extra] == [
        (n.PointLight, p, 1.0, 1.0, (1.0, 1.0, 1.0), True) for p in DEFAULT_LIGHTS]
    posed = [light.position.tolist() for light in pose(scene, 0.0, compat="booga").lights]
    assert posed[2:] == [list(p) for p in DEFAULT_LIGHTS]
    (material,) = sphere.materials
    # PER_PART on a sphere (one part): the first of the three diffuse colours.
    assert isinstance(material, n.Phong)
    assert (material.ambient, material.diffuse, material.specular, material.specpow) == (
        (0.2, 0.2, 0.2), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0)
    (shape,) = [s for s in pose(scene, 0.0).shapes if s.type == "sphere"]
    np.testing.assert_allclose(shape.to_world[:3, 3], [5.0, -6.0, -5.0])
    np.testing.assert_allclose(shape.to_world[:3, :3], np.eye(3))


CUBE = HEADER + """
# a unit cube from an IndexedFaceSet, placed by transforms that act in order
Separator {
  Translation { translation 1 2 3 }
  Rotation { rotation 0 0 1 1.5707963267948966 }
  Scale { scaleFactor 2 2 2 }
  Material { diffuseColor 0 0 1 }
  Coordinate3 { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0,
                        0 0 1, 1 0 1, 1 1 1, 0 1 1 ] }
  IndexedFaceSet { coordIndex [ 0, 3, 2, 1, -1,  4, 5, 6, 7, -1,  0, 1, 5, 4, -1,
                                2, 3, 7, 6, -1,  1, 2, 6, 5, -1,  0, 4, 7, 3, -1 ] }
}
Sphere { }
"""


def test_indexed_face_set_cube_with_transforms(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, CUBE)
    items = content(scene)
    faces, sphere = items[:6], items[6]
    assert all(isinstance(f, n.Polygon) and len(f.vertices) == 4 for f in faces)
    assert all(f.materials[0].diffuse == (0.0, 0.0, 1.0) for f in faces)
    # The Separator's transforms do not leak to the sphere after it.
    assert isinstance(sphere, n.Sphere) and sphere.transform == n.IDENTITY
    assert sphere.materials[0].diffuse == (0.8, 0.8, 0.8)
    shapes = [s for s in pose(scene, 0.0).shapes if s.type == "polygon"]
    world = {tuple(np.round((s.to_world @ np.array([*v, 1.0]))[:3], 9) + 0.0) for s in shapes
             for v in s.node.vertices}
    # p_world = T @ R @ S @ p: scaled by 2, turned 90 degrees about z (x -> y), moved by (1, 2, 3).
    expected = {(1.0 - 2 * y, 2.0 + 2 * x, 3.0 + 2 * z) for x in (0, 1) for y in (0, 1) for z in (0, 1)}
    assert world == {tuple(float(c) for c in p) for p in expected}


def test_transform_node_and_matrix_transform(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + """
Separator { Transform { translation 1 0 0 rotation 0 1 0 3.141592653589793 center 0 0 1 scaleFactor 2 1 1 }
            Cube { } }
Separator { MatrixTransform { matrix 1 0 0 0  0 1 0 0  0 0 1 0  4 5 6 1 } Cone { } }
""")
    box, cone = content(scene)
    m = np.array(box.transform).reshape(4, 4)
    # T * C * R * S * -C applied to the origin: -C moves it to (0,0,-1), S keeps it, R (pi about y)
    # makes (0,0,1), C adds (0,0,1) and T (1,0,0): (1, 0, 2).
    np.testing.assert_allclose(m @ [0, 0, 0, 1], [1, 0, 2, 1], atol=1e-12)
    np.testing.assert_allclose(m @ [1, 0, 1, 1], [1 - 2, 0, 1, 1], atol=1e-12)
    assert box.corner1 == (-1.0, -1.0, -1.0) and box.corner2 == (1.0, 1.0, 1.0)
    np.testing.assert_allclose(np.array(cone.transform).reshape(4, 4)[:3, 3], [4, 5, 6])
    assert (cone.start, cone.end, cone.start_radius, cone.end_radius) == ((0, -1, 0), (0, 1, 0), 1.0, 0.0)


def test_def_use_and_groups(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + """
DEF Ball Separator { Material { diffuseColor 1 1 0 } Sphere { radius 0.5 } }
Translation { translation 0 3 0 }
USE Ball
Switch { whichChild 1  Cube { }  Cylinder { parts SIDES } }
LOD { range [ 10 ] Sphere { radius 7 } Cube { } }
PerspectiveCamera { position 0 0 10 }
PointLight { }
PerspectiveCamera { }
""")
    first, second, cylinder, lod = content(scene)
    assert first.radius == second.radius == 0.5
    assert first.materials[0].diffuse == second.materials[0].diffuse == (1.0, 1.0, 0.0)
    assert first.transform == n.IDENTITY
    np.testing.assert_allclose(np.array(second.transform).reshape(4, 4)[:3, 3], [0, 3, 0])
    assert isinstance(cylinder, n.Cylinder) and not cylinder.closed
    assert isinstance(lod, n.Sphere) and lod.radius == 7
    ignored = [w.message for w in scene.warnings if "ignored" in w.message]
    assert len(ignored) == 1 and "PerspectiveCamera" in ignored[0]  # one warning per ignored node type
    # The file has a light, so no default ones: the PointLight with the original's defaults.
    (light,) = lights(scene)
    assert (light.position, light.radius, light.luminance, light.on) == ((0.0, 1.0, 0.0), 1.0, 1.0, True)


def test_lights_as_the_original_makes_them(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + """
Translation { translation 10 0 0 }
PointLight { location 1 2 3 intensity 0.5 color 1 0 0 }
SpotLight { location 0 0 5 direction 0 0 -1 cutOffAngle 0.3 }
DirectionalLight { direction 0 -1 0 }
DirectionalLight { on FALSE }
Sphere { }
""")
    point, spot, sun, off = lights(scene)
    # Literal locations: the VRML transforms do not move a light.
    assert (point.position, point.luminance, point.color, point.radius) == ((1.0, 2.0, 3.0), 0.5, (1.0, 0.0, 0.0), 1.0)
    assert (spot.position, spot.radius) == ((0.0, 0.0, 5.0), 1.0)
    # A directional light: far away along -direction, with a sphere of radius 100000.
    assert (sun.position, sun.radius, sun.on) == ((0.0, 1e5, 0.0), 1e5, True)
    assert (off.position, off.on) == ((0.0, 1e5, 0.0), False)  # the original's default, not VRML's -z
    assert sum("DirectionalLight" in w.message for w in scene.warnings) == 1
    assert sum("SpotLight" in w.message for w in scene.warnings) == 1


def test_only_lights_that_are_off_get_the_default_lights(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + "PointLight { on FALSE }\nSphere { }\n")
    off, *default = lights(scene)
    assert not off.on and [light.position for light in default] == DEFAULT_LIGHTS


def test_per_part_cylinder_materials(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + """
Material { diffuseColor [ 1 0 0, 0 1 0, 0 0 1 ] }
MaterialBinding { value PER_PART }
Cylinder { radius 2 height 4 }
""")
    side, top, bottom = content(scene)
    assert isinstance(side, n.Cylinder) and (side.radius, side.start, side.end) == (2.0, (0, -2, 0), (0, 2, 0))
    assert isinstance(top, n.Disc) and top.center == (0, 2, 0)
    assert [o.materials[0].diffuse for o in (side, top, bottom)] == [(1, 0, 0), (0, 1, 0), (0, 0, 1)]


def test_use_of_an_undefined_name(write_scene, parse_scene) -> None:
    write_scene(HEADER + "USE Nothing\n", "model.wrl")
    with pytest.raises(bsdl.BSDLNameError) as info:
        parse_scene('using 3D;\nfile "model.wrl";\n')
    assert (info.value.line, info.value.column) == (2, 5)


def test_syntax_error_has_line_column_and_caret(write_scene, parse_scene) -> None:
    write_scene(HEADER + "Separator {\n  Sphere { radius 2 }\n  Cube { width 2 ] }\n}\n", "model.wrl")
    with pytest.raises(bsdl.BSDLSyntaxError) as info:
        parse_scene('using 3D;\nfile "model.wrl";\n')
    err = info.value
    assert Path(err.file).name == "model.wrl"
    assert (err.line, err.column) == (4, 18)
    lines = err.format().splitlines()
    assert lines[1] == "      Cube { width 2 ] }"
    assert lines[2] == "    " + " " * 17 + "^"


def test_unknown_node_type(write_scene, parse_scene) -> None:
    write_scene(HEADER + "Separator {\n  Teapot { }\n}\n", "model.wrl")
    with pytest.raises(bsdl.BSDLNameError) as info:
        parse_scene('using 3D;\nfile "model.wrl";\n')
    assert (info.value.line, info.value.column) == (3, 3)
    assert "Teapot" in info.value.message


def test_bad_field_and_bad_header(write_scene, parse_scene) -> None:
    write_scene(HEADER + "Sphere { size 2 }\n", "model.wrl")
    with pytest.raises(bsdl.BSDLTypeError) as info:
        parse_scene('using 3D;\nfile "model.wrl";\n')
    assert (info.value.line, info.value.column) == (2, 10)
    write_scene("#VRML V2.0 utf8\nShape { }\n", "model.wrl")
    with pytest.raises(bsdl.BSDLSyntaxError) as info:
        parse_scene('using 3D;\nfile "model.wrl";\n')
    assert info.value.line == 1 and "VRML 1.0" in info.value.message


def test_missing_vrml_file_warns_like_a_missing_bsdl_proxy(parse_scene) -> None:
    vrml = parse_scene('using 3D;\nfile "absent.wrl";\n')
    plain = parse_scene('using 3D;\nfile "absent.bsdl3";\n')
    (w_vrml,), (w_plain,) = vrml.warnings, plain.warnings
    assert w_vrml.category is w_plain.category
    assert w_vrml.message == w_plain.message.replace("absent.bsdl3", "absent.wrl")
    assert (w_vrml.loc.line, w_vrml.loc.column) == (w_plain.loc.line, w_plain.loc.column)
    assert vrml.objects[0].content is None


def test_rotation_is_in_radians(write_scene, parse_scene) -> None:
    scene = proxy_scene(write_scene, parse_scene, HEADER + f"Rotation {{ rotation 1 0 0 {math.pi / 2} }}\nSphere {{ }}\n")
    (sphere,) = content(scene)
    np.testing.assert_allclose(np.array(sphere.transform).reshape(4, 4) @ [0, 1, 0, 1], [0, 0, 1, 1], atol=1e-12)


def test_shapes_of_one_material_share_one_phong(write_scene, parse_scene) -> None:
    # Renderers key their texture caches on the objects: 6 faces of one Material, one Phong.
    items = content(proxy_scene(write_scene, parse_scene, CUBE))
    assert len({id(f.materials[0]) for f in items[:6]}) == 1


def test_a_def_use_chain_that_emits_nothing_is_refused(write_scene, parse_scene, monkeypatch) -> None:
    # 2^k visits without a shape: the limit counts visits, not only shapes.
    import bsdl.vrml

    monkeypatch.setattr(bsdl.vrml, "_MAX_SHAPES", 1000)
    chain = HEADER + "DEF A0 Group { }\n" + "".join(f"DEF A{i} Group {{ USE A{i - 1} USE A{i - 1} }}\n"
                                                  for i in range(1, 16))
    with pytest.raises(bsdl.BSDLError, match="visits"):
        proxy_scene(write_scene, parse_scene, chain, strict=False)
