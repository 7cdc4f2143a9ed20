"""Triangle meshes for the BSDL primitives, in each primitive's local coordinates (pure numpy).

`tessellate(node, quality)` turns one primitive node into a `MeshData` (positions, faces, vertex
normals) or None where there is nothing to draw (nullobject, empty text, invalid NURBS, degenerate
input). `merge()` places many meshes in the world at once, batching copies of the same mesh.
(Spheres are not tessellated: translate turns them into Mitsuba `ellipsoids`, exact under any
affine map.)

Conventions (BOOGA's, from the reference and its sources):

* Winding is counter-clockwise seen from the front: the geometric normal (b - a) x (c - a) of every
  face agrees with its vertex normals. Closed shapes (box, sphere, closed cylinder/cone, torus,
  polyextrude, nurbssphere, nurbstorus) face outward.
* Fineness: analytic primitives (sphere, cylinder, cone, disc, torus) depend on `quality` only, as
  BOOGA ray traces them exactly and ignores `precision`; decomposed primitives (curves, patches,
  NURBS) use `node.precision * quality` the way BOOGA uses its precision.
* Creases get separate vertices (box faces, caps, polyextrude walls) so that per-vertex normals
  never smooth across an edge; smooth surfaces share vertices, and the analytic closed surfaces
  (sphere, torus, tube walls) have no seam. NURBS surfaces and patches are sampled grids, so they
  repeat their seam and pole vertices (welded, they are closed too where the surface is).

Caching: tessellations are memoised on the primitive's *geometry* (its type and geometric fields),
not on the whole node: nodes are frozen, hashable dataclasses, but their hash includes the source
location, transform and materials, so keying on the node would give each of 10,000 identical
`sphere (1, [0,0,0])` written in a cpp loop its own mesh. Keyed on geometry they share one
`MeshData` object, which `merge()` then transforms in one batch. Cached meshes are read-only.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields

import mapbox_earcut
import numpy as np

from bsdl import nodes as n
from bsdl.functions import EPSILON
from bsdl.nurbs import InterpolationCurve, NurbsCurve, NurbsError, normalize_knots

from . import strokefont

__all__ = ["MeshData", "merge", "tessellate", "text_layout"]

# Base resolutions at quality 1 (segments around / along).
SPHERE_SEGMENTS = 48
SPHERE_RINGS = 24
ROUND_SEGMENTS = 48  # cylinder, cone, disc, torus major circle
TORUS_TUBE_SEGMENTS = 24
TUBE_SEGMENTS = 16  # cross-section of the tubes that curves and text strokes are made of
PATCH_CELLS = 32  # bezierpatch cells per side per unit of precision (16 at the default 0.5)
SURFACE_STEPS_PER_SPAN = 6  # least NURBS surface steps per curved knot span (24 round a circle)
MAX_SURFACE_SAMPLES = 1000  # per direction: a guard against precision 50 making 25M vertices

# ----------------------------------------------------------------------------------- MeshData


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh: positions (n,3) float64, faces (m,3) uint32, optional normals (n,3).

    Identity semantics (eq=False): two meshes are "the same" only if they are the same object,
    which is what `merge()` batches on. The arrays are made read-only because meshes are cached
    and shared; copy them (np.array(...)) to modify.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None

    def __post_init__(self) -> None:
        pos = np.array(self.positions, dtype=np.float64, order="C").reshape(-1, 3)
        faces = np.array(self.faces, dtype=np.uint32, order="C").reshape(-1, 3)
        if faces.size and int(faces.max()) >= len(pos):
            raise ValueError(f"face index {int(faces.max())} out of range for {len(pos)} vertices")
        nrm = None
        if self.normals is not None:
            nrm = np.array(self.normals, dtype=np.float64, order="C").reshape(-1, 3)
            if nrm.shape != pos.shape:
                raise ValueError(f"normals shape {nrm.shape} does not match positions {pos.shape}")
            nrm.setflags(write=False)
        pos.setflags(write=False)
        faces.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "normals", nrm)

    @classmethod
    def _wrap(cls, positions: np.ndarray, faces: np.ndarray, normals: np.ndarray | None) -> MeshData:
        """Adopt arrays this module just built (right dtypes and shapes) without copying them."""
        mesh = object.__new__(cls)
        for name, value in (("positions", positions), ("faces", faces), ("normals", normals)):
            if value is not None:
                value.setflags(write=False)
            object.__setattr__(mesh, name, value)
        return mesh

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def face_count(self) -> int:
        return len(self.faces)


# ------------------------------------------------------------------------------ vector helpers


def _normalize_rows(a: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero rows stay zero (no NaNs for degenerate input)."""
    length = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, length, out=np.zeros_like(a, dtype=np.float64), where=length > 0)


