"""renderfarm.scene.geometry: meshes of every BSDL primitive, checked geometrically.

Each primitive is checked for its analytic extent (within tessellation error), non-degenerate
faces, normals that agree with the winding, and, for closed shapes, a closed consistently
oriented manifold with positive (outward) volume. merge() is checked against a plain loop.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bsdl import nodes as n
from bsdl.errors import NOWHERE, Loc
from bsdl.nurbs import InterpolationCurve
from bsdl.parser import parse
from bsdl.pose import pose
from renderfarm.scene.geometry import MeshData, merge, tessellate, text_layout

L = NOWHERE
RNG_SEED = 20240611


# ------------------------------------------------------------------------------------ helpers


def weld(mesh: MeshData) -> np.ndarray:
    """Faces re-indexed so vertices at the same position share one index (creases duplicate)."""
    scale = max(float(np.ptp(mesh.positions, axis=0).max()), 1e-12)
    keys = np.round(mesh.positions / (scale * 1e-7)).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    return inverse.reshape(-1)[mesh.faces.astype(np.int64)]


def assert_closed_manifold(mesh: MeshData) -> None:
    """Every edge in exactly two faces, traversed once in each direction (consistent winding)."""
    f = weld(mesh)
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, counts = np.unique(undirected, axis=0, return_counts=True)
    assert np.all(counts == 2), f"edges used {sorted(set(counts.tolist()))} times"
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    assert np.all(dcounts == 1), "inconsistent winding: a directed edge appears twice"


def face_normals(mesh: MeshData) -> np.ndarray:
    p, f = mesh.positions, mesh.faces.astype(np.int64)
    return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])


def area(mesh: MeshData) -> float:
    return float(np.linalg.norm(face_normals(mesh), axis=1).sum() / 2)


def signed_volume(mesh: MeshData) -> float:
    p, f = mesh.positions, mesh.faces.astype(np.int64)
    return float(np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum() / 6)


def assert_well_formed(mesh: MeshData | None) -> MeshData:
    """Types, no degenerate faces, unit normals that agree with every face's winding."""
    assert mesh is not None
    assert mesh.positions.dtype == np.float64 and mesh.positions.shape[1] == 3
    assert mesh.faces.dtype == np.uint32 and mesh.faces.shape[1] == 3
    assert mesh.normals is not None and mesh.normals.shape == mesh.positions.shape
    assert np.all(np.isfinite(mesh.positions)) and np.all(np.isfinite(mesh.normals))
    fn = face_normals(mesh)
    extent = float(np.ptp(mesh.positions, axis=0).max())
    assert np.all(np.linalg.norm(fn, axis=1) > 1e-10 * extent**2), "degenerate face"
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    mean_vertex_normal = mesh.normals[mesh.faces.astype(np.int64)].sum(axis=1)
    assert np.all(np.einsum("ij,ij->i", fn, mean_vertex_normal) > 0), "normals disagree with winding"
    return mesh


def bbox(mesh: MeshData) -> tuple[np.ndarray, np.ndarray]:
    return mesh.positions.min(axis=0), mesh.positions.max(axis=0)


def assert_bbox(mesh: MeshData, lo, hi, tol: float) -> None:  # noqa: ANN001
    got_lo, got_hi = bbox(mesh)
    assert np.allclose(got_lo, lo, atol=tol), (got_lo, lo)
    assert np.allclose(got_hi, hi, atol=tol), (got_hi, hi)


def chord_error(radius: float, segments: int) -> float:
    return radius * (1 - math.cos(math.pi / segments))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ------------------------------------------------------------------------- analytic primitives


def test_sphere_is_closed_outward_and_fits_its_box() -> None:
    mesh = assert_well_formed(tessellate(n.Sphere("sphere", L, radius=2.0, center=(1.0, -1.0, 3.0))))
    assert_bbox(mesh, (-1, -3, 1), (3, 1, 5), 1e-9)  # 48 x 24 has the equator, poles and axes
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(4 / 3 * math.pi * 8, rel=0.02)
    radial = mesh.positions - (1.0, -1.0, 3.0)
    assert np.allclose(mesh.normals, radial / 2.0)


def test_quality_scales_the_sphere() -> None:
    coarse, fine = (tessellate(n.Sphere("sphere", L), q) for q in (0.5, 2.0))
    assert coarse.face_count < tessellate(n.Sphere("sphere", L)).face_count < fine.face_count
    with pytest.raises(ValueError):
        tessellate(n.Sphere("sphere", L), 0.0)


