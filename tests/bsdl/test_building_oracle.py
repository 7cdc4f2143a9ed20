"""The building expansion against the original's own dumps (shared/oracle/city_*.jsonl): every
primitive of every corpus city scene, in order, with its type, local vertices, hole count,
world matrix (bit for bit), PolygonExtrude's local box and its innermost texture."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl.building import expand_buildings
from bsdl.pose import PosedShape, pose

SHARED = Path(__file__).resolve().parents[3] / "shared"
ORACLE = SHARED / "oracle"
CITY = SHARED / "corpus" / "city"
EPS = 1e-5

# The oracle's class names -> our primitive keywords (PosedShape.type).
TYPES = {"Polygon3D": "polygon", "Triangle3D": "triangle", "PolygonExtrude": "polyextrude", "Box3D": "box",
         "Cylinder3D": "cylinder", "Sphere3D": "sphere", "Cone3D": "cone", "Disc3D": "disc",
         "NullObject3D": "nullobject"}


@cache
def _parser_keeps_bare_hole() -> bool:
    """`faceitem { hole; }` (the hole from the object's box) must reach the expansion, where it
    switches the item's wall on and so cuts a hole into its front; the keyword table used to
    require at least one point and dropped the attribute."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hole.bsdl3"
        path.write_text("using 3D;\nbuilding (1, [0,0,0],[1,0,0],[1,1,0]) { frontrect (0) {"
                        " faceitem ([0,0],[1,1],1,1) { box([0,0,0],[0.1,0.1,0.1]); hole; }; }; };\n")
        scene = expand_buildings(bsdl.parse(path))
    (wall,) = [s for s in pose(scene, 0.0).shapes if s.path == "building/frontrect#1/polygon"]
    return bool(wall.node.holes)


needs_bare_hole = pytest.mark.xfail(
    not _parser_keeps_bare_hole(), strict=True,
    reason="the parser drops `hole;` in faceitem: bsdl/keywords.py needs _attr(\"hole\", \"2:vertex*\") there")


def oracle_prims(name: str, frame: float = 0.0) -> list[dict]:
    """The dump's primitive records at `frame`, without the spheres the original adds to lights."""
    out = []
    with open(ORACLE / f"city_{name}.jsonl") as fh:
        for line in fh:
            r = json.loads(line)
            if r["kind"] != "prim" or r["frame"] != frame:
                continue
            if "/PointLight#" in r["path"] and r["type"] == "Sphere3D":
                continue
            out.append(r)
    return out


def _extrude_box(node: bsdl.nodes.PolyExtrude) -> tuple[list[float], list[float]]:
    """The oracle's local_bbox of a PolygonExtrude: vertices and holes, also shifted by the height,
    zero extents widened by ±EPS."""
    pts = list(node.vertices) + [q for h in node.holes for q in h]
    pts += [(q[0], q[1], q[2] + node.height) for q in pts]
    lo = [min(q[a] for q in pts) for a in range(3)]
    hi = [max(q[a] for q in pts) for a in range(3)]
    for a in range(3):
        if abs(lo[a] - hi[a]) < EPS:
            lo[a] -= EPS
            hi[a] += EPS
    return lo, hi


def differences(shape: PosedShape, record: dict) -> list[str]:
    """What differs between one of our posed shapes and the oracle's record (empty: identical)."""
    problems = []
    if TYPES.get(record["type"]) != shape.type:
        return [f"type {shape.type} vs {record['type']}"]
    world = shape.to_world.T  # ours: column vectors; the dump: row vectors
    if not np.array_equal(world, np.array(record["world"])):
        problems.append(f"world {world.tolist()} vs {record['world']}")
    params = record["params"]
    if record["type"] in ("Polygon3D", "Triangle3D"):
        vertices = [list(v) for v in shape.node.vertices]
        if vertices != params["vertices"]:
            problems.append(f"vertices {vertices} vs {params['vertices']}")
        if record["type"] == "Polygon3D" and len(shape.node.holes) != params["holes"]:
            problems.append(f"holes {len(shape.node.holes)} vs {params['holes']}")
    if record["type"] == "PolygonExtrude":
        lo, hi = _extrude_box(shape.node)
        if [lo, hi] != [record["local_bbox"]["min"], record["local_bbox"]["max"]]:
            problems.append(f"local box {lo, hi} vs {record['local_bbox']}")
    texture = record.get("texture")
    if texture is not None and shape.type != "nullobject":
        mats = shape.material.materials if shape.material is not None else ()
        ours = type(mats[-1]).__name__ if mats else "none"
        if ours.lower() != texture["type"].lower():
            problems.append(f"texture {ours} vs {texture['type']}")
        elif "diffuse" in texture and [np.float32(x) for x in mats[-1].diffuse] != \
                [np.float32(x) for x in texture["diffuse"]]:
            problems.append(f"diffuse {mats[-1].diffuse} vs {texture['diffuse']}")
    return problems


@dataclass
class Comparison:
    total: int
    matched: int
    report: list[str]


def compare(name: str, frame: float = 0.0, scene: bsdl.Scene | None = None) -> Comparison:
    """Expand and pose a corpus city scene and compare it with its dump, record by record."""
    if scene is None:
        scene = expand_buildings(bsdl.parse(CITY / f"{name}.bsdl3"))
    shapes = pose(scene, frame, compat="booga").shapes
    records = oracle_prims(name, frame)
    report = []
    if len(shapes) != len(records):
        report.append(f"{len(shapes)} shapes, the oracle has {len(records)}")
    matched = 0
    for k, (shape, record) in enumerate(zip(shapes, records, strict=False)):
        problems = differences(shape, record)
        if problems:
            if len(report) < 5:
                report.append(f"#{k} {shape.path} | {record['path']}: " + "; ".join(p[:300] for p in problems))
        else:
            matched += 1
    return Comparison(len(records), matched, report)


def _frames(name: str) -> list[float]:
    frames = set()
    with open(ORACLE / f"city_{name}.jsonl") as fh:
        for line in fh:
            frames.add(json.loads(line)["frame"])
    return sorted(frames)


@pytest.fixture(scope="module")
def simple_scene() -> bsdl.Scene:
    return expand_buildings(bsdl.parse(CITY / "building_simple.bsdl3"))


@pytest.mark.parametrize("frame", _frames("building_simple"))
def test_building_simple_matches_the_oracle_at_every_dumped_frame(simple_scene: bsdl.Scene, frame: float) -> None:
    result = compare("building_simple", frame, simple_scene)
    assert result.matched == result.total == 64, result.report


@pytest.mark.parametrize(("name", "count"), [
    pytest.param("building_roof", 175, marks=needs_bare_hole),
    pytest.param("building_example", 1292, marks=needs_bare_hole),
    ("bla", 86),
])
def test_city_scene_matches_the_oracle_bit_for_bit(name: str, count: int) -> None:
    result = compare(name)
    assert result.matched == result.total == count, result.report


@pytest.mark.integration
def test_bern_652_buildings_match_the_oracle_bit_for_bit() -> None:
    result = compare("bern")
    assert result.matched == result.total == 25563, result.report


def test_textures_are_compared() -> None:
    """The texture check above is not vacuous: the dumps carry textures on building primitives."""
    records = oracle_prims("building_simple")
    assert sum(1 for r in records if r.get("texture") and "Building#" in r["path"]) >= 57
