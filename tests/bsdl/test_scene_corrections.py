"""The original's scene-level behaviour the pose reproduces (booga-shading.md §5, §6.2, §11):
textures used through `define` lose their own transforms under --compat booga, and every point
light, on or off, owns a sphere that moves with the hierarchy above it (both pose paths agree
on them: tests/bsdl/test_pose_paths.py)."""

from __future__ import annotations

from itertools import count
from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl import nodes as n
from bsdl.pose import pose, to_json

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"

HEADER = """using 3D;
camera { perspective { eye [0,-20,5]; lookat [0,0,0]; } }
define m0 matte { diffuse [0.8, 0.2, 0.2]; }
define m1 phong { diffuse [0.1, 0.4, 0.1]; }
"""

_NUMBER = count()


def scene_of(directory: Path, body: str, header: str = HEADER) -> bsdl.Scene:
    path = directory / f"scene{next(_NUMBER)}.bsdl3"
    path.write_text(header + body + "\n")
    return bsdl.parse(path)


def scale_of(material: n.Material) -> list[float]:
    """The diagonal of a texture's transform (the scenes here only scale)."""
    return np.diag(np.array(material.transform).reshape(4, 4))[:3].tolist()


def first_texture(scene: bsdl.Scene, compat: str | None) -> n.Material:
    return pose(scene, 0.0, compat=compat).shapes[0].material.materials[-1]


# ------------------------------------------------------------------------- the texture-copy bug


@pytest.mark.parametrize("name", ["box", "triangle"])
def test_corpus_defined_checker_loses_its_scale_under_compat(name: str) -> None:
    """`define boxColor checker { ... scale [.2,.2,.2]; }`: 0.1-unit cells by default, the
    original's 0.5-unit ones (its copy dropped the scale) under --compat booga."""
    path = CORPUS / "primitives3D" / f"{name}.bsdl3"
    if not path.exists():
        pytest.skip(f"no corpus at {CORPUS}")
    scene = bsdl.parse(path)
    for compat, expected in ((None, [0.2] * 3), ("booga", [1.0] * 3)):
        shapes = pose(scene, 0.0, compat=compat).shapes
        assert shapes and all(isinstance(s.material.materials[-1], n.Checker) for s in shapes)
        assert all(scale_of(s.material.materials[-1]) == pytest.approx(expected) for s in shapes), compat


CHECKER = "checker {{ even {{ m0; }} odd {{ m1; }} {} }}"


def test_inline_checker_keeps_its_scale_in_both_modes(tmp_path: Path) -> None:
    scene = scene_of(tmp_path, f"box ([0,0,0], [1,1,1]) {{ {CHECKER.format('scale [.2,.2,.2];')} }}")
    for compat in (None, "booga"):
        assert scale_of(first_texture(scene, compat)) == pytest.approx([0.2] * 3)


def test_a_use_keeps_its_own_transforms(tmp_path: Path) -> None:
    """The copy is made first, then the use's block transforms it: only those are left."""
    scene = scene_of(tmp_path, f"define c {CHECKER.format('scale [.2,.2,.2];')}\n"
                               "box ([0,0,0], [1,1,1]) { c { scale [2,2,2]; } }")
    assert scale_of(first_texture(scene, None)) == pytest.approx([0.4] * 3)
    assert scale_of(first_texture(scene, "booga")) == pytest.approx([2.0] * 3)


@pytest.mark.parametrize("texture", [
    "texture { m0; scale [.5,.5,.5]; }",
    'shader "none.bsl" { scale [.5,.5,.5]; }',
    'polygonmapper ("none.ppm") { ambient [0,0,0]; scale [.5,.5,.5]; }',
])
def test_lists_shaders_and_mappers_lose_their_transforms_too(tmp_path: Path, texture: str) -> None:
    scene = scene_of(tmp_path, f"define t {texture}\nsphere (1, [0,0,0]) {{ t; }}")
    assert scale_of(first_texture(scene, None)) == pytest.approx([0.5] * 3)
    assert scale_of(first_texture(scene, "booga")) == pytest.approx([1.0] * 3)


def test_children_of_a_copied_checker_keep_their_transforms(tmp_path: Path) -> None:
    """Inside a defined checker: a defined checker is a copy itself (its scale is lost), an
    inline one is not; the outer copy drops only the outer checker's own rotation."""
    body = (f"define inner {CHECKER.format('scale [.5,.5,.5];')}\n"
            f"define outer checker {{ even {{ inner; }} odd {{ {CHECKER.format('scale [.25,.25,.25];')} }} "
            "scale [2,2,2]; }\n"
            "sphere (1, [0,0,0]) { outer; }")
    scene = scene_of(tmp_path, body)
    default, booga = first_texture(scene, None), first_texture(scene, "booga")
    assert scale_of(default) == pytest.approx([2.0] * 3) and scale_of(booga) == pytest.approx([1.0] * 3)
    assert scale_of(default.even) == pytest.approx([0.5] * 3) and scale_of(booga.even) == pytest.approx([1.0] * 3)
    assert scale_of(default.odd) == pytest.approx([0.25] * 3) and scale_of(booga.odd) == pytest.approx([0.25] * 3)