def _frames(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right-handed orthonormal frames (e1, e2, e3) with e3 along each row of `axis` (k,3)."""
    e3 = _normalize_rows(np.atleast_2d(np.asarray(axis, dtype=np.float64)))
    # Cross with whichever world axis is least parallel, so the frame never degenerates.
    helper = np.where((np.abs(e3[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = _normalize_rows(np.cross(helper, e3))
    e2 = np.cross(e3, e1)
    return e1, e2, e3


def _frame(axis: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    e1, e2, e3 = _frames(np.asarray(axis, dtype=np.float64)[None])
    return e1[0], e2[0], e3[0]


def _rotation_z_to(normal: Sequence[float]) -> np.ndarray:
    """The rotation (3x3, column vectors) about z x normal taking +Z onto `normal`.

    BOOGA's NURBS circle, square and torus are built in the XY plane and rotated like this."""
    nz = np.asarray(normal, dtype=np.float64)
    nz = nz / np.linalg.norm(nz)
    c = float(nz[2])
    axis = np.cross([0.0, 0.0, 1.0], nz)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def _segments(base: float, scale: float, minimum: int) -> int:
    return max(minimum, int(round(base * scale)))


def _ring(count: int) -> tuple[np.ndarray, np.ndarray]:
    theta = 2.0 * np.pi * np.arange(count) / count
    return np.cos(theta), np.sin(theta)


def _rigid(e1: np.ndarray, e2: np.ndarray, e3: np.ndarray, origin: Sequence[float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = e1, e2, e3, origin
    return m


def _signed_area_2d(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _newell_normal(points: np.ndarray) -> np.ndarray:
    """Polygon normal by the right-hand rule of the vertex order (robust for concave outlines)."""
    p, q = points, np.roll(points, -1, axis=0)
    return np.array([
        np.sum((p[:, 1] - q[:, 1]) * (p[:, 2] + q[:, 2])),
        np.sum((p[:, 2] - q[:, 2]) * (p[:, 0] + q[:, 0])),
        np.sum((p[:, 0] - q[:, 0]) * (p[:, 1] + q[:, 1])),
    ])


def _mesh(positions: np.ndarray, faces: np.ndarray, normals: np.ndarray | None) -> MeshData | None:
    """A MeshData without zero-area faces, or None if nothing is left."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(faces):
        return None
    a, b, c = positions[faces[:, 0]], positions[faces[:, 1]], positions[faces[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    extent = float(np.ptp(positions, axis=0).max()) if len(positions) else 0.0
    keep = area2 > 1e-12 * extent * extent
    if not keep.any():
        return None
    return MeshData(positions, faces[keep], normals)


def _concat(parts: Iterable[MeshData | None]) -> MeshData | None:
    """Concatenate meshes already in the same coordinates (all must carry normals)."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    offsets = np.cumsum([0] + [p.vertex_count for p in parts[:-1]])
    return MeshData(
        np.concatenate([p.positions for p in parts]),
        np.concatenate([p.faces.astype(np.int64) + o for p, o in zip(parts, offsets, strict=True)]),
        np.concatenate([_normals_of(p) for p in parts]),
    )


def _vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, with coincident vertices welded so poles and seams get the
    normal of all faces around them rather than of the one face that happens to use that copy."""
    scale = max(float(np.ptp(positions, axis=0).max()) if len(positions) else 0.0, 1e-300)
    keys = np.round(positions / (scale * 1e-9)).astype(np.int64)
    _, weld = np.unique(keys, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    f = faces.astype(np.int64)
    fn = np.cross(positions[f[:, 1]] - positions[f[:, 0]], positions[f[:, 2]] - positions[f[:, 0]])
    acc = np.zeros((int(weld.max()) + 1 if len(weld) else 0, 3))
    for k in range(3):
        np.add.at(acc, weld[f[:, k]], fn)
    return _normalize_rows(acc[weld])


def _normals_of(mesh: MeshData) -> np.ndarray:
    return mesh.normals if mesh.normals is not None else _vertex_normals(mesh.positions, mesh.faces)


# ------------------------------------------------------------------------------ merge, transforms


def _transform_batches(batches: Sequence[tuple[MeshData, np.ndarray]]) -> MeshData | None:
    """Transform each mesh by each of its (k,4,4) matrices and concatenate, vectorised per mesh:
    one batched matmul per mesh for positions and one for normals, written straight into the
    preallocated result (10,000 copies of a 1,100-vertex sphere take well under a second)."""
    batches = [(mesh, np.asarray(mats, dtype=np.float64).reshape(-1, 4, 4)) for mesh, mats in batches]
    batches = [(mesh, mats) for mesh, mats in batches if len(mats) and mesh.vertex_count]
    if not batches:
        return None
    total_v = sum(len(mats) * mesh.vertex_count for mesh, mats in batches)
    total_f = sum(len(mats) * mesh.face_count for mesh, mats in batches)
    if total_v > np.iinfo(np.uint32).max:
        raise ValueError(f"merged mesh has {total_v} vertices, more than uint32 face indices address")
    positions = np.empty((total_v, 3))
    normals = np.empty((total_v, 3))
    faces = np.empty((total_f, 3), dtype=np.uint32)
    v0 = f0 = 0
    for mesh, mats in batches:
        k, nv, nf = len(mats), mesh.vertex_count, mesh.face_count
        pos_out = positions[v0:v0 + k * nv].reshape(k, nv, 3)
        nrm_out = normals[v0:v0 + k * nv].reshape(k, nv, 3)
        # Points times the transposed linear parts, then the translations (cheaper than building
        # homogeneous coordinates every frame).
        np.matmul(mesh.positions[None], mats[:, :3, :3].transpose(0, 2, 1), out=pos_out)
        np.add(pos_out, mats[:, None, :3, 3], out=pos_out)
        # Normals by the inverse transpose, computed as the cofactor matrix (= det * A^-T) so a
        # singular matrix gives no error; the sign of det restores A^-T's direction.
        lin = mats[:, :3, :3]
        cof = _cofactors(lin)
        det = np.einsum("ki,ki->k", lin[:, :, 0], cof[:, :, 0])
        cof *= np.where(det < 0, -1.0, 1.0)[:, None, None]
        np.matmul(_normals_of(mesh)[None], cof.transpose(0, 2, 1), out=nrm_out)
        face_out = faces[f0:f0 + k * nf].reshape(k, nf, 3)
        np.add(mesh.faces[None], (v0 + nv * np.arange(k, dtype=np.uint64)).astype(np.uint32)[:, None, None],
               out=face_out)
        # A mirroring matrix turns counter-clockwise faces clockwise: swap two corners so the
        # geometric normal keeps agreeing with the (inverse-transposed) vertex normals.
        mirrored = det < 0
        if mirrored.any():
            face_out[mirrored] = face_out[mirrored][:, :, [0, 2, 1]]
        v0 += k * nv
        f0 += k * nf
    length = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    length[length == 0] = 1.0  # a degenerate normal stays zero
    normals /= length[:, None]
    return MeshData._wrap(positions, faces, normals)


def _cofactors(lin: np.ndarray) -> np.ndarray:
    """The cofactor matrices (det * A^-T) of a stack of 3x3 matrices, written out element by
    element: np.cross on (k, 3) columns costs several times more for the few copies a mesh has."""
    a = [[lin[:, r, c] for c in range(3)] for r in range(3)]
    cof = np.empty_like(lin)
    for r in range(3):
        r1, r2 = (r + 1) % 3, (r + 2) % 3
        for c in range(3):
            c1, c2 = (c + 1) % 3, (c + 2) % 3
            cof[:, r, c] = a[r1][c1] * a[r2][c2] - a[r1][c2] * a[r2][c1]
    return cof


def merge(meshes: Sequence[tuple[MeshData | None, np.ndarray]]) -> MeshData:
    """Place meshes in the world and concatenate them into one mesh.

    Each entry is (mesh, to_world): positions are transformed as points, normals by the inverse
    transpose and renormalised (meshes without normals get area-weighted ones first), faces are
    offset, and a mirroring matrix (det < 0) reverses its copies' winding so faces stay outward.
    Entries whose mesh is None are skipped. Copies of the same MeshData object are grouped and
    transformed in one batched product, so 10,000 instances of one sphere cost one numpy call;
    the output lists the groups in order of first appearance, each group's copies in input order.
    An empty result has zero vertices and faces.
    """
    groups: dict[int, tuple[MeshData, list[np.ndarray]]] = {}
    for mesh, matrix in meshes:
        if mesh is not None:
            groups.setdefault(id(mesh), (mesh, []))[1].append(np.asarray(matrix, dtype=np.float64))
    batches = [(mesh, np.stack(mats)) for mesh, mats in groups.values()]
    merged = _transform_batches(batches)
    if merged is None:
        return MeshData(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint32), np.zeros((0, 3)))
    return merged


# ---------------------------------------------------------------------------- unit templates


@functools.lru_cache(maxsize=64)
def _unit_sphere(segments: int, rings: int) -> MeshData:
    """UV sphere of radius 1 at the origin: one vertex per pole, no seam (closed manifold)."""
    cos_t, sin_t = _ring(segments)
    phi = np.pi * np.arange(1, rings) / rings
    ring = np.stack([np.sin(phi)[:, None] * cos_t, np.sin(phi)[:, None] * sin_t,
                     np.repeat(np.cos(phi)[:, None], segments, axis=1)], axis=-1).reshape(-1, 3)
    pos = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    south = len(pos) - 1
    j = np.arange(segments)
    jn = (j + 1) % segments
    faces = [np.stack([np.zeros(segments, dtype=np.int64), 1 + j, 1 + jn], axis=1)]
    for i in range(rings - 2):
        a, b = 1 + i * segments + j, 1 + i * segments + jn
        c, d = a + segments, b + segments
        # (a, c, d) and (a, d, b): "south x east" is outward.
        faces += [np.stack([a, c, d], axis=1), np.stack([a, d, b], axis=1)]
    last = 1 + (rings - 2) * segments
    faces.append(np.stack([np.full(segments, south), last + jn, last + j], axis=1))
    return MeshData(pos, np.concatenate(faces), pos.copy())


@functools.lru_cache(maxsize=64)
def _unit_tube(segments: int, caps: bool = False) -> MeshData:
    """Cylinder of radius 1 from z=0 to z=1, open unless `caps` (caps get their own vertices)."""
    cos_t, sin_t = _ring(segments)
    zero, one = np.zeros(segments), np.ones(segments)
    bottom = np.stack([cos_t, sin_t, zero], axis=1)
    top = np.stack([cos_t, sin_t, one], axis=1)
    j = np.arange(segments)
    jn = (j + 1) % segments
    pos = [bottom, top]
    nrm = [np.stack([cos_t, sin_t, zero], axis=1)] * 2
    faces = [np.stack([j, jn, segments + jn], axis=1), np.stack([j, segments + jn, segments + j], axis=1)]
    if caps:
        base = 2 * segments
        # bottom cap: centre then rim, normal -Z; top cap likewise with +Z.
        pos += [np.zeros((1, 3)), bottom, np.array([[0.0, 0.0, 1.0]]), top]
        nrm += [np.tile([0.0, 0.0, -1.0], (segments + 1, 1)), np.tile([0.0, 0.0, 1.0], (segments + 1, 1))]
        faces.append(np.stack([np.full(segments, base), base + 1 + jn, base + 1 + j], axis=1))
        top0 = base + segments + 1
        faces.append(np.stack([np.full(segments, top0), top0 + 1 + j, top0 + 1 + jn], axis=1))
    return MeshData(np.concatenate(pos), np.concatenate(faces), np.concatenate(nrm))


def _segment_matrices(starts: np.ndarray, ends: np.ndarray, radius: float) -> np.ndarray:
    """Matrices mapping the unit tube onto cylinders of `radius` from each start to each end."""
    d = ends - starts
    e1, e2, _ = _frames(d)
    m = np.zeros((len(starts), 4, 4))
    m[:, :3, 0], m[:, :3, 1], m[:, :3, 2], m[:, :3, 3] = radius * e1, radius * e2, d, starts
    m[:, 3, 3] = 1.0
    return m


def _sphere_matrices(centres: np.ndarray, radius: float) -> np.ndarray:
    m = np.zeros((len(centres), 4, 4))
    m[:, 0, 0] = m[:, 1, 1] = m[:, 2, 2] = radius
    m[:, :3, 3] = centres
    m[:, 3, 3] = 1.0
    return m


def _tubes(starts: np.ndarray, ends: np.ndarray, joints: np.ndarray, radius: float,
           quality: float) -> MeshData | None:
    """Open cylinders between start/end pairs plus spheres at `joints`, all of one radius: the
    decomposition BOOGA uses for curves and text strokes."""
    if radius <= 0:
        return None
    segments = _segments(TUBE_SEGMENTS, quality, 6)
    starts, ends = np.asarray(starts, float).reshape(-1, 3), np.asarray(ends, float).reshape(-1, 3)
    keep = np.linalg.norm(ends - starts, axis=1) > 1e-12 * max(radius, 1.0)
    batches = []
    if keep.any():
        batches.append((_unit_tube(segments), _segment_matrices(starts[keep], ends[keep], radius)))
    joints = np.asarray(joints, float).reshape(-1, 3)
    if len(joints):
        batches.append((_unit_sphere(segments, max(3, segments // 2)), _sphere_matrices(joints, radius)))
    return _transform_batches(batches)


def _polyline_tube(points: np.ndarray, radius: float, quality: float, joints: str) -> MeshData | None:
    """Cylinders along consecutive points; joints="none" | "after" (a sphere at every point but the
    first, as BOOGA's Bezier decomposition) | "all"."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:
        return None
    balls = {"none": points[:0], "after": points[1:], "all": points}[joints]
    return _tubes(points[:-1], points[1:], balls, radius, quality)


# ---------------------------------------------------------------------------- basic primitives


def _sphere(node: n.Sphere, quality: float) -> MeshData | None:
    if node.radius <= 0:
        return None
    unit = _unit_sphere(_segments(SPHERE_SEGMENTS, quality, 8), _segments(SPHERE_RINGS, quality, 4))
    return _transform_batches([(unit, _sphere_matrices(np.array([node.center], float), node.radius))])


def _box(node: n.Box, quality: float) -> MeshData | None:
    lo = np.minimum(node.corner1, node.corner2).astype(float)
    hi = np.maximum(node.corner1, node.corner2).astype(float)
    pos, nrm, faces = [], [], []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3  # e_b x e_c = e_axis
        for sign in (-1.0, 1.0):
            quad = np.zeros((4, 3))
            quad[:, axis] = hi[axis] if sign > 0 else lo[axis]
            # (0,0) (1,0) (1,1) (0,1) in (b, c) is counter-clockwise about +e_axis.
            quad[:, b] = [lo[b], hi[b], hi[b], lo[b]]
            quad[:, c] = [lo[c], lo[c], hi[c], hi[c]]
            if sign < 0:
                quad = quad[::-1]
            normal = np.zeros(3)
            normal[axis] = sign
            base = len(pos) * 4
            pos.append(quad)
            nrm.append(np.tile(normal, (4, 1)))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return _mesh(np.concatenate(pos), np.array(faces), np.concatenate(nrm))


def _cylinder(node: n.Cylinder, quality: float) -> MeshData | None:
    start, end = np.asarray(node.start, float), np.asarray(node.end, float)
    if node.radius <= 0 or np.linalg.norm(end - start) < 1e-12:
        return None  # BOOGA warns for start = end; nothing visible is left
    unit = _unit_tube(_segments(ROUND_SEGMENTS, quality, 8), caps=node.closed)
    return _transform_batches([(unit, _segment_matrices(start[None], end[None], node.radius))])


def _cone(node: n.Cone, quality: float) -> MeshData | None:
    start, end = np.asarray(node.start, float), np.asarray(node.end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    r0, r1 = max(float(node.start_radius), 0.0), max(float(node.end_radius), 0.0)
    if length < 1e-12 or max(r0, r1) <= 0:
        return None
    seg = _segments(ROUND_SEGMENTS, quality, 8)
    cos_t, sin_t = _ring(seg)
    j = np.arange(seg)
    jn = (j + 1) % seg
    # Built in the cone's frame (z along the axis), then moved rigidly.
    slope = (r0 - r1) / length

    def side_normals(c: np.ndarray, s: np.ndarray) -> np.ndarray:
        return _normalize_rows(np.stack([c, s, np.full(len(c), slope)], axis=1))

    parts: list[MeshData | None] = []
    ring0 = np.stack([r0 * cos_t, r0 * sin_t, np.zeros(seg)], axis=1)
    ring1 = np.stack([r1 * cos_t, r1 * sin_t, np.full(seg, length)], axis=1)
    if r0 > 0 and r1 > 0:
        faces = np.concatenate([np.stack([j, jn, seg + jn], axis=1), np.stack([j, seg + jn, seg + j], axis=1)])
        parts.append(_mesh(np.vstack([ring0, ring1]), faces, np.vstack([side_normals(cos_t, sin_t)] * 2)))
    else:
        # An apex: one triangle per segment, each with its own apex vertex carrying the normal at
        # the segment's middle angle (one shared apex vertex would have no meaningful normal).
        mid = 2.0 * np.pi * (j + 0.5) / seg
        apex_n = side_normals(np.cos(mid), np.sin(mid))
        rim, apex_z = (ring0, length) if r0 > 0 else (ring1, 0.0)
        apex = np.tile([0.0, 0.0, apex_z], (seg, 1))
        tri = np.stack([j, jn, seg + j], axis=1) if r0 > 0 else np.stack([seg + j, jn, j], axis=1)
        parts.append(_mesh(np.vstack([rim, apex]), tri, np.vstack([side_normals(cos_t, sin_t), apex_n])))
    if node.closed:
        for r, z, sign in ((r0, 0.0, -1.0), (r1, length, 1.0)):
            if r > 0:
                rim = np.stack([r * cos_t, r * sin_t, np.full(seg, z)], axis=1)
                fan = np.stack([np.zeros(seg, dtype=np.int64), 1 + j, 1 + jn], axis=1)
                if sign < 0:
                    fan = fan[:, [0, 2, 1]]
                parts.append(MeshData(np.vstack([[0.0, 0.0, z], rim]), fan, np.tile([0.0, 0.0, sign], (seg + 1, 1))))
    mesh = _concat(parts)
    if mesh is None:
        return None
    e1, e2, e3 = _frame(axis)
    return _transform_batches([(mesh, _rigid(e1, e2, e3, start)[None])])


def _disc(node: n.Disc, quality: float) -> MeshData | None:
    if node.radius <= 0 or np.linalg.norm(node.normal) < 1e-12:
        return None
    seg = _segments(ROUND_SEGMENTS, quality, 8)
    u, v, w = _frame(node.normal)
    cos_t, sin_t = _ring(seg)
    centre = np.asarray(node.center, float)
    rim = centre + node.radius * (cos_t[:, None] * u + sin_t[:, None] * v)
    j = np.arange(seg)
    # Counter-clockwise about the normal (u x v = normal): the disc faces where BOOGA says.
    faces = np.stack([np.zeros(seg, dtype=np.int64), 1 + j, 1 + (j + 1) % seg], axis=1)
    return _mesh(np.vstack([centre, rim]), faces, np.tile(w, (seg + 1, 1)))


def _torus(node: n.Torus, quality: float) -> MeshData | None:
    big, small = float(node.swept_radius), float(node.tube_radius)
    if big <= 0 or small <= 0 or np.linalg.norm(node.normal) < 1e-12:
        return None
    nu = _segments(ROUND_SEGMENTS, quality, 8)
    nv = _segments(TORUS_TUBE_SEGMENTS, quality, 4)
    u, v, w = _frame(node.normal)
    ct, st = _ring(nu)
    cp, sp = _ring(nv)
    radial = ct[:, None, None] * u + st[:, None, None] * v  # (nu,1,3)
    normal = cp[None, :, None] * radial + sp[None, :, None] * w  # (nu,nv,3)
    pos = np.asarray(node.center, float) + big * radial + small * normal
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = i * nv + j
    b = ((i + 1) % nu) * nv + j
    c = ((i + 1) % nu) * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    # d(theta) x d(phi) points outward, so (a, b, c) / (a, c, d) with i = theta, j = phi.
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return _mesh(pos.reshape(-1, 3), faces, normal.reshape(-1, 3))


def _triangle(node: n.Triangle, quality: float) -> MeshData | None:
    pos = np.asarray(node.vertices, dtype=np.float64)
    face_n = np.cross(pos[1] - pos[0], pos[2] - pos[0])
    if np.linalg.norm(face_n) < 1e-300:
        return None
    if node.normals is not None:
        # The builder already reordered the vertices so the face agrees with the given normals.
        nrm = _normalize_rows(np.asarray(node.normals, dtype=np.float64))
        nrm[np.linalg.norm(nrm, axis=1) == 0] = face_n / np.linalg.norm(face_n)
    else:
        nrm = np.tile(face_n / np.linalg.norm(face_n), (3, 1))
    return _mesh(pos, [[0, 1, 2]], nrm)


def _triangulate(rings: list[np.ndarray]) -> np.ndarray:
    """Triangles (indices into the concatenated rings) of an outline with holes, all wound
    counter-clockwise in 2D (earcut ignores ring orientation; so do we, then fix the winding)."""
    verts = np.ascontiguousarray(np.concatenate(rings), dtype=np.float64)
    ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    tri = np.asarray(mapbox_earcut.triangulate_float64(verts, ends), dtype=np.int64).reshape(-1, 3)
    if not len(tri):
        return tri
    a, b, c = verts[tri[:, 0]], verts[tri[:, 1]], verts[tri[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = tri[cross != 0]
    flip = cross[cross != 0] < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


def _polygon(node: n.Polygon, quality: float) -> MeshData | None:
    outer = np.asarray(node.vertices, dtype=np.float64).reshape(-1, 3)
    if len(outer) < 3:
        return None
    normal = _newell_normal(outer)
    if np.linalg.norm(normal) < 1e-300:
        return None
    # Project onto the plane with u x v = normal: the outline's right-hand-rule order becomes
    # counter-clockwise in (u, v), so counter-clockwise triangles face along BOOGA's normal.
    u, v, w = _frame(normal)
    rings3 = [outer] + [np.asarray(h, float).reshape(-1, 3) for h in node.holes if len(h) >= 3]
    rings2 = [np.stack([r @ u, r @ v], axis=1) for r in rings3]
    faces = _triangulate(rings2)
    pos = np.concatenate(rings3)
    return _mesh(pos, faces, np.tile(w, (len(pos), 1)))


def _polyextrude(node: n.PolyExtrude, quality: float) -> MeshData | None:
    outer = np.asarray(node.vertices, dtype=np.float64).reshape(-1, 3)
    if len(outer) < 3 or abs(_signed_area_2d(outer[:, :2])) < 1e-300:
        return None
    # As PolygonExtrude.C: outline counter-clockwise seen from +Z, holes clockwise, so every wall
    # quad (a, b, b+h, a+h) faces out of the solid.
    if _signed_area_2d(outer[:, :2]) < 0:
        outer = outer[::-1]
    rings = [outer]
    for hole in node.holes:
        hole = np.asarray(hole, dtype=np.float64).reshape(-1, 3)
        if len(hole) >= 3:
            rings.append(hole[::-1] if _signed_area_2d(hole[:, :2]) > 0 else hole)
    base = np.concatenate(rings)
    tri = _triangulate([r[:, :2] for r in rings])
    down = np.tile([0.0, 0.0, -1.0], (len(base), 1))
    bottom = _mesh(base, tri[:, [0, 2, 1]], down)
    height = float(node.height)
    if height <= 0:
        return bottom  # BOOGA: "height not positive", only the base polygon is made
    lift = np.array([0.0, 0.0, height])
    top = _mesh(base + lift, tri, -down)
    walls = []
    for ring in rings:
        a, b = ring, np.roll(ring, -1, axis=0)
        quads = np.stack([a, b, b + lift, a + lift], axis=1)  # (k,4,3)
        d = b - a
        wall_n = _normalize_rows(np.stack([d[:, 1], -d[:, 0], np.zeros(len(d))], axis=1))
        k = np.arange(len(ring))[:, None] * 4
        faces = np.concatenate([k + [0, 1, 2], k + [0, 2, 3]])
        walls.append(_mesh(quads.reshape(-1, 3), faces, np.repeat(wall_n, 4, axis=0)))
    return _concat([bottom, top, *walls])


# ------------------------------------------------------------------------------------------ text


@functools.lru_cache(maxsize=4)
def _stroke_font(name: str) -> dict[int, tuple[tuple[np.ndarray, ...], float]]:
    """{ASCII code: (strokes in font units, advance)} of BOOGA's ROMAN or MONO_ROMAN
    (renderfarm.scene.strokefont: the X Consortium PEX stroke fonts BOOGA draws). Codes without
    a glyph (controls) are absent."""
    mono = name == "MONO_ROMAN"
    table: dict[int, tuple[tuple[np.ndarray, ...], float]] = {}
    for line in strokefont.GLYPHS.splitlines():
        code, advance, shift, *rest = line.split(" ", 3)
        dx = float(shift) if mono else 0.0
        strokes = tuple(np.array([[float(x) + dx, float(y)] for x, y in (p.split(",") for p in stroke.split())])
                        for stroke in rest[0].split("|")) if rest else ()
        table[int(code)] = (strokes, strokefont.MONO_ADVANCE if mono else float(advance))
    return table


def text_layout(node: n.Text) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """The stroke segments (starts, ends), joint centres, stroke radius and total advance of a
    text node, in its local coordinates (YZ plane, baseline along +Y, glyphs up +Z).

    As BOOGA's Text3D: the font is scaled by height / 119.048 (its top, not the cap line, becomes
    `height`); the strokes are cylinders and spheres of `radius` (not a diameter); the first glyph
    starts at y = 0 and each glyph advances by its own width times that scale plus 2 * radius."""
    # Text3D::setHeight/setRadius ignore values below EPSILON and keep the prototype's 10 and 1.
    height = float(node.height) if node.height >= EPSILON else 10.0
    radius = float(node.radius) if node.radius >= EPSILON else 1.0
    font = _stroke_font(node.font if node.font in ("ROMAN", "MONO_ROMAN") else "ROMAN")
    scale = height / strokefont.TOP
    starts, ends, joints = [], [], []
    y = 0.0
    for char in node.text:
        code = ord(char)
        if code > 127:
            continue  # a negative `char` in BOOGA: getChar refuses it, no advance either
        strokes, advance = font.get(code, ((), 0.0))  # controls: no strokes, width 0
        for stroke in strokes:
            pts = np.column_stack([np.zeros(len(stroke)), y + stroke[:, 0] * scale, stroke[:, 1] * scale])
            starts.append(pts[:-1])
            ends.append(pts[1:])
            joints.append(pts)
        y += advance * scale + 2.0 * radius
    if joints:
        # Closed strokes repeat their first point: one sphere per distinct joint is enough.
        balls = np.unique(np.round(np.concatenate(joints), 12), axis=0)
        return np.concatenate(starts), np.concatenate(ends), balls, radius, y
    empty = np.zeros((0, 3))
    return empty, empty, empty, radius, y


def _text(node: n.Text, quality: float) -> MeshData | None:
    starts, ends, joints, radius, _ = text_layout(node)
    if not len(joints):
        return None
    return _tubes(starts, ends, joints, radius, quality)


# ------------------------------------------------------------------------- curves and patches


def _bezier_level(precision: float) -> int:
    """Segments of BOOGA's recursive Bezier subdivision (BezierCurve3D::createDecomposition)."""
    if precision > 0.7:
        return 32
    if precision >= 0.5:
        return 16
    if precision >= 0.3:
        return 8
    return 4


def _bernstein(degree: int, t: np.ndarray) -> np.ndarray:
    k = np.arange(degree + 1)
    coeff = np.array([math.comb(degree, i) for i in k], dtype=np.float64)
    return coeff * t[:, None] ** k * (1.0 - t[:, None]) ** (degree - k)


def _bernstein_derivative(degree: int, t: np.ndarray) -> np.ndarray:
    if degree == 0:
        return np.zeros((len(t), 1))
    lower = _bernstein(degree - 1, t)
    pad = np.zeros((len(t), 1))
    return degree * (np.hstack([pad, lower]) - np.hstack([lower, pad]))


def _beziercurve(node: n.BezierCurve, quality: float) -> MeshData | None:
    pts = np.asarray(node.points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 2 or node.radius <= 0:
        return None  # radius 0 is a Line3D in BOOGA, which rays never hit
    count = max(1, int(round(_bezier_level(node.precision) * quality)))
    samples = _bernstein(len(pts) - 1, np.linspace(0.0, 1.0, count + 1)) @ pts
    return _polyline_tube(samples, node.radius, quality, joints="after")


def _interpolationcurve(node: n.InterpolationCurve, quality: float) -> MeshData | None:
    if node.radius <= 0 or len(node.points) < 2:
        return None
    curve, _ = InterpolationCurve.create(node.radius, node.points)
    # BOOGA decomposes each piece into Bezier curves of the node's precision.
    count = (len(node.points) - 1) * max(1, int(round(_bezier_level(node.precision) * quality)))
    samples = np.array([curve.point(u)[0] for u in np.linspace(0.0, 1.0, count + 1)])
    return _polyline_tube(samples, node.radius, quality, joints="after")


def _grid_faces(nu: int, nv: int) -> np.ndarray:
    """Two triangles per grid cell: (i,j) (i+1,j) (i,j+1) and (i+1,j+1) (i,j+1) (i+1,j), as
    Nurbs3D::createDecomposition, so the geometric normal is dS/du x dS/dv."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    p1, p2, p3, p4 = i * nv + j, (i + 1) * nv + j, i * nv + j + 1, (i + 1) * nv + j + 1
    return np.concatenate([np.stack([p1, p2, p3], -1).reshape(-1, 3), np.stack([p4, p3, p2], -1).reshape(-1, 3)])


def _grid_mesh(pos: np.ndarray, su: np.ndarray, sv: np.ndarray) -> MeshData | None:
    """A (nu, nv) sampled surface with analytic normals dS/du x dS/dv; where that vanishes (poles,
    collapsed edges) the welded area-weighted normal is used instead."""
    nu, nv = pos.shape[:2]
    faces = _grid_faces(nu, nv)
    flat = pos.reshape(-1, 3)
    normal = np.cross(su, sv).reshape(-1, 3)
    length = np.linalg.norm(normal, axis=1)
    scale = np.linalg.norm(su, axis=-1).reshape(-1) * np.linalg.norm(sv, axis=-1).reshape(-1)
    bad = length <= 1e-9 * np.maximum(scale, 1e-300)
    normal = _normalize_rows(normal)
    if bad.any():
        normal[bad] = _vertex_normals(flat, faces)[bad]
    return _mesh(flat, faces, normal)


def _bezierpatch(node: n.BezierPatch, quality: float) -> MeshData | None:
    # BezierPatch3D's prototype vertices are all (0,0,0) and `make` overwrites the first ones
    # given, so a patch with fewer than 16 points keeps the origin for the rest; we do the same.
    ctrl = np.zeros((16, 3))
    given = np.asarray(node.points, dtype=np.float64).reshape(-1, 3)[:16]
    ctrl[: len(given)] = given
    grid = ctrl.reshape(4, 4, 3)  # grid[t][s]: vertex 4*i + j is row i (t), column j (s)
    cells = _segments(PATCH_CELLS * node.precision, quality, 2)
    s = np.linspace(0.0, 1.0, cells + 1)
    bs, dbs = _bernstein(3, s), _bernstein_derivative(3, s)
    # First index s, second t: triangles (s,t) (s+1,t) (s,t+1) face dS/ds x dS/dt, BOOGA's order.
    pos = np.einsum("ai,bj,jik->abk", bs, bs, grid)
    ps = np.einsum("ai,bj,jik->abk", dbs, bs, grid)
    pt = np.einsum("ai,bj,jik->abk", bs, dbs, grid)
    return _grid_mesh(pos, ps, pt)


# ------------------------------------------------------------------------------------- NURBS


@dataclass(frozen=True)
class _Surface:
    """A tensor-product NURBS surface: full (clamped) knot vectors, control net P[u][v], W[u][v]."""

    pu: int
    uknots: np.ndarray
    pv: int
    vknots: np.ndarray
    points: np.ndarray  # (nu, nv, 3)
    weights: np.ndarray  # (nu, nv)

    def transposed(self) -> _Surface:
        return _Surface(self.pv, self.vknots, self.pu, self.uknots,
                        self.points.transpose(1, 0, 2), self.weights.T)


def _basis(knots: np.ndarray, degree: int, u: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """All `count` B-spline basis functions of `degree` and their derivatives at each u: two
    (len(u), count) matrices, by the Cox-de Boor recursion vectorised over u (the same functions
    NurbsCurve.basis computes one span at a time)."""
    k = np.asarray(knots, dtype=np.float64)
    lo, hi = k[degree], k[count]
    u = np.clip(np.asarray(u, dtype=np.float64), lo, hi)[:, None]
    basis = ((k[:-1] <= u) & (u < k[1:])).astype(np.float64)
    # The domain's right end belongs to the last non-empty span (half-open spans miss it).
    spans = np.flatnonzero(k[:-1] < k[1:])
    last = spans[spans <= count - 1].max()
    at_end = u[:, 0] >= hi
    basis[at_end] = 0.0
    basis[at_end, last] = 1.0
    lower = basis
    for d in range(1, degree + 1):
        cols = len(k) - 1 - d
        left = k[d:d + cols] - k[:cols]
        right = k[d + 1:d + 1 + cols] - k[1:1 + cols]
        a = np.divide(u - k[:cols], left, out=np.zeros((len(u), cols)), where=left > 0)
        b = np.divide(k[d + 1:d + 1 + cols] - u, right, out=np.zeros((len(u), cols)), where=right > 0)
        lower = basis
        basis = a * basis[:, :cols] + b * basis[:, 1:cols + 1]
    # dN_i,p = p (N_i,p-1 / (k_i+p - k_i) - N_i+1,p-1 / (k_i+p+1 - k_i+1))
    cols = count
    left = k[degree:degree + cols] - k[:cols]
    right = k[degree + 1:degree + 1 + cols] - k[1:1 + cols]
    da = np.divide(lower[:, :cols], left, out=np.zeros((len(u), cols)), where=left > 0)
    db = np.divide(lower[:, 1:cols + 1], right, out=np.zeros((len(u), cols)), where=right > 0)
    return basis[:, :count], degree * (da - db)


def _full_knots(degree: int, knots: Sequence[float], count: int) -> np.ndarray:
    """BOOGA's stored knots (degree + count - 1 of them) made into the full clamped vector."""
    stored = normalize_knots(degree, knots)
    if len(stored) != degree + count - 1:
        raise NurbsError(f"{len(stored)} knots for degree {degree} and {count} control points")
    return np.array([stored[0], *stored, stored[-1]], dtype=np.float64)


def _surface_samples(surf: _Surface, precision: float, quality: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameter samples of both directions. Counts as Nurbs3D::createDecomposition: 100 *
    precision segments per direction, the shorter direction (by average control-polygon length)
    coarsened so the patches come out square. Unlike BOOGA, which spaces them evenly over the
    whole domain, the segments are shared out over the knot spans so every knot is a sample (the
    exact points of a NURBS circle lie there) and each curved span gets at least a few."""
    segs = max(1, int(round(100.0 * precision * quality)))
    p = surf.points
    u_len = float(np.linalg.norm(np.diff(p, axis=0), axis=-1).sum(axis=0).mean()) if len(p) > 1 else 0.0
    v_len = float(np.linalg.norm(np.diff(p, axis=1), axis=-1).sum(axis=1).mean()) if p.shape[1] > 1 else 0.0
    su = sv = segs
    if u_len > v_len > 0:
        sv = max(1, int(round(segs * v_len / u_len)))
    elif v_len > u_len > 0:
        su = max(1, int(round(segs * u_len / v_len)))
    nu, nv = p.shape[:2]
    return (_span_samples(surf.uknots, surf.pu, nu, su, quality),
            _span_samples(surf.vknots, surf.pv, nv, sv, quality))


def _span_samples(knots: np.ndarray, degree: int, count: int, segments: int, quality: float) -> np.ndarray:
    """About `segments` parameter steps over the domain, split over the knot spans by length."""
    domain = knots[degree:count + 1]
    bounds = np.unique(domain)
    lengths = np.diff(bounds)
    total = float(lengths.sum())
    # A curved span (degree > 1) needs several steps: a quarter circle as one chord is a square.
    least = _segments(SURFACE_STEPS_PER_SPAN, quality, 2) if degree > 1 else 1
    per_span = np.maximum(least, np.round(segments * lengths / total).astype(int))
    scale = min(1.0, (MAX_SURFACE_SAMPLES - 1) / max(int(per_span.sum()), 1))
    per_span = np.maximum(1, np.floor(per_span * scale).astype(int))
    steps = [np.linspace(a, b, k, endpoint=False) for a, b, k in zip(bounds[:-1], bounds[1:], per_span, strict=True)]
    return np.concatenate([*steps, bounds[-1:]])


def _tessellate_surface(surf: _Surface, precision: float, quality: float, outward: bool = False) -> MeshData | None:
    nu, nv = surf.points.shape[:2]
    us, vs = _surface_samples(surf, precision, quality)
    bu, dbu = _basis(surf.uknots, surf.pu, us, nu)
    bv, dbv = _basis(surf.vknots, surf.pv, vs, nv)
    w = surf.weights
    pw = surf.points * w[..., None]
    num = np.einsum("ai,ijk,bj->abk", bu, pw, bv)
    den = bu @ w @ bv.T
    if np.any(np.abs(den) < 1e-300):
        return None  # zero weight sum: the surface is undefined there
    pos = num / den[..., None]
    su = (np.einsum("ai,ijk,bj->abk", dbu, pw, bv) - (dbu @ w @ bv.T)[..., None] * pos) / den[..., None]
    sv = (np.einsum("ai,ijk,bj->abk", bu, pw, dbv) - (bu @ w @ dbv.T)[..., None] * pos) / den[..., None]
    mesh = _grid_mesh(pos, su, sv)
    if mesh is not None and outward and _signed_volume(mesh) < 0:
        mesh = MeshData(mesh.positions, mesh.faces[:, [0, 2, 1]], -_normals_of(mesh))
    return mesh


def _signed_volume(mesh: MeshData) -> float:
    p = mesh.positions
    f = mesh.faces.astype(np.int64)
    return float(np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum() / 6.0)


def _nurbs_curve_samples(curve: NurbsCurve, precision: float, quality: float) -> np.ndarray:
    """100 * precision + 1 points evenly in parameter, as Nurbs3D::createDecomposition."""
    count = max(2, int(round(100.0 * precision * quality)) + 1)
    lo, hi = curve.domain
    return np.array([curve.point(u)[0] for u in np.linspace(lo, hi, count)])


def _curve_surface_parts(node: n.Nurbs) -> _Surface:
    """The surface of a `nurbs "surface"` node: vectors (nu, nv, P...) and weights (nu, nv, w...)
    with P[u][v] in u-major order (Nurbs3DAttrVectors)."""
    vec, wts = node.vectors, node.weights
    if len(node.uknots) < 2 or len(node.vknots) < 2 or len(vec) < 3 or len(wts) < 3:
        raise NurbsError("a NURBS surface needs uknots, vknots, vectors (nu, nv, ...) and weights")
    nu, nv = vec[0], vec[1]
    if not all(isinstance(c, float | int) and float(c).is_integer() and c >= 1 for c in (nu, nv)):
        raise NurbsError("vectors: a surface starts with the counts nu, nv")
    nu, nv = int(nu), int(nv)
    points = [p for p in vec[2:] if isinstance(p, tuple) and len(p) == 3]
    if len(points) != nu * nv or len(vec) - 2 != nu * nv:
        raise NurbsError(f"vectors: {len(vec) - 2} points for {nu} x {nv}")
    if tuple(wts[:2]) != (nu, nv) or len(wts) - 2 != nu * nv:
        raise NurbsError("weights: counts do not match the vectors")
    pu, pv = node.uknots[0], node.vknots[0]
    for p in (pu, pv):
        if not float(p).is_integer() or p < 1:
            raise NurbsError(f"NURBS degree must be a positive integer, got {p!r}")
    return _Surface(int(pu), _full_knots(int(pu), node.uknots[1:], nu), int(pv),
                    _full_knots(int(pv), node.vknots[1:], nv),
                    np.array(points, dtype=np.float64).reshape(nu, nv, 3),
                    np.array(wts[2:], dtype=np.float64).reshape(nu, nv))


def _nurbs(node: n.Nurbs, quality: float) -> MeshData | None:
    if node.kind == "surface":
        return _tessellate_surface(_curve_surface_parts(node), node.precision, quality)
    curve, _ = NurbsCurve.from_bsdl(node.uknots, node.vectors, node.weights)
    # BOOGA chains plain cylinders of radius `diameter` (no joint spheres) through the samples.
    return _polyline_tube(_nurbs_curve_samples(curve, node.precision, quality), node.diameter, quality, "none")


# NURBS convenience shapes (framework/nurbs/src): their control nets, rebuilt as BOOGA does.

_HALF_SQRT = math.sqrt(0.5)
_CIRCLE_KNOTS = (0.0, 0.0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1.0, 1.0)  # stored, degree 2
_CIRCLE_XY = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0))
_CIRCLE_WEIGHTS = tuple(1.0 if i % 2 == 0 else _HALF_SQRT for i in range(9))


def _circle(radius: float, centre: Sequence[float], normal: Sequence[float]) -> NurbsCurve:
    """NurbsCircle3D: nine control points on the square around the circle, rotated onto normal."""
    rot = _rotation_z_to(normal)
    pts = [tuple(np.asarray(centre, float) + rot @ (radius * x, radius * y, 0.0)) for x, y in _CIRCLE_XY]
    curve, _ = NurbsCurve.create(2, _CIRCLE_KNOTS, pts, _CIRCLE_WEIGHTS)
    return curve


def _revolve(curve: NurbsCurve) -> _Surface:
    """Nurbs3DCreator::surfaceOfRevolution: about +Z, the section's x as radius and z as height
    (its y is ignored), v running from +X towards -Y in four quarter arcs."""
    pts = np.asarray(curve.points, dtype=np.float64)
    ring = np.array([(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0)], float)
    dist, height = pts[:, 0], pts[:, 2]
    net = np.empty((len(pts), 9, 3))
    net[:, :, 0] = dist[:, None] * ring[:, 0]
    net[:, :, 1] = dist[:, None] * ring[:, 1]
    net[:, :, 2] = height[:, None]
    weights = np.asarray(curve.weights, float)[:, None] * np.array(_CIRCLE_WEIGHTS)
    return _Surface(curve.degree, np.asarray(curve.knots, float), 2,
                    _full_knots(2, _CIRCLE_KNOTS, 9), net, weights)


def _sweep(section: NurbsCurve, path: NurbsCurve) -> _Surface:
    """Nurbs3DCreator::sweep (translational): section moved along path - path[0], then transposed."""
    s, t = np.asarray(section.points, float), np.asarray(path.points, float)
    net = s[:, None, :] + (t - t[0])[None, :, :]
    weights = np.outer(section.weights, path.weights)
    return _Surface(section.degree, np.asarray(section.knots, float), path.degree,
                    np.asarray(path.knots, float), net, weights).transposed()


def _swing(section: NurbsCurve, path: NurbsCurve) -> _Surface:
    """Nurbs3DCreator::swing: the path scaled in XY by section.x / path[0].x at section height z."""
    s, t = np.asarray(section.points, float), np.asarray(path.points, float)
    if abs(t[0, 0]) < 1e-300:
        raise NurbsError("nurbsswinging: the path's first point has x = 0")
    alpha = s[:, 0] / t[0, 0]
    net = np.empty((len(s), len(t), 3))
    net[:, :, 0] = alpha[:, None] * t[None, :, 0]
    net[:, :, 1] = alpha[:, None] * t[None, :, 1]
    net[:, :, 2] = s[:, None, 2]
    weights = np.outer(section.weights, path.weights)
    return _Surface(section.degree, np.asarray(section.knots, float), path.degree,
                    np.asarray(path.knots, float), net, weights).transposed()


def _section_curve(curve: n.Nurbs | None) -> NurbsCurve:
    if curve is None or curve.kind != "curve":
        raise NurbsError("a nurbs \"curve\" is needed")
    return NurbsCurve.from_bsdl(curve.uknots, curve.vectors, curve.weights)[0]


def _interpolation_params(points: np.ndarray, centripetal: bool) -> np.ndarray:
    d = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    if centripetal:
        d = np.sqrt(d)
    total = d.sum()
    if total <= 0:
        raise NurbsError("nurbsinterpolation: all data points coincide")
    return np.concatenate([[0.0], np.cumsum(d) / total])


def _interpolate(data: np.ndarray, params: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Global interpolation (Piegl & Tiller 9.2.1, as Nurbs3DCreator::interpolate): knots by
    averaging the parameters, then one linear solve. Returns (full knots, control points)."""
    count = len(data)
    inner = [params[j:j + degree].sum() / degree for j in range(1, count - degree)]
    knots = _full_knots(degree, [0.0, *inner, 1.0], count)
    basis, _ = _basis(knots, degree, params, count)
    try:
        ctrl = np.linalg.solve(basis, data.reshape(count, -1)).reshape(data.shape)
    except np.linalg.LinAlgError as exc:
        raise NurbsError("nurbsinterpolation: singular interpolation system") from exc
    return knots, ctrl


def _nurbs_interpolation(node: n.NurbsShape, quality: float) -> MeshData | None:
    """Spheres of 3 * diameter at the data points plus the interpolating degree-2 curve (tubes of
    `diameter`) or surface, as NurbsInterpolation3D::createDecomposition."""
    data = node.datapoints
    if not data:
        return None
    degree = 2  # Nurbs3DCreator::interpolate's default; "sensible degree" was a TO DO in BOOGA
    if data[0] == len(data) - 1:
        pts = np.array([p for p in data[1:] if isinstance(p, tuple)], dtype=np.float64).reshape(-1, 3)
        grid = None
    else:
        nu, nv = int(data[0]), int(data[1])
        pts = np.array(data[2:], dtype=np.float64).reshape(-1, 3)
        if len(pts) != nu * nv:
            return None
        grid = pts.reshape(nu, nv, 3)
    balls = _tubes(np.zeros((0, 3)), np.zeros((0, 3)), pts, 3.0 * node.diameter, quality)
    try:
        if grid is None:
            if len(pts) <= degree:
                return balls  # BOOGA: "too few data points for degree", only the spheres remain
            knots, ctrl = _interpolate(pts, _interpolation_params(pts, centripetal=True), degree)
            curve, _ = NurbsCurve.create(degree, list(knots[1:-1]), [tuple(p) for p in ctrl], [1.0] * len(ctrl))
            line = _polyline_tube(_nurbs_curve_samples(curve, node.precision, quality), node.diameter, quality, "none")
            return _concat([balls, line])
        nu, nv = grid.shape[:2]
        if nu <= degree or nv <= degree:
            return balls
        # Chord-length parameters averaged over the rows (u) and the columns (v).
        up = np.mean([_interpolation_params(grid[:, j], False) for j in range(nv)
                      if np.ptp(grid[:, j], axis=0).any()], axis=0)
        vp = np.mean([_interpolation_params(grid[i], False) for i in range(nu)
                      if np.ptp(grid[i], axis=0).any()], axis=0)
        uk, rows = _interpolate(grid, up, degree)
        vk, net = _interpolate(rows.transpose(1, 0, 2), vp, degree)
        surf = _Surface(degree, uk, degree, vk, net.transpose(1, 0, 2), np.ones((nu, nv)))
        return _concat([balls, _tessellate_surface(surf, node.precision, quality)])
    except NurbsError:
        return balls


def _vec3(value: object) -> np.ndarray:
    if not (isinstance(value, tuple) and len(value) == 3):
        raise NurbsError(f"expected a 3D vector, got {value!r}")
    return np.asarray(value, dtype=np.float64)


def _nurbs_shape(node: n.NurbsShape, quality: float) -> MeshData | None:
    kind = _keyword(node)
    p, prec, dia = node.params, node.precision, node.diameter
    if kind == "nurbscircle":
        curve = _circle(float(p[0]), _vec3(p[1]), _vec3(p[2]))
        return _polyline_tube(_nurbs_curve_samples(curve, prec, quality), dia, quality, "none")
    if kind in ("nurbsline", "nurbspolyline"):
        # NurbsLine3D / NurbsPolyLine3D decompose into one cylinder per leg.
        return _polyline_tube(np.array([_vec3(v) for v in p]), dia, quality, "none")
    if kind == "nurbssquare":
        half = float(p[0]) / 2.0
        rot = _rotation_z_to(_vec3(p[2]))
        corners = [(half, -half), (half, half), (-half, half), (-half, -half), (half, -half)]
        pts = np.array([_vec3(p[1]) + rot @ (x, y, 0.0) for x, y in corners])
        return _polyline_tube(pts, dia, quality, "none")
    if kind == "nurbssphere":
        r, centre = float(p[0]), _vec3(p[1])
        semi, _ = NurbsCurve.create(2, (0.0, 0.0, 0.5, 0.5, 1.0, 1.0),
                                    [(0, 0, -r), (r, 0, -r), (r, 0, 0), (r, 0, r), (0, 0, r)],
                                    (1.0, _HALF_SQRT, 1.0, _HALF_SQRT, 1.0))
        surf = _revolve(semi)
        surf = _Surface(surf.pu, surf.uknots, surf.pv, surf.vknots, surf.points + centre, surf.weights)
        return _tessellate_surface(surf, prec, quality, outward=True)
    if kind == "nurbstorus":
        big, small, centre, normal = float(p[0]), float(p[1]), _vec3(p[2]), _vec3(p[3])
        surf = _revolve(_circle(small, (big, 0.0, 0.0), (0.0, 1.0, 0.0)))
        rot = _rotation_z_to(normal)
        moved = surf.points @ rot.T + centre
        surf = _Surface(surf.pu, surf.uknots, surf.pv, surf.vknots, moved, surf.weights)
        return _tessellate_surface(surf, prec, quality, outward=True)
    if kind == "nurbsinterpolation":
        return _nurbs_interpolation(node, quality)
    if kind == "nurbsrevolution":
        return _tessellate_surface(_revolve(_section_curve(node.section)), prec, quality)
    if kind == "nurbssweeping":
        return _tessellate_surface(_sweep(_section_curve(node.section), _section_curve(node.path)), prec, quality)
    if kind == "nurbsswinging":
        return _tessellate_surface(_swing(_section_curve(node.section), _section_curve(node.path)), prec, quality)
    return None


# ------------------------------------------------------------------------------- tessellate


def _keyword(node: n.Node) -> str:
    """The keyword without a namespace prefix (`3D::nurbscircle` -> `nurbscircle`)."""
    return node.keyword.rsplit("::", 1)[-1].lower()


_BUILDERS: dict[type, Callable[..., MeshData | None]] = {
    n.Sphere: _sphere,
    n.Box: _box,
    n.Cylinder: _cylinder,
    n.Cone: _cone,
    n.Disc: _disc,
    n.Torus: _torus,
    n.Triangle: _triangle,
    n.Polygon: _polygon,
    n.PolyExtrude: _polyextrude,
    n.Text: _text,
    n.BezierCurve: _beziercurve,
    n.InterpolationCurve: _interpolationcurve,
    n.BezierPatch: _bezierpatch,
    n.Nurbs: _nurbs,
    n.NurbsShape: _nurbs_shape,
}

# Fields every object has that do not change its shape.
_NON_GEOMETRY = frozenset(f.name for f in fields(n.Object)) - {"keyword"}


def _geometry_key(node: n.Node) -> tuple:
    """The node's type and geometric fields (nested NURBS curves by their own key)."""
    values: list[object] = [type(node)]
    for f in fields(node):
        if f.name in _NON_GEOMETRY:
            continue
        value = getattr(node, f.name)
        if f.name == "keyword":
            value = _keyword(node)
        elif isinstance(value, n.Node):
            value = _geometry_key(value)
        values.append(value)
    return tuple(values)


class _GeometryKey:
    """Hashes and compares a primitive by its geometry only, carrying the node to build from."""

    __slots__ = ("node", "key", "_hash")

    def __init__(self, node: n.Primitive) -> None:
        self.node = node
        self.key = _geometry_key(node)
        self._hash = hash(self.key)

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _GeometryKey) and self.key == other.key


@functools.lru_cache(maxsize=1 << 17)
def _tessellate_cached(key: _GeometryKey, quality: float) -> MeshData | None:
    node = key.node
    builder = next((_BUILDERS[t] for t in type(node).__mro__ if t in _BUILDERS), None)
    if builder is None:
        return None  # nullobject and anything without a surface
    try:
        return builder(node, quality)
    except (NurbsError, IndexError, TypeError, ValueError):
        # Malformed NURBS data or parameters the builder let through: BOOGA renders nothing
        # ("data of NURBS not setup correctly"); the parse already warned.
        if isinstance(node, (n.Nurbs, n.NurbsShape)):
            return None
        raise


def tessellate(node: n.Primitive, quality: float = 1.0) -> MeshData | None:
    """A triangle mesh of one primitive in its local coordinates, or None when it draws nothing
    (nullobject, empty text, invalid NURBS, zero radius, degenerate outline).

    `quality` scales every segment count (1.0: a sphere is 48 x 24); decomposed primitives also
    follow node.precision as BOOGA does. Results are cached on the geometry (see the module
    docstring); the returned MeshData is shared and read-only.
    """
    if not isinstance(node, n.Primitive):
        raise TypeError(f"tessellate() needs a primitive node, got {type(node).__name__}")
    quality = float(quality)
    if not (quality > 0 and math.isfinite(quality)):
        raise ValueError(f"quality must be a positive number, got {quality!r}")
    return _tessellate_cached(_GeometryKey(node), quality)