@pytest.mark.parametrize("corners", [((0, 0, 0), (1, 2, 3)), ((1, 2, 3), (0, 0, 0)), ((1, 0, 3), (0, 2, 0))])
def test_box_any_corner_order(corners) -> None:  # noqa: ANN001
    mesh = assert_well_formed(tessellate(n.Box("box", L, corner1=corners[0], corner2=corners[1])))
    assert mesh.face_count == 12
    assert_bbox(mesh, (0, 0, 0), (1, 2, 3), 0)
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(6.0)


def test_open_cylinder_is_a_tube_along_its_axis() -> None:
    start, end = np.array([1.0, 2.0, 3.0]), np.array([2.0, -1.0, 5.0])
    mesh = assert_well_formed(tessellate(n.Cylinder("cylinder", L, radius=0.5, start=tuple(start), end=tuple(end))))
    axis = (end - start) / np.linalg.norm(end - start)
    rel = mesh.positions - start
    along = rel @ axis
    dist = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    assert np.allclose(dist, 0.5) and along.min() == pytest.approx(0) and along.max() == pytest.approx(np.linalg.norm(end - start))
    # open: the two rims are the only boundary edges
    f = weld(mesh)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.count_nonzero(counts == 1) == 2 * 48
    # outward: normals point away from the axis
    radial = rel - np.outer(along, axis)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, radial) > 0)


def test_closed_cylinder_is_a_closed_solid() -> None:
    mesh = assert_well_formed(tessellate(n.Cylinder("cylinder", L, radius=1.0, end=(0.0, 0.0, 2.0), closed=True)))
    assert_bbox(mesh, (-1, -1, 0), (1, 1, 2), 1e-9)
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(2 * math.pi, rel=0.01)


@pytest.mark.parametrize(("r0", "r1"), [(1.0, 0.0), (0.0, 1.0), (1.0, 0.5), (0.25, 2.0)])
def test_closed_cone_frustum_and_apex(r0: float, r1: float) -> None:
    mesh = assert_well_formed(tessellate(n.Cone("cone", L, start_radius=r0, end_radius=r1,
                                               start=(0.0, 0.0, 1.0), end=(0.0, 0.0, 4.0), closed=True)))
    r = max(r0, r1)
    assert_bbox(mesh, (-r, -r, 1), (r, r, 4), 1e-9)
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(math.pi * 3 * (r0 * r0 + r0 * r1 + r1 * r1) / 3, rel=0.01)


def test_open_cone_has_no_caps() -> None:
    closed = tessellate(n.Cone("cone", L, closed=True))
    opened = assert_well_formed(tessellate(n.Cone("cone", L)))
    assert opened.face_count == closed.face_count - 48
    assert area(opened) == pytest.approx(math.pi * math.sqrt(2), rel=0.01)  # lateral pi r l


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 2.0, -0.5)])
def test_disc_faces_its_normal(normal) -> None:  # noqa: ANN001
    mesh = assert_well_formed(tessellate(n.Disc("disc", L, radius=2.0, center=(1.0, 1.0, 1.0), normal=normal)))
    unit = np.asarray(normal) / np.linalg.norm(normal)
    fn = face_normals(mesh)
    assert np.allclose(fn / np.linalg.norm(fn, axis=1, keepdims=True), unit)
    assert np.allclose(mesh.normals, unit)
    assert area(mesh) == pytest.approx(4 * math.pi, rel=0.01)
    assert np.allclose(np.linalg.norm(mesh.positions - 1.0, axis=1).max(), 2.0)


def test_torus_closed_outward_with_tilted_axis() -> None:
    axis = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    mesh = assert_well_formed(tessellate(n.Torus("torus", L, swept_radius=2.0, tube_radius=0.5,
                                                center=(1.0, 0.0, 0.0), normal=tuple(axis))))
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(2 * math.pi**2 * 2 * 0.25, rel=0.02)
    rel = mesh.positions - (1.0, 0.0, 0.0)
    height = rel @ axis
    planar = np.linalg.norm(rel - np.outer(height, axis), axis=1)
    assert np.abs(height).max() == pytest.approx(0.5, abs=chord_error(0.5, 24))
    assert planar.max() == pytest.approx(2.5, abs=chord_error(2.5, 48))
    assert planar.min() == pytest.approx(1.5, abs=chord_error(2.5, 48))


