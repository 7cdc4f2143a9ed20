"""The worked examples of building-reference.md §11, checked through the real chain: the corpus
scene parsed, its buildings expanded, posed with compat="booga"."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from test_building_oracle import CITY, needs_bare_hole

import bsdl
from bsdl.building import expand_buildings
from bsdl.building.geometry import front_frame, ledge
from bsdl.building.triangulate import triangulate
from bsdl.pose import PosedShape, pose


@cache
def _shapes(name: str) -> tuple[PosedShape, ...]:
    return pose(expand_buildings(bsdl.parse(CITY / f"{name}.bsdl3")), 0.0, compat="booga").shapes


def shapes(name: str, prefix: str) -> list[PosedShape]:
    """The posed shapes of a corpus city scene whose path starts with `prefix`, in order."""
    return [s for s in _shapes(name) if s.path.startswith(prefix)]


def approx(expected: list, abs: float = 1e-6):  # noqa: A002, ANN201 - pytest.approx of an array
    return pytest.approx(np.array(expected, dtype=float), abs=abs)


def verts(shape: PosedShape) -> list[tuple[float, ...]]:
    return [tuple(v) for v in shape.node.vertices]


def row_world(shape: PosedShape) -> np.ndarray:
    """The world matrix in the reference's row-vector convention."""
    return shape.to_world.T


def translation_row(shape: PosedShape) -> list[float]:
    return row_world(shape)[3, :3].tolist()


# ------------------------------------------------------------------------ §11.1 building_simple

SIMPLE_FOOTPRINT = [(-10, -10, 0), (-10, -30, 0), (10, -30, 0), (10, -10, 0), (30, -10, 0), (30, 10, 0),
                    (10, 10, 0), (10, 30, 0), (-10, 30, 0), (-10, 10, 0), (-30, 10, 0), (-30, -10, 0)]
SIMPLE_LEDGE = [(-12, -12, 10), (-12, -32, 10), (12, -32, 10), (12, -12, 10), (32, -12, 10), (32, 12, 10),
                (12, 12, 10), (12, 32, 10), (-12, 32, 10), (-12, 12, 10), (-32, 12, 10), (-32, -12, 10)]


def test_simple_default_walls_one_per_edge_in_building_coordinates() -> None:
    walls = shapes("building_simple", "building/walls#0/")
    assert len(walls) == 12
    assert verts(walls[0]) == [(-10, -10, 0), (-10, -30, 0), (-10, -30, 10), (-10, -10, 10)]
    assert verts(walls[11]) == [(-30, -10, 0), (-10, -10, 0), (-10, -10, 10), (-30, -10, 10)]
    assert all(np.array_equal(w.to_world, np.eye(4)) for w in walls)
    assert type(walls[0].material.materials[-1]).__name__ == "Whitted"  # the building's sandstein


def test_simple_bottomflat_is_the_footprint_lifted_by_its_height() -> None:
    (bottom,) = shapes("building_simple", "building/bottomflat#1/")
    assert verts(bottom) == SIMPLE_FOOTPRINT
    assert translation_row(bottom) == [0, 0, 0.01]


def test_simple_roofpoint_ledge_and_triangle_order() -> None:
    P = ledge(2.0, [(x, y, 10.0) for x, y, _ in SIMPLE_FOOTPRINT])
    assert P == SIMPLE_LEDGE
    mesh = [(0, 0, 20), (-25, 0, 20), (25, 0, 20), (0, 25, 20), (0, -25, 20)]
    _, tris = triangulate(P, [], [tuple(map(float, m)) for m in mesh])
    assert tris == [(9, 0, 12), (16, 0, 1), (1, 2, 16), (11, 0, 13), (10, 13, 9), (13, 10, 11), (15, 8, 9),
                    (13, 0, 9), (3, 0, 16), (0, 3, 12), (3, 16, 2), (12, 3, 6), (14, 3, 4), (15, 6, 7),
                    (15, 9, 6), (5, 6, 14), (5, 14, 4), (6, 3, 14), (15, 7, 8), (6, 9, 12)]
    roof = shapes("building_simple", "building/roofpoint#2/")
    assert len(roof) == 44
    assert verts(roof[0]) == [(0, 0, 20), (-12, 12, 10), (-25, 0, 20)]
    assert verts(roof[1]) == [(0, -25, 20), (-12, -12, 10), (-12, -32, 10)]
    assert verts(roof[19]) == [(0, 25, 20), (0, 0, 20), (12, 12, 10)]
    # the ledge ring: clockwise seen from above
    assert verts(roof[20]) == [(-30, 10, 10), (-32, 12, 10), (-12, 12, 10)]
    assert verts(roof[43]) == [(10, -30, 10), (12, -32, 10), (-12, -32, 10)]


