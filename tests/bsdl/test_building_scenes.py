"""The building expansion as part of a scene: buildings inside defines, lists, transforms and
animations; scenes without buildings untouched; BOOGA's messages as warnings or errors; the
parts the corpus does not exercise (roofflat, roofborder, open bottomborder, bottomuser, front
with facewall and depth, face-item flags, off and flat buildings)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl.building import BuildingSpikeError, expand_buildings
from bsdl.building.geometry import (
    INSIDE,
    ON_BOUND,
    OUTSIDE,
    invert,
    multiply,
    offset,
    point_in_polygon,
    remove_collinear,
)
from bsdl.pose import pose

HEADER = "using 3D;\ndefine red matte { diffuse [1,0,0]; };\ndefine knob box([-1,-1,0],[1,1,1]);\n"
SQUARE = "[0,0,0], [20,0,0], [20,20,0], [0,20,0]"


def expand(write_scene: Callable[..., Path], body: str) -> bsdl.Scene:
    return expand_buildings(bsdl.parse(write_scene(HEADER + body)))


def shapes(scene: bsdl.Scene, frame: float = 0.0) -> list:
    return list(pose(scene, frame, compat="booga").shapes)


def building_warnings(scene: bsdl.Scene) -> list[str]:
    return [w.message for w in scene.warnings if "[" in w.message]


# ------------------------------------------------------------------------------- scene level


def test_a_scene_without_buildings_comes_back_as_the_same_object(write_scene: Callable[..., Path]) -> None:
    scene = bsdl.parse(write_scene(HEADER + "list { sphere (1, [0,0,0]); knob; };\n"))
    assert expand_buildings(scene) is scene


def test_buildings_in_defines_lists_transforms_and_animations(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""
define house building (10, {SQUARE}) {{ roofflat; red; }};
list {{ house {{ transform {{ translate [100, 0, 0]; }}; }}; house; }};
turn {{ action (0, 10, 1) {{ alpha (90, "id", 0, 1, 0); axis ([0,0,1]); center ([0,0,0]); }} house; }};
""")
    assert not any(isinstance(o, bsdl.nodes.BuildingPart) for o in scene.objects)
    lst = scene.objects[0]
    # one define, expanded once: both uses share the expanded building
    assert lst.items[0].target is lst.items[1].target
    roofs = [s for s in shapes(scene) if "roofflat" in s.path]
    assert len(roofs) == 3
    assert roofs[0].to_world[:3, 3].tolist() == [100, 0, 10]
    assert roofs[1].to_world[:3, 3].tolist() == [0, 0, 10]
    turned = [s for s in shapes(scene, 10.0) if "roofflat" in s.path][2]
    assert not np.allclose(turned.to_world, roofs[2].to_world)
    assert all(type(s.material.materials[-1]).__name__ == "Matte" for s in roofs)


def test_pose_paths_name_the_building_parts(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""building (10, {SQUARE}) {{
  frontrect (0) {{ faceitem ([0,0],[1,1],1,1) {{ knob; wallon; }}; }};
  roofflat; }};""")
    paths = [s.path for s in shapes(scene)]
    assert paths == ["building/nullobject", "building/frontrect#1/polygon",
                     "building/frontrect#1/faceitem#1/list/knob/box", "building/frontrect#1/faceitem#1/list/polygon",
                     "building/roofflat#2/polygon"]


# ---------------------------------------------------------------------------------- messages


def test_messages_become_warnings_with_the_part_location(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""building (10, {SQUARE}) {{
  frontrect (7);
  fronttri (1, 0, [0.5, 0.5]);
  roofplane (1, 3);
  facewall ([0,0],[1,1]);
}};""")
    messages = building_warnings(scene)
    assert "frontrect: [Front::createSubject] front (7,0) is out of bounds" in messages
    assert any("[FrontTriangle::addVertex]" in m and "out of bounds" in m for m in messages)
    assert "roofplane: [RoofPlane::setAngle] angle less then 5 deg. " in messages
    assert "facewall: [BuildingObject::getSubject] no parent building" in messages
    lines = {w.message.split(":")[0]: w.loc.line for w in scene.warnings if "[" in w.message}
    assert lines["frontrect"] == 5 and lines["roofplane"] == 7


def test_building_vertex_checks_drop_vertices(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, "building (10, [0,0,0], [0,0,0], [20,0,0], [20,20,1], [20,20,0]) { roofflat; };")
    messages = building_warnings(scene)
    assert any("two consecutive vertices" in m for m in messages)
    assert any("has not the same z-value" in m for m in messages)
    (roof,) = [s for s in shapes(scene) if "roofflat" in s.path]
    assert [tuple(v) for v in roof.node.vertices] == [(0, 0, 0), (20, 0, 0), (20, 20, 0)]


def test_an_offset_across_a_spike_is_an_error_where_the_original_exited(write_scene: Callable[..., Path]) -> None:
    path = write_scene(HEADER + "building (10, [0,0,0], [10,0,0], [5,0,0], [5,5,0]) { roofflat (1); };")
    with pytest.raises(BuildingSpikeError) as info:
        expand_buildings(bsdl.parse(path))
    assert isinstance(info.value, bsdl.BSDLError) and info.value.loc.line == 4