def test_z_up_torus_box() -> None:
    mesh = tessellate(n.Torus("torus", L, swept_radius=1.0, tube_radius=0.25))
    assert_bbox(mesh, (-1.25, -1.25, -0.25), (1.25, 1.25, 0.25), 1e-9)


# ------------------------------------------------------------------------ flat primitives


def test_triangle_winding_and_given_normals() -> None:
    verts = ((0.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 3.0))
    mesh = assert_well_formed(tessellate(n.Triangle("triangle", L, vertices=verts)))
    expected = np.cross(np.subtract(verts[1], verts[0]), np.subtract(verts[2], verts[0]))
    assert np.allclose(face_normals(mesh)[0], expected)
    assert np.allclose(mesh.normals, [1.0, 0.0, 0.0])
    given = ((2.0, 0.0, 0.0), (1.0, 1.0, 0.0), (1.0, 0.0, 1.0))
    smooth = assert_well_formed(tessellate(n.Triangle("triangle", L, vertices=verts, normals=given)))
    assert np.allclose(smooth.normals, np.asarray(given) / np.linalg.norm(given, axis=1, keepdims=True))


def _shoelace(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


L_SHAPE = np.array([(0, 0), (4, 0), (4, 1), (1, 1), (1, 3), (0, 3)], dtype=float)  # concave
HOLE = np.array([(0.25, 0.25), (0.75, 0.25), (0.75, 2.5), (0.25, 2.5)])


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("tilted", [False, True])
def test_polygon_with_hole_area_and_winding(reverse: bool, tilted: bool) -> None:
    rot = random_rotation(np.random.default_rng(3)) if tilted else np.eye(3)
    outer2 = L_SHAPE[::-1] if reverse else L_SHAPE
    outer = np.column_stack([outer2, np.zeros(len(outer2))]) @ rot.T + (5.0, -2.0, 1.0)
    hole = np.column_stack([HOLE, np.zeros(len(HOLE))]) @ rot.T + (5.0, -2.0, 1.0)
    node = n.Polygon("polygon", L, vertices=tuple(map(tuple, outer)), holes=(tuple(map(tuple, hole)),))
    mesh = assert_well_formed(tessellate(node))
    assert area(mesh) == pytest.approx(_shoelace(L_SHAPE) - _shoelace(HOLE))
    # BOOGA's normal: right-hand rule of the vertex order.
    booga = rot @ np.array([0.0, 0.0, -1.0 if reverse else 1.0])
    fn = face_normals(mesh)
    assert np.allclose(fn / np.linalg.norm(fn, axis=1, keepdims=True), booga)
    assert np.allclose(mesh.normals, booga)


def test_polygon_concave_without_hole() -> None:
    pts = tuple((float(x), float(y), 0.0) for x, y in L_SHAPE)
    mesh = assert_well_formed(tessellate(n.Polygon("polygon", L, vertices=pts)))
    assert area(mesh) == pytest.approx(_shoelace(L_SHAPE))
    assert mesh.face_count == len(L_SHAPE) - 2


@pytest.mark.parametrize("reverse", [False, True])
def test_polyextrude_with_hole_is_a_closed_prism(reverse: bool) -> None:
    outer2 = L_SHAPE[::-1] if reverse else L_SHAPE
    outer = tuple((x, y, 1.0) for x, y in outer2)
    hole = tuple((x, y, 1.0) for x, y in (HOLE if reverse else HOLE[::-1]))
    node = n.PolyExtrude("polyextrude", L, height=2.0, vertices=outer, holes=(hole,))
    mesh = assert_well_formed(tessellate(node))
    assert_bbox(mesh, (0, 0, 1), (4, 3, 3), 0)
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx((_shoelace(L_SHAPE) - _shoelace(HOLE)) * 2.0)


def test_polyextrude_without_height_is_its_base() -> None:
    square = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0))
    mesh = assert_well_formed(tessellate(n.PolyExtrude("polyextrude", L, height=0.0, vertices=square)))
    assert np.allclose(mesh.normals, [0, 0, -1]) and area(mesh) == pytest.approx(1.0)


# ------------------------------------------------------------------------------------- text