def test_simple_roofuser_copy_sits_on_the_roof_base_plus_its_height() -> None:
    user = shapes("building_simple", "building/roofuser#3/")
    assert user and all(translation_row(s) == [0, 0, 20] for s in user if s.type == "cylinder")


# ------------------------------------------------------------------------- §11.2 building_roof


def test_roof_gable_from_fronttri_peaks() -> None:
    roof = shapes("building_roof", "building/roofpoint#1/")
    assert len(roof) == 16
    assert verts(roof[0]) == [(-12, -22, 20), (0, -22, 25), (-12, 22, 20)]
    assert verts(roof[1]) == [(-12, 22, 20), (0, -22, 25), (0, 22, 25)]
    assert verts(roof[2]) == [(0, 22, 25), (12, -22, 20), (12, 22, 20)]
    assert verts(roof[3]) == [(12, -22, 20), (0, 22, 25), (0, -22, 25)]
    assert verts(roof[4]) == [(-12, 22, 20), (0, 22, 25), (-10, 20, 20)]


def test_roof_fronttri_wall_and_frame() -> None:
    (wall,) = shapes("building_roof", "building/fronttri#2/polygon")
    assert verts(wall) == [(0, 0, 0), (20, 0, 0), (20, 20, 0), (10, 25, 0), (0, 20, 0)]
    w = row_world(wall)
    assert w[:3, :3].tolist() == [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    assert w[3, :3].tolist() == [-10, -20, 0]


@needs_bare_hole
def test_roof_face_item_cells_and_holes() -> None:
    (wall,) = shapes("building_roof", "building/fronttri#2/polygon")
    assert np.array([tuple(v) for v in wall.node.holes[0]]) == approx(
        [(0.02, 0.02, 0), (19.98, 0.02, 0), (19.98, 19.98, 0), (0.02, 19.98, 0)])
    cells = shapes("building_roof", "building/fronttri#2/faceitem#1/list/cell/")
    assert [translation_row(c) for c in cells] == [[-10, -20, 0], [-10, -20, 10], [0, -20, 0], [0, -20, 10]]
    assert verts(cells[0]) == [(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0)]
    assert np.array([tuple(v) for v in cells[0].node.holes[0]]) == approx(
        [(2.006, 1.6048, 0), (7.994, 1.6048, 0), (7.994, 6.3952, 0), (2.006, 6.3952, 0)])
    (door,) = shapes("building_roof", "building/fronttri#4/faceitem#2/list/cell/")
    assert np.array([tuple(v) for v in door.node.holes[0]]) == approx(
        [(7.90435, 0.0075, 0), (12.2456, 0.0075, 0), (12.2456, 7.4925, 0), (7.90435, 7.4925, 0)], abs=1e-4)


def test_roof_window_copies_in_cell_order() -> None:
    windows = [s for s in shapes("building_roof", "building/fronttri#2/faceitem#1/list/window/")
               if s.node.loc.line == shapes("building_roof", "building/fronttri#2/faceitem#1/list/window/")[0]
               .node.loc.line]
    assert [translation_row(s) for s in windows][:4] == [[-5, -20, 4], [-5, -20, 14], [5, -20, 4], [5, -20, 14]]


def test_roof_snatch_hits_the_east_slope() -> None:
    chimney = shapes("building_roof", "building/snatch#6/")
    assert chimney
    assert all(translation_row(s)[2] == 22.916666666666664 for s in chimney
               if np.array_equal(s.node.transform, bsdl.nodes.IDENTITY))


# ---------------------------------------------------------------------- §11.3 building_example


def test_example_front_frame_and_tunnel() -> None:
    (wall,) = shapes("building_example", "building/frontrect#1/polygon")
    w = row_world(wall)
    assert w[:3, :3].tolist() == [[-1, 0, 0], [0, 0, 1], [0, 1, 0]]
    assert w[3, :3].tolist() == [200, 100, 0]
    assert verts(wall) == [(0, 0, 0), (400, 0, 0), (400, 50, 0), (0, 50, 0)]
    assert np.array([tuple(v) for v in wall.node.holes[0]]) == approx(
        [(170.06, 0.025, 0), (229.94, 0.025, 0), (229.94, 24.975, 0), (170.06, 24.975, 0)])
    tunnel = shapes("building_example", "building/frontrect#1/facetunnel#1/")
    assert len(tunnel) == 13
    assert np.array(verts(tunnel[0])[:4]) == approx([(170, 0, 0), (182, 0, 0), (182, 12.5, 0), (183.235, 15.463, 0)],
                                                 abs=1e-3)
    assert np.array(verts(tunnel[1])[:2]) == approx([(170, 25, -50), (230, 25, -50)])
    assert np.array(verts(tunnel[2])) == approx([(182, 0, 0), (182, 0, -50), (182, 12.5, -50), (182, 12.5, 0)])


def test_example_arbour_slab_back_wall_and_ceiling() -> None:
    slab, back, ceiling = shapes("building_example", "building/frontrect#5/facearbour#1/")
    assert slab.type == "polyextrude" and slab.node.height == 0.5
    assert len(slab.node.vertices) == 34
    assert np.array(verts(slab)[:4]) == approx([(0, 0, -0.5), (8, 0, -0.5), (8, 12.5, -0.5), (9.32945, 17.0918, -0.5)],
                                            abs=1e-4)
    assert verts(back) == [(0, 0, -5), (120, 0, -5), (120, 25, -5), (0, 25, -5)]
    assert verts(ceiling) == [(120, 25, -5), (0, 25, -5), (0, 25, 0), (120, 25, 0)]


def test_example_roofplane_ledges_then_faces() -> None:
    roof = shapes("building_example", "building/roofplane#9/")
    assert len(roof) == 10
    assert verts(roof[0]) == [(205, 105, 50), (205, -105, 50), (-205, -105, 50), (-205, 105, 50)]
    assert [tuple(v) for v in roof[0].node.holes[0]] == [(-200, 100, 50), (-200, -100, 50), (200, -100, 50),
                                                          (200, 100, 50)]
    assert verts(roof[1]) == [(-150, -50, 50), (-150, 50, 50), (150, 50, 50), (150, -50, 50)]
    assert np.array(verts(roof[2])) == approx([(-205, -105, 50), (-175, -75, 67.3205), (-175, 75, 67.3205),
                                            (-205, 105, 50)], abs=1e-4)
    assert np.array(verts(roof[6])) == approx([(-145, 45, 50), (-175, 75, 67.3205), (-175, -75, 67.3205),
                                            (-145, -45, 50)], abs=1e-4)


def test_example_bottoms() -> None:
    (flat,) = shapes("building_example", "building/bottomflat#10/")
    assert len(flat.node.holes) == 1 and translation_row(flat) == [0, 0, 0.01]
    slab, ring = shapes("building_example", "building/bottomborder#11/")
    assert translation_row(slab) == [0, 0, 25]
    assert (slab.node.height, ring.node.height) == (1, 2)
    assert verts(slab) == [(201, 101, 0), (-201, 101, 0), (-201, -101, 0), (201, -101, 0)]
    assert [tuple(v) for v in ring.node.holes[0]] == [(200, 100, 0), (-200, 100, 0), (-200, -100, 0),
                                                       (200, -100, 0)]


def test_example_snatched_dormers_turn_down_the_slope() -> None:
    nulls = [s for s in shapes("building_example", "building/snatch#") if s.path.endswith("dormer/building/nullobject")]
    assert len(nulls) == 18
    north = [s for s in nulls if row_world(s)[3, 1] == 92.5]
    assert len(north) == 6
    for s in north:
        w = row_world(s)
        assert w[:2, :3].tolist() == [[0, 1, 0], [-1, 0, 0]]
        assert w[3, 2] == 57.216878364870354
    east_west = [s for s in nulls if abs(row_world(s)[3, 0]) == 192.5]
    assert len(east_west) == 6 and all(row_world(s)[3, 2] == 57.2168783648703 for s in east_west)


def test_example_dormer_fronts_and_layered_roof() -> None:
    prefix = "building/snatch#13/dormer/building/"
    (tri,) = shapes("building_example", prefix + "fronttri#1/")
    assert verts(tri) == [(0, 0, 0), (10, 0, 0), (10, 6, 0), (0, 7.5, 0), (0, 6, 0)]
    layer = shapes("building_example", prefix + "rooflayer#5/")
    assert len(layer) == 17
    assert verts(layer[0]) == [(0, -2.5, 6), (0, 2.5, 6), (0.5, 3, 6)]
    assert np.array(verts(layer[16])) == approx([(0.5, -3, 6.1), (0.5, 3, 6.1), (-10.5, 3, 7.6), (-10.5, -3, 7.6)])


def test_front_frame_rows() -> None:
    m = front_frame((10.0, -20.0, 0.0), (10.0, 20.0, 0.0))
    assert m == [[0, 1, 0], [0, 0, 1], [1, 0, 0], [10, -20, 0]]