# -------------------------------------------------------------------------------- parts


def test_off_and_flat_buildings(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""building (10, {SQUARE}) {{ off; roofflat; }};
building (0, {SQUARE}) {{ roofflat; snatch ([1,1]) {{ knob; }}; }};""")
    out = shapes(scene)
    assert [s.type for s in out if s.path.startswith("building/")][:1] == ["nullobject"]
    assert "[Building::checkBuilding] height is not positive" in " ".join(building_warnings(scene))
    assert not [s for s in out if s.type in ("polygon", "box") and "roofflat" in s.path]


def test_roofflat_and_roofborder_with_a_courtyard(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""building (10, {SQUARE}) {{
  hole ([5,5,0], [5,15,0], [15,15,0], [15,5,0]);
  roofflat (1) {{ height 0.5; }};
  roofborder (1, 0.5, 1, 0.2);
}};""")
    flat, slab, ring = [s for s in shapes(scene) if "roof" in s.path]
    assert flat.to_world[:3, 3].tolist() == [0, 0, 10.5]
    assert [tuple(v) for v in flat.node.vertices] == [(-1, -1, 0), (21, -1, 0), (21, 21, 0), (-1, 21, 0)]
    assert [tuple(v) for v in flat.node.holes[0]] == [(6, 6, 0), (6, 14, 0), (14, 14, 0), (14, 6, 0)]
    assert slab.node.height == 0.2 and ring.node.height == 1
    assert [tuple(v) for v in ring.node.holes[0]] == [(-0.5, -0.5, 0), (20.5, -0.5, 0), (20.5, 20.5, 0),
                                                       (-0.5, 20.5, 0)]
    assert slab.to_world[:3, 3].tolist() == [0, 0, 10]


def test_roofborder_without_parameters_warns_and_uses_zero(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"building (10, {SQUARE}) {{ roofborder; }};")
    assert any("roofborder without parameters" in w.message for w in scene.warnings)
    (slab,) = [s for s in shapes(scene) if "roofborder" in s.path]
    assert slab.node.height == 0


@pytest.mark.parametrize(("ledge", "slabs"), [(0.5, 1), (2, 2)])
def test_open_bottomborder_keeps_its_slab_only_past_the_border_height(
        write_scene: Callable[..., Path], ledge: float, slabs: int) -> None:
    scene = expand(write_scene, f"building (10, {SQUARE}) {{ bottomborder ({ledge}, 0.5, 1, 0.2) {{ open; }}; }};")
    assert len([s for s in shapes(scene) if "bottomborder" in s.path]) == slabs


def test_bottomuser_and_roofuser_copies(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, "building (10, [0,0,2], [20,0,2], [20,20,2]) { bottomuser { knob; }; "
                                "roofuser { knob; height 1; }; };")
    bottom, roof = [s for s in shapes(scene) if s.type == "box"]
    assert bottom.to_world[:3, 3].tolist() == [0, 0, 2]
    assert roof.to_world[:3, 3].tolist() == [0, 0, 13]


def test_front_with_facewall_pushed_back_by_depth(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"building (10, {SQUARE}) {{ front (1) {{ facewall ([0.1,0.1],[0.4,0.9]) "
                                "{ depth 0.5; }; }; };")
    out = shapes(scene)
    assert [s.type for s in out] == ["nullobject", "nullobject", "polygon"]
    wall = out[2]
    assert [tuple(v) for v in wall.node.vertices] == [(2, 1, 0), (8, 1, 0), (8, 9, 0), (2, 9, 0)]
    # front (1): edge (20,0) -> (20,20); local +z points outwards (+x); the face sits 0.5 inside
    p = wall.to_world @ np.array([2.0, 1.0, 0.0, 1.0])
    assert p[:3].tolist() == [19.5, 2, 1]


def test_faceitem_column_and_row_flags(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"""building (10, {SQUARE}) {{ frontrect (0) {{
  faceitem ([0.1,0.1],[0.9,0.9], 2, 2) {{ knob; bothcolumn; toprow; }}; }}; }};""")
    knobs = [s for s in shapes(scene) if s.type == "box"]
    assert len(knobs) == 3 * 2  # columns 0..2 (both ends), rows 1..2 (top, not bottom)


def test_fronts_without_faces_keep_the_default_walls_too(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, f"building (10, {SQUARE}) {{ frontrect (0); }};")
    paths = [s.path for s in shapes(scene)]
    assert paths.count("building/walls#0/polygon") == 4 and paths.count("building/frontrect#1/polygon") == 1