def test_text_box_width_and_height() -> None:
    height, radius = 10.0, 0.5
    node = n.Text("text", L, height=height, radius=radius, text="box")
    mesh = assert_well_formed(tessellate(node))
    *_, advance = text_layout(node)
    lo, hi = bbox(mesh)
    scale = height / 119.048
    # x: the strokes lie in the plane x = 0, one radius thick
    assert lo[0] == pytest.approx(-radius, abs=1e-9) and hi[0] == pytest.approx(radius, abs=1e-9)
    # z: baseline at 0 ("box" has no descenders); b's ascender is the cap line, 100 of 119.048
    assert lo[2] == pytest.approx(-radius, abs=1e-6)
    assert hi[2] == pytest.approx(100 * scale + radius, abs=1e-6)
    assert hi[2] <= height + radius
    # y: the ink spans the sum of advances less the outer side bearings (a few Hershey units)
    bearing = 5 * 100 / 21 * scale
    assert advance - 2 * bearing - 2 * radius <= hi[1] - lo[1] <= advance
    assert lo[1] > -radius


def test_text_advances_and_skipped_characters() -> None:
    def advance(text: str, font: str = "ROMAN") -> float:
        return text_layout(n.Text("text", L, height=10.0, radius=1.0, text=text, font=font))[-1]

    scale = 10.0 / 119.048
    assert advance("mono", "MONO_ROMAN") == pytest.approx(4 * (104.762 * scale + 2.0), rel=1e-4)
    assert advance("b\u00e9x") == pytest.approx(advance("bx"))  # outside ASCII 0-127: skipped
    assert advance("\t") == pytest.approx(2.0)  # a control character: no glyph, only 2 * radius
    assert advance(" ") == pytest.approx(104.762 * scale + 2.0, rel=1e-4)  # BOOGA's space
    assert tessellate(n.Text("text", L, text="")) is None
    assert tessellate(n.Text("text", L, text="   ")) is None


def test_text_layout_numbers_are_booga_text3d() -> None:
    """"Te" at height 5, radius 0.4, as BOOGA lays it out (primitives3D/text.bsdl3 matches the
    original's picture pixel for pixel with these): scale = height / 119.048 (the font's top),
    the radius is the stroke radius, advance = the PEX glyph width * scale + 2 * radius, and the
    glyphs keep the font's own left bearings (T's stem at 35.6933 font units)."""
    height, radius = 5.0, 0.4
    scale = height / 119.048
    starts, ends, joints, r, advance = text_layout(n.Text("text", L, height=height, radius=radius, text="Te"))
    assert r == radius
    t_advance = 71.9467 * scale + 2 * radius
    assert advance == pytest.approx(t_advance + 68.5229 * scale + 2 * radius, abs=1e-9)
    assert np.all(joints[:, 0] == 0.0)  # the YZ plane
    # T: the stem from the cap line (100 font units) to the baseline, the bar from 2.36 to 69.0267.
    stem = [35.6933 * scale, 35.6933 * scale]
    assert [starts[0, 1], ends[0, 1]] == pytest.approx(stem) and [starts[0, 2], ends[0, 2]] == pytest.approx([100 * scale, 0])
    assert [starts[1, 1], ends[1, 1]] == pytest.approx([2.36 * scale, 69.0267 * scale])
    # e starts after T's advance, at its own bearing (5.72 font units), half-way up the x-height.
    assert starts[2, 1:] == pytest.approx([t_advance + 5.72 * scale, 38.0952 * scale])
    assert joints[:, 2].max() == pytest.approx(100 * scale)  # no accent: the top stays free
    mono = text_layout(n.Text("text", L, height=height, radius=radius, text="Te", font="MONO_ROMAN"))
    assert mono[0][0, 1] == pytest.approx(52.381 * scale, abs=1e-5)  # T's stem mid-cell
    assert mono[-1] == pytest.approx(2 * (104.762 * scale + 2 * radius))


def test_text_mono_roman_renders() -> None:
    mesh = assert_well_formed(tessellate(n.Text("text", L, height=5.0, radius=0.2, text="Hi!", font="MONO_ROMAN")))
    assert bbox(mesh)[1][1] <= 3 * (104.762 * 5 / 119.048 + 0.4)


# --------------------------------------------------------------------------- curves, patches


def _near_curve(mesh: MeshData, curve: np.ndarray, radius: float, tol: float) -> None:
    """Every vertex lies within radius (+ chord error) of the densely sampled curve, and the box
    lies between the curve's box and that box grown by the radius (BOOGA's Bezier tubes have no
    sphere at the first point, so the open start does not reach a full radius beyond it)."""
    d = np.linalg.norm(mesh.positions[:, None, :] - curve[None, :, :], axis=2).min(axis=1)
    assert d.max() <= radius + tol
    lo, hi = bbox(mesh)
    assert np.all(lo >= curve.min(axis=0) - radius - tol) and np.all(hi <= curve.max(axis=0) + radius + tol)
    assert np.all(lo <= curve.min(axis=0)) and np.all(hi >= curve.max(axis=0))
    # the last point has its sphere: the box reaches a full radius beyond it
    assert np.linalg.norm(mesh.positions - curve[-1], axis=1).max() >= radius - tol