def test_plain_materials_and_inline_textures_are_left_alone(tmp_path: Path) -> None:
    """Only the four texture kinds are marked, and the default JSON does not show the mark."""
    scene = scene_of(tmp_path, f"sphere (1, [0,0,0]) {{ m0; }}\nbox ([0,0,0], [1,1,1]) {{ {CHECKER.format('')} }}")
    for shape in pose(scene, 0.0, compat="booga").shapes:
        assert shape.material.materials[-1].copy_transform is None
    scene = scene_of(tmp_path, f"define c {CHECKER.format('scale [.2,.2,.2];')}\nbox ([0,0,0], [1,1,1]) {{ c; }}")
    record = to_json(pose(scene, 0.0))["shapes"][0]["material"]
    assert "copy_transform" not in record and record["transform"][0] == pytest.approx(0.2)
    assert to_json(pose(scene, 0.0, compat="booga"))["shapes"][0]["material"]["transform"][0] == 1.0


def test_uses_without_transforms_share_one_texture_object(tmp_path: Path) -> None:
    """As before the mark: renderers key their material caches on the objects."""
    scene = scene_of(tmp_path, f"define c {CHECKER.format('scale [.2,.2,.2];')}\n"
                               "box ([0,0,0], [1,1,1]) { c; }\nbox ([2,0,0], [3,1,1]) { c; }\n"
                               "box ([4,0,0], [5,1,1]) { c { scale [2,2,2]; } }")
    for compat in (None, "booga"):
        a, b, c = (s.material.materials[-1] for s in pose(scene, 0.0, compat=compat).shapes)
        assert a is b and c is not a


def test_compat_copies_are_made_once_per_scene(tmp_path: Path) -> None:
    """The same texture objects at every frame (renderers key their caches on them)."""
    scene = scene_of(tmp_path, f"define c {CHECKER.format('scale [.2,.2,.2];')}\n"
                               "move { action (0, 10) { direction ([1,0,0]); } box ([0,0,0], [1,1,1]) { c; } }")
    cache: dict = {}
    a = pose(scene, 0.0, compat="booga", cache=cache).shape_records[0][3][0]
    b = pose(scene, 5.0, compat="booga", cache=cache).shape_records[0][3][0]
    assert a is b and scale_of(a[-1]) == [1.0] * 3


# ------------------------------------------------------------------------------- light spheres


LIGHTS = """list {
  pointLight (1, [1,1,1]) { position [0,0,10]; }
  move { action (0, 10) { direction ([0,0,10]); }
    list { pointLight (.5, [1,1,1]) { position [1,0,0]; radius 2; off; } } }
  translate [1,2,3];
}
ambientLight (.2, [1,1,1]);
sphere (1, [0,0,0]);
"""


def test_every_point_light_has_a_sphere_on_or_off(tmp_path: Path) -> None:
    scene = scene_of(tmp_path, LIGHTS)
    posed = pose(scene, 5.0)
    assert [lt.type for lt in posed.lights] == ["point", "ambient"]  # only the lights that are on
    spheres = posed.light_spheres
    assert [(s.on, s.radius) for s in spheres] == [(True, 1.0), (False, 2.0)]  # document order
    np.testing.assert_allclose(spheres[0].center, [1, 2, 13])
    np.testing.assert_allclose(spheres[0].to_world, posed.lights[0].to_world)
    np.testing.assert_allclose(spheres[1].center, [2, 2, 8])  # moved by half the move, then the list
    np.testing.assert_allclose(spheres[1].position, [1, 0, 0])
    assert spheres[1].loc.line == HEADER.count("\n") + 4  # the off light's line


def test_compat_spheres_move_although_their_lights_do_not(tmp_path: Path) -> None:
    posed = pose(scene_of(tmp_path, LIGHTS), 5.0, compat="booga")
    np.testing.assert_allclose(posed.lights[0].position, [0, 0, 10])  # the literal position
    np.testing.assert_allclose(posed.light_spheres[0].center, [1, 2, 13])  # the hierarchy's
    np.testing.assert_allclose(posed.light_spheres[0].to_world[:3, 3], [1, 2, 3])


def test_spheres_enter_hash_and_json_only_where_they_say_more_than_the_lights(tmp_path: Path) -> None:
    on = scene_of(tmp_path, "pointLight (1, [1,1,1]) { position [0,0,10]; }\nsphere (1, [0,0,0]);")
    posed = pose(on, 0.0)
    assert not posed.extra_light_spheres and "light_spheres" not in to_json(posed)

    def posed_with_off_light(at: str, compat: str | None = None) -> object:
        body = f"pointLight (1, [1,1,1]) {{ position {at}; off; }}\nsphere (1, [0,0,0]);"
        return pose(scene_of(tmp_path, body), 0.0, compat=compat)

    for compat in (None, "booga"):
        a, b = posed_with_off_light("[0,0,10]", compat), posed_with_off_light("[0,0,20]", compat)
        assert a.extra_light_spheres and to_json(a)["light_spheres"][0]["center"] == [0, 0, 10]
        assert a.lights == () and a.hash != b.hash  # the light does nothing, but its sphere moved
    # Under compat a sphere that moves with an animation changes the hash of a frame.
    moving = scene_of(tmp_path, "move { action (0, 10) { direction ([0,0,10]); } "
                                "list { pointLight (1, [1,1,1]) { position [0,0,10]; } } }\nsphere (1, [0,0,0]);")
    frames = [pose(moving, f, compat="booga") for f in (0.0, 5.0)]
    assert not frames[0].extra_light_spheres and frames[1].extra_light_spheres
    assert frames[0].hash != frames[1].hash