def test_arbour_without_feet_and_tunnel_with_floor(write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, """building (10, [0,0,0], [40,0,0], [40,40,0], [0,40,0]) {
  hole ([10,10,0], [10,30,0], [30,30,0], [30,10,0]);
  frontrect (0) { facetunnel ([0.4,0],[0.6,0.5],[0.4,0],[0.6,0.5], 0, 1) { wallon; }; };
  frontrect (0, 1);
  frontrect (2) { facearbour ([0.1,0], [0.9, 0.5], 2) { bezierparm2 0; }; };
};""")
    tunnel = [s for s in shapes(scene) if "facetunnel" in s.path]
    # S1, reversed S2, np + 2 jamb/vault quads, the floor
    assert len(tunnel) == 2 + 9 + 1
    (slab,) = [s for s in shapes(scene) if s.type == "polyextrude"]
    assert len(slab.node.vertices) == 1 + 2 * 8 + 3  # no feet: only the arch points per column


# ---------------------------------------------------------------------------------- helpers


def test_remove_collinear_restarts_and_rotates_the_start() -> None:
    # what the top polygon of a square with a frontrect on every edge looks like before cleaning
    v = [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 1.0)]
    top = [v[0], v[0], v[1], v[1], v[1], v[2], v[2], v[2], v[3], v[3], v[3], v[0]]
    assert remove_collinear(top) == [v[1], v[2], v[3], v[0]]


def test_point_on_the_extension_of_a_horizontal_edge_is_on_the_bound() -> None:
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    assert point_in_polygon((0.5, 0.5), square) == INSIDE
    assert point_in_polygon((2, 0.5), square) == OUTSIDE
    assert point_in_polygon((5, 1), square) == ON_BOUND


def test_offset_moves_a_ccw_loop_outwards_along_the_miters() -> None:
    loop = [(0.0, 0.0, 3.0), (10.0, 0.0, 3.0), (10.0, 10.0, 3.0)]
    out = offset(1.0, loop)
    assert out[1][2] == 3 and out[1][0] > 10 and out[1][1] < 0


def test_invert_is_booga_block_inverse() -> None:
    m = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [10.0, -20.0, 5.0]]
    assert multiply(m, invert(m)) == [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]]


def test_an_item_sticking_out_of_its_front_cuts_its_object_holes_into_the_wall(
        write_scene: Callable[..., Path]) -> None:
    scene = expand(write_scene, """building (10, [0,0,0], [20,0,0], [20,20,0], [0,20,0]) { frontrect (0) {
  faceitem ([-0.1,0.1],[0.5,0.5], 2, 1) { knob; hole ([0,0],[1,0],[1,1],[0,1]); }; }; };""")
    out = shapes(scene)
    (wall,) = [s for s in out if s.path == "building/frontrect#1/polygon"]
    # cells at x = -2 and 4 (step 6): the first hole lies outside the front, the second is cut
    assert [[tuple(v) for v in h] for h in wall.node.holes] == [[(4, 1, 0), (5, 1, 0), (5, 2, 0), (4, 2, 0)]]
    assert [s.type for s in out if "faceitem" in s.path] == ["box", "box"]  # objects, no cell walls


def test_courtyard_roofs_of_every_kind_expand(write_scene: Callable[..., Path]) -> None:
    court = "hole ([10,10,0], [10,30,0], [30,30,0], [30,10,0]);"
    big = "[0,0,0], [40,0,0], [40,40,0], [0,40,0]"
    scene = expand(write_scene, f"""
building (10, {big}) {{ {court} rooflayer ([1,0,0], [-2,3,0]); }};
building (10, {big}) {{ {court} roofpoint (1, [20, 5, 3], [20, 35, 3]); }};
building (10, {big}) {{ {court} roofpoint (1) {{ ledgeoff; }}; }};
building (10, [0,0,0], [30,0,0], [30,10,0], [10,10,0], [10,30,0], [0,30,0]) {{
  roofplane (1, 30) {{ height 2; }}; snatch ([5, 5]) {{ knob; }}; }};
""")
    out = shapes(scene)
    layer = [s for s in out if "rooflayer" in s.path]
    # 2 layers x 2 loops x 4 edges x 2 triangles, then the top polygon with the courtyard hole
    assert [s.type for s in layer].count("triangle") == 32 and len(layer[-1].node.holes) == 1
    assert all(s.type == "triangle" for s in out if "roofpoint" in s.path)
    plane = [s for s in out if "roofplane" in s.path]
    assert len(plane) == 1 + 6 and all(s.to_world[2, 3] == 2 for s in plane)
    (knob,) = [s for s in out if "snatch" in s.path]
    assert 12 < knob.to_world[2, 3] < 20  # on the slope, above the eaves (10 + height 2)


def test_strict_expansion_raises_the_first_message() -> None:
    loc = bsdl.Loc("scene.bsdl3", 3)
    roof = bsdl.nodes.BuildingPart("roofplane", loc, params=(1.0, 3.0))
    house = bsdl.nodes.BuildingPart("building", loc, params=(10.0, (0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 20.0, 0.0)),
                                    items=(roof,))
    scene = bsdl.Scene("scene.bsdl3", (house,))
    assert [w.message for w in expand_buildings(scene).warnings] == [
        "roofplane: [RoofPlane::setAngle] angle less then 5 deg. "]
    with pytest.raises(bsdl.BSDLError, match="angle less then 5") as info:
        expand_buildings(scene, strict=True)
    assert info.value.loc == loc