def test_beziercurve_tube() -> None:
    pts = np.array([(0, 0, 0), (1, 2, 0), (3, 2, 1), (4, 0, 0)], dtype=float)
    node = n.BezierCurve("beziercurve", L, radius=0.2, points=tuple(map(tuple, pts)))
    mesh = assert_well_formed(tessellate(node))
    t = np.linspace(0, 1, 2001)[:, None]
    dense = (1 - t) ** 3 * pts[0] + 3 * t * (1 - t) ** 2 * pts[1] + 3 * t * t * (1 - t) * pts[2] + t**3 * pts[3]
    _near_curve(mesh, dense, 0.2, 0.02)
    finer = tessellate(n.BezierCurve("beziercurve", L, radius=0.2, points=node.points, precision=0.9))
    assert finer.face_count > mesh.face_count


def test_interpolationcurve_through_its_points() -> None:
    pts = ((0.0, 0.0, 0.0), (1.0, 1.0, 0.0), (2.0, 0.0, 1.0), (3.0, 1.0, 1.0))
    mesh = assert_well_formed(tessellate(n.InterpolationCurve("interpolationcurve", L, radius=0.1, points=pts)))
    curve = InterpolationCurve.create(0.1, pts)[0]
    dense = np.array([curve.point(u)[0] for u in np.linspace(0, 1, 1501)])
    _near_curve(mesh, dense, 0.1, 0.01)


def test_bezierpatch_flat_grid_faces_up() -> None:
    pts = tuple((float(j), float(i), 0.0) for i in range(4) for j in range(4))
    mesh = assert_well_formed(tessellate(n.BezierPatch("bezierpatch", L, points=pts)))
    assert_bbox(mesh, (0, 0, 0), (3, 3, 0), 1e-12)
    assert np.allclose(mesh.normals, [0, 0, 1]) and area(mesh) == pytest.approx(9.0)


def test_bezierpatch_curved_interpolates_corners_and_few_points() -> None:
    rng = np.random.default_rng(7)
    pts = np.array([(j, i, 0.0) for i in range(4) for j in range(4)]) + rng.normal(0, 0.3, (16, 3))
    mesh = assert_well_formed(tessellate(n.BezierPatch("bezierpatch", L, points=tuple(map(tuple, pts)))))
    for corner in pts[[0, 3, 12, 15]]:
        assert np.linalg.norm(mesh.positions - corner, axis=1).min() < 1e-12
    lo, hi = bbox(mesh)
    assert np.all(lo >= pts.min(axis=0) - 1e-12) and np.all(hi <= pts.max(axis=0) + 1e-12)
    # Fewer than 16 points: the rest stay at the origin, as BOOGA's prototype vertices.
    few = tessellate(n.BezierPatch("bezierpatch", L, points=((1.0, 1.0, 1.0), (2.0, 1.0, 1.0), (3.0, 1.0, 1.0))))
    assert few is not None and np.linalg.norm(few.positions, axis=1).min() < 1e-12


# ------------------------------------------------------------------------------------- NURBS


def test_nurbs_curve_chain_of_cylinders() -> None:
    # A quarter circle (degree 2, rational) of radius 2 in the XY plane.
    w = math.sqrt(0.5)
    node = n.Nurbs("nurbs", L, kind="curve", uknots=(2.0, 0.0, 0.0, 1.0, 1.0),
                   vectors=(3.0, (2.0, 0.0, 0.0), (2.0, 2.0, 0.0), (0.0, 2.0, 0.0)), weights=(3.0, 1.0, w, 1.0),
                   diameter=0.1)
    mesh = assert_well_formed(tessellate(node))
    # open ends (no joint spheres in BOOGA's chain): the end discs lie in the planes y=0 and x=0
    assert_bbox(mesh, (0.0, 0.0, -0.1), (2.1, 2.1, 0.1), 2e-3)
    centreline = np.linalg.norm(mesh.positions[:, :2], axis=1)
    assert centreline.min() == pytest.approx(1.9, abs=2e-3) and centreline.max() == pytest.approx(2.1, abs=2e-3)
    # 100 * precision + 1 samples -> 50 cylinders of 16 segments, no joint spheres
    assert mesh.face_count == 50 * 32


def test_nurbs_surface_bilinear_patch() -> None:
    node = n.Nurbs("nurbs", L, kind="surface", uknots=(1.0, 0.0, 1.0), vknots=(1.0, 0.0, 1.0),
                   vectors=(2.0, 2.0, (0.0, 0.0, 0.0), (0.0, 3.0, 0.0), (2.0, 0.0, 0.0), (2.0, 3.0, 0.0)),
                   weights=(2.0, 2.0, 1.0, 1.0, 1.0, 1.0))
    mesh = assert_well_formed(tessellate(node))
    assert_bbox(mesh, (0, 0, 0), (2, 3, 0), 1e-12)
    assert area(mesh) == pytest.approx(6.0)
    assert np.allclose(mesh.normals, [0, 0, 1])  # dS/du (x) cross dS/dv (y)


def test_nurbs_invalid_is_none() -> None:
    bad = n.Nurbs("nurbs", L, kind="curve", uknots=(3.0, 0.0, 1.0), vectors=(2.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
                  weights=(2.0, 1.0, 1.0))
    assert tessellate(bad) is None
    assert tessellate(n.Nurbs("nurbs", L, kind="surface")) is None
    assert tessellate(n.NullObject("nullobject", L)) is None


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (1.0, 1.0, 0.0)])
def test_nurbscircle_tube(normal) -> None:  # noqa: ANN001
    node = n.NurbsShape("nurbscircle", L, params=(2.0, (1.0, 1.0, 1.0), normal), diameter=0.1)
    mesh = assert_well_formed(tessellate(node))
    unit = np.asarray(normal) / np.linalg.norm(normal)
    rel = mesh.positions - 1.0
    height = rel @ unit
    planar = np.linalg.norm(rel - np.outer(height, unit), axis=1)
    assert np.abs(height).max() == pytest.approx(0.1, abs=1e-6)
    assert planar.max() == pytest.approx(2.1, abs=5e-3) and planar.min() == pytest.approx(1.9, abs=5e-3)


def test_nurbs_line_polyline_square() -> None:
    line = assert_well_formed(tessellate(n.NurbsShape("nurbsline", L, params=((0.0, 0.0, 0.0), (0.0, 0.0, 3.0)), diameter=0.5)))
    assert_bbox(line, (-0.5, -0.5, 0), (0.5, 0.5, 3), 1e-9)
    poly = assert_well_formed(tessellate(n.NurbsShape("nurbspolyline", L, diameter=0.1,
                                                     params=((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (2.0, 2.0, 0.0)))))
    assert_bbox(poly, (0.0, -0.1, -0.1), (2.1, 2.0, 0.1), 1e-9)  # open ends, as BOOGA's cylinders
    square = assert_well_formed(tessellate(n.NurbsShape("nurbssquare", L, params=(2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                                                       diameter=0.1)))
    assert_bbox(square, (-1.1, -1.1, -0.1), (1.1, 1.1, 0.1), 1e-9)


def test_nurbssphere_closed_outward() -> None:
    mesh = assert_well_formed(tessellate(n.NurbsShape("nurbssphere", L, params=(2.0, (1.0, 0.0, 0.0)))))
    assert_closed_manifold(mesh)
    assert np.allclose(np.linalg.norm(mesh.positions - (1, 0, 0), axis=1), 2.0)  # rational: exact circle
    assert signed_volume(mesh) == pytest.approx(4 / 3 * math.pi * 8, rel=0.02)
    assert_bbox(mesh, (-1, -2, -2), (3, 2, 2), 0.01)


def test_nurbstorus_closed_outward_on_its_axis() -> None:
    mesh = assert_well_formed(tessellate(n.NurbsShape("nurbstorus", L, params=(2.0, 0.5, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)))))
    assert_closed_manifold(mesh)
    assert signed_volume(mesh) == pytest.approx(2 * math.pi**2 * 2 * 0.25, rel=0.02)
    assert_bbox(mesh, (-0.5, -2.5, -1.5), (0.5, 2.5, 3.5), 0.02)


def _curve(points, degree: int = 1) -> n.Nurbs:  # noqa: ANN001
    count = len(points)
    inner = [i / (count - degree) for i in range(1, count - degree)]
    knots = (float(degree), *([0.0] * degree), *inner, *([1.0] * degree))
    return n.Nurbs("nurbs", L, kind="curve", uknots=knots, vectors=(float(count), *points),
                   weights=(float(count), *([1.0] * count)))


def test_nurbsrevolution_of_a_line_is_a_cylinder() -> None:
    node = n.NurbsShape("nurbsrevolution", L, section=_curve(((1.0, 0.0, 0.0), (1.0, 0.0, 2.0))))
    mesh = assert_well_formed(tessellate(node))
    assert np.allclose(np.linalg.norm(mesh.positions[:, :2], axis=1), 1.0)
    assert_bbox(mesh, (-1, -1, 0), (1, 1, 2), 1e-3)
    assert area(mesh) == pytest.approx(4 * math.pi, rel=0.01)


def test_nurbssweeping_and_swinging() -> None:
    section = _curve(((0.0, 0.0, 0.0), (2.0, 0.0, 0.0)))
    path = _curve(((0.0, 0.0, 0.0), (0.0, 3.0, 0.0)))
    swept = assert_well_formed(tessellate(n.NurbsShape("nurbssweeping", L, section=section, path=path)))
    assert_bbox(swept, (0, 0, 0), (2, 3, 0), 1e-12)
    assert area(swept) == pytest.approx(6.0)
    # swinging: a section from x=1 to x=2 at heights 0..1, path the unit quarter square x->y
    section = _curve(((1.0, 0.0, 0.0), (2.0, 0.0, 1.0)))
    path = _curve(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    swung = assert_well_formed(tessellate(n.NurbsShape("nurbsswinging", L, section=section, path=path)))
    assert_bbox(swung, (0, 0, 0), (2, 2, 1), 1e-9)
    assert tessellate(n.NurbsShape("nurbssweeping", L, section=section)) is None


def test_nurbsinterpolation_passes_through_data() -> None:
    data = ((0.0, 0.0, 0.0), (1.0, 2.0, 0.0), (3.0, 1.0, 0.0), (4.0, 3.0, 1.0))
    node = n.NurbsShape("nurbsinterpolation", L, datapoints=(4.0, *data), diameter=0.05)
    mesh = assert_well_formed(tessellate(node))
    # spheres of 3 * diameter sit on the data points, and the tube passes through them
    for p in data:
        d = np.linalg.norm(mesh.positions - p, axis=1)
        assert np.any(np.abs(d - 0.15) < 1e-9)
        assert d.min() <= 0.05 + 0.02  # within the tube, up to the chords of 51 samples


# -------------------------------------------------------------------------------------- cache


def test_cache_shares_equal_geometry() -> None:
    a = n.Sphere("sphere", L, radius=1.5, transform=tuple(np.eye(4).ravel() * 2))
    b = n.Sphere("sphere", Loc("x.bsdl3", 7), radius=1.5)
    assert tessellate(a) is tessellate(b)
    assert tessellate(a) is not tessellate(a, 2.0)
    assert tessellate(a) is not tessellate(n.Sphere("sphere", L, radius=1.0))
    with pytest.raises(ValueError):
        tessellate(a).positions[0, 0] = 1.0  # read-only: cached meshes are shared


# -------------------------------------------------------------------------------------- merge


def _reference_merge(items: list[tuple[MeshData, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pos, nrm, faces, offset = [], [], [], 0
    for mesh, m in items:
        a, t = m[:3, :3], m[:3, 3]
        pos.append(mesh.positions @ a.T + t)
        nn = mesh.normals @ np.linalg.inv(a)  # (A^-T n)^T = n^T A^-1
        nrm.append(nn / np.linalg.norm(nn, axis=1, keepdims=True))
        f = mesh.faces.astype(np.int64) + offset
        faces.append(f[:, [0, 2, 1]] if np.linalg.det(a) < 0 else f)
        offset += mesh.vertex_count
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(faces)


def _random_matrices(count: int, rng: np.random.Generator) -> list[np.ndarray]:
    mats = []
    for i in range(count):
        m = np.eye(4)
        scale = rng.uniform(0.2, 3.0, 3) * (-1 if i % 7 == 3 else 1)  # some mirrored
        shear = np.eye(3)
        shear[0, 1] = rng.uniform(-1, 1) if i % 3 == 0 else 0.0
        m[:3, :3] = random_rotation(rng) @ shear @ np.diag(scale)
        m[:3, 3] = rng.uniform(-10, 10, 3)
        mats.append(m)
    return mats


def test_merge_matches_a_loop_with_non_uniform_scale() -> None:
    rng = np.random.default_rng(RNG_SEED)
    sphere = tessellate(n.Sphere("sphere", L, radius=1.0), 0.25)
    box = tessellate(n.Box("box", L, corner1=(-1.0, 0.0, 0.0), corner2=(1.0, 2.0, 0.5)))
    mats = _random_matrices(50, rng)
    items = [(sphere if i % 2 else box, m) for i, m in enumerate(mats)]
    merged = merge(items)
    # merge groups copies of one mesh (first-appearance order), so compare in that order
    ordered = [it for it in items if it[0] is box] + [it for it in items if it[0] is sphere]
    pos, nrm, faces = _reference_merge(ordered)
    assert np.allclose(merged.positions, pos)
    assert np.allclose(merged.normals, nrm)
    assert np.array_equal(merged.faces.astype(np.int64), faces)
    # outward stays outward, even for mirrored copies: every copy of the closed box keeps +volume
    for mesh, m in items[:10]:
        single = merge([(mesh, m)])
        assert signed_volume(single) > 0
        assert_well_formed(single)


def test_merge_many_copies_and_edge_cases() -> None:
    mesh = tessellate(n.Box("box", L))
    shifts = np.tile(np.eye(4), (10_000, 1, 1))
    shifts[:, 0, 3] = np.arange(10_000)
    merged = merge([(mesh, m) for m in shifts])
    assert merged.vertex_count == 24 * 10_000 and merged.face_count == 12 * 10_000
    assert merged.positions[:, 0].max() == pytest.approx(10_000)
    assert merge([]).vertex_count == 0
    assert merge([(None, np.eye(4))]).face_count == 0
    no_normals = MeshData(mesh.positions, mesh.faces)
    assert_well_formed(merge([(no_normals, np.eye(4))]))


# -------------------------------------------------------------------------- through real BSDL


SCENE = """using 3D;
camera { perspective { eye [0,-20,5]; lookat [0,0,0]; } }
pointLight (1, [1,1,1]) { position [0,0,10]; }
sphere (1, [0,0,0]);
box ([0,0,0], [1,2,3]) { scale [2, 1, 1]; }
cylinder (0.5, [0,0,0], [0,0,2]) { close; }
cone (1, [0,0,0], 0, [0,0,2]);
disc (1, [0,0,0], [0,0,1]);
torus (2, 0.5, [0,0,0], [0,1,0]);
triangle ([0,0,0], [1,0,0], [0,1,0]);
polygon ([0,0,0], [4,0,0], [4,4,0], [0,4,0]) { hole ([1,1,0], [2,1,0], [2,2,0]); }
polyextrude (2, [0,0,0], [4,0,0], [4,4,0], [0,4,0]);
text (2, 0.1, "Hi") { font "MONO_ROMAN"; }
beziercurve (0.1, [0,0,0], [1,1,0], [2,1,0], [3,0,0]);
interpolationcurve (0.1, [0,0,0], [1,1,0], [2,0,0]);
bezierpatch ([0,0,0], [1,0,0], [2,0,0], [3,0,0], [0,1,0], [1,1,1], [2,1,1], [3,1,0],
             [0,2,0], [1,2,1], [2,2,1], [3,2,0], [0,3,0], [1,3,0], [2,3,0], [3,3,0]);
nurbs ("curve") { uknots (1, 0, 1); vectors (2, [0,0,0], [1,0,0]); weights (2, 1, 1); diameter 0.1; }
nurbscircle (1, [0,0,0], [0,0,1]) { diameter 0.05; }
nurbssphere (1, [0,0,0]);
nurbstorus (1, 0.25, [0,0,0], [0,0,1]);
nurbsrevolution { section { nurbs ("curve") { uknots (1, 0, 1); vectors (2, [1,0,0], [1,0,1]); weights (2, 1, 1); } } }
nullobject;
"""


def test_every_primitive_of_a_parsed_scene(tmp_path: Path) -> None:
    path = tmp_path / "all.bsdl3"
    path.write_text(SCENE)
    posed = pose(parse(path), 0)
    meshes = [(tessellate(s.node, 0.5), s.to_world) for s in posed.shapes]
    kinds = {type(s.node).__name__ for s in posed.shapes}
    assert {"Sphere", "Box", "Text", "Nurbs", "NurbsShape", "BezierPatch", "PolyExtrude"} <= kinds
    drawn = [m for m, _ in meshes if m is not None]
    assert len(drawn) == len([s for s in posed.shapes if not isinstance(s.node, n.NullObject)])
    for mesh in drawn:
        assert_well_formed(mesh)
    world = merge(meshes)
    assert world.vertex_count == sum(m.vertex_count for m in drawn)
