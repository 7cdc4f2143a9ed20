"""Vector, polygon and matrix helpers of the building system, written in BOOGA's operation order.

The building code's results are compared bit for bit with the original, so every helper here
evaluates its formula exactly as `framework/base` (Vector3D, Geometry2D/3D, TransMatrix3D) does:
left to right, `v / s` as `v * (1/s)`, tolerances `EPS` (BOOGA's EPSILON) and `EPS2`.
Vectors are plain tuples of floats; matrices are 4x3 row-vector lists `[[m00,m01,m02], ...,
[m30,m31,m32]]` (p' = p * M, translation in the last row) as in BOOGA.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..functions import EPSILON
from ..nodes import Mat4
from ..transforms import sincos  # BOOGA's rotations snap sin/cos near multiples of 90°

Vec = tuple[float, float, float]
Loop = list[Vec]
Matrix = list[list[float]]  # 4 rows of 3: BOOGA's TransMatrix3D

EPS = EPSILON  # BOOGA's EPSILON, 1e-5, as in the animation maths
EPS2 = EPS * EPS
HOLE_EPS = 0.001
ZERO: Vec = (0.0, 0.0, 0.0)

OUTSIDE, INSIDE, ON_BOUND, CROSSING = 0, 1, 2, 3


class SpikeError(ArithmeticError):
    """BOOGA's fatal `[Vector3D::operator/] division by zero!` (an offset across a 180° spike)."""


# ------------------------------------------------------------------------------------ vectors


def add(a: Vec, b: Vec) -> Vec:
    """a + b"""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    """a - b"""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul(a: Vec, s: float) -> Vec:
    """a * s"""
    return (a[0] * s, a[1] * s, a[2] * s)


def div(a: Vec, s: float) -> Vec:
    """`a / s` as BOOGA computes it: `a * (1/s)`; a divisor below EPS is its fatal error."""
    if abs(s) < EPS:
        raise SpikeError("[Vector3D::operator/] division by zero")
    return mul(a, 1 / s)


def neg(a: Vec) -> Vec:
    """-a"""
    return (-a[0], -a[1], -a[2])


def dot(a: Vec, b: Vec) -> float:
    """a · b"""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    """a × b"""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(v: Vec) -> float:
    """|v|"""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


Warn = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def unit(v: Vec, warn: Warn = _quiet) -> Vec:
    """BOOGA's `normalized()`: zero (with its warning) for a vector shorter than EPS."""
    n = length(v)
    if n < EPS:
        warn("[Vector3D::normalized] length is zero")
        return ZERO
    return mul(v, 1 / n)


def normalize(v: Vec) -> Vec:
    """BOOGA's in-place `normalize()`: a too short vector stays as it is, silently."""
    n = length(v)
    return v if n < EPS else mul(v, 1 / n)


def equal(a: float, b: float) -> bool:
    """BOOGA's `equal`: |a - b| < EPS."""
    return abs(a - b) < EPS


def veq(a: Sequence[float], b: Sequence[float]) -> bool:
    """BOOGA's vector `==`: every component within EPS."""
    # Unrolled: this is the innermost test of roofplane's segment graph.
    if abs(a[0] - b[0]) >= EPS or abs(a[1] - b[1]) >= EPS:
        return False
    return len(a) < 3 or abs(a[2] - b[2]) < EPS



# ----------------------------------------------------------------------------------- polygons


def normal(P: Sequence[Vec]) -> Vec:
    """Geometry3D::normal: the unit normal of a vertex loop about its centroid; (0,0,1) if flat."""
    n = len(P)
    if n <= 2:
        return (0.0, 0.0, 1.0)
    m = ZERO
    for p in P:
        m = add(m, p)
    m = mul(m, 1 / n)
    N = ZERO
    for i in range(n):
        N = add(N, cross(sub(P[i], m), sub(P[(i + 1) % n], m)))
    if length(N) > 0:
        return unit(N)
    return (0.0, 0.0, 1.0)


def area(P: Sequence[Vec]) -> float:
    """Unsigned area of a planar loop (Geometry3D::area)."""
    n = len(P)
    if n <= 2:
        return 0.0
    s = ZERO
    for i in range(n):
        s = add(s, cross(P[i], sub(P[(i + 1) % n], P[i])))
    return abs(0.5 * length(s))




def remove_collinear(P: Sequence[Vec]) -> Loop:
    """Geometry3D::removeCollinear: drop duplicates, collinear points and spikes, restarting the
    scan after every deletion (which is what rotates the start vertex of top polygons)."""
    out = list(P)
    i = 0
    while i < len(out) and len(out) > 0:
        n = len(out)
        a, b, c = out[(i - 1) % n], out[i], out[(i + 1) % n]
        bx, by, bz = b[0], b[1], b[2]
        # The triangle's area |(c - b) x (a - b)| / 2, written out: every roof face passes here.
        ux, uy, uz = c[0] - bx, c[1] - by, c[2] - bz
        vx, vy, vz = a[0] - bx, a[1] - by, a[2] - bz
        x, y, z = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        if math.sqrt(x * x + y * y + z * z) / 2 <= EPS2:
            del out[i]
            i = 0
            continue
        i += 1
    return out


def reverse(P: Sequence[Vec]) -> Loop:
    """Geometry3D::changeOrientation: the loop in reverse order."""
    return list(reversed(P))



def bezier(b0: Vec, b1: Vec, b2: Vec, b3: Vec, t: float) -> Vec:
    """The cubic Bézier point at t, terms summed left to right."""
    u = 1 - t
    r = ZERO
    terms = (mul(mul(mul(b0, u), u), u), mul(mul(mul(mul(b1, 3), t), u), u),
             mul(mul(mul(mul(b2, 3), t), t), u), mul(mul(mul(b3, t), t), t))
    for term in terms:
        r = add(r, term)
    return r


def bilinear(u00: Vec, u10: Vec, u01: Vec, u11: Vec, u: float, v: float) -> Vec:
    """Bilinear interpolation of four corners at (u, v)."""
    a = add(u00, mul(sub(u10, u00), u))
    b = add(u01, mul(sub(u11, u01), u))
    return add(a, mul(sub(b, a), v))


def offset(delta: float, P: Sequence[Vec]) -> Loop:
    """Geometry3D::computeLayerXYPlane: every vertex moved to the miter point of its two edges
    shifted by `delta` to their right (outwards for a counter-clockwise loop); z is kept."""
    if abs(delta) < EPS:
        return list(P)
    n = len(P)
    out: Loop = []
    for i in range(n):
        p = P[i]
        a = _edge(P, i, -1)
        b = _edge(P, i, +1)
        a = normalize(a)
        b = normalize(b)
        c = mul((a[1], -a[0], 0.0), delta)
        d = mul((b[1], -b[0], 0.0), delta)
        if equal(b[0], -a[0]):
            q = add(add(p, d), div(mul(b, c[1] - d[1]), b[1] + a[1]))
        else:
            q = add(add(p, d), div(mul(b, c[0] - d[0]), b[0] + a[0]))
        out.append(q)
    return out


def _edge(P: Sequence[Vec], i: int, step: int) -> Vec:
    """The nearest edge before (step -1) or after (+1) vertex i with a horizontal length ≥ EPS
    (or the one reached when the search comes back to i), with z set to 0."""
    n = len(P)
    j = (i - 1) % n if step < 0 else i
    while True:
        e = sub(P[(j + 1) % n], P[j])
        if length((e[0], e[1], 0.0)) >= EPS:
            break
        j = (j + step) % n
        if j == i:
            e = sub(P[(j + 1) % n], P[j])
            break
    return (e[0], e[1], 0.0)


def ledge(delta: float, P: Sequence[Vec]) -> Loop:
    """Roof::computeLedge / BottomBorder::computeLedge."""
    return remove_collinear(offset(delta, P))


# ------------------------------------------------------------------------------- containment


def point_in_polygon(p: Sequence[float], P: Sequence[Sequence[float]]) -> int:
    """Geometry2D::pointInPolygon (x, y only): OUTSIDE, INSIDE or ON_BOUND."""
    result = OUTSIDE
    n = len(P)
    px, py = p[0], p[1]
    for i in range(n):
        a, b = P[i], P[(i + 1) % n]
        ay, by = a[1], b[1]
        # Geometry2D::area(a, b, p), the signed triangle area, written out: roofplane tests every face so.
        A = ((b[0] - a[0]) * (py - by) - (by - ay) * (px - b[0])) / 2
        if (by < py <= ay and A > 0) or (ay < py <= by and A < 0):
            result = INSIDE if result == OUTSIDE else OUTSIDE
        elif abs(A) < EPS2 and min(ay, by) <= py <= max(ay, by):
            return ON_BOUND
    return result


def polygon_in_polygon(A: Sequence[Sequence[float]], B: Sequence[Sequence[float]]) -> int:
    """Geometry2D::polygonInPolygon: INSIDE iff no vertex of A is outside B and no vertex of B
    strictly inside A."""
    a_in, a_out = _count(A, B)
    if a_in is None:
        return CROSSING
    b_in, b_out = _count(B, A)
    if b_in is None:
        return CROSSING
    return INSIDE if a_out == 0 and b_in == 0 else OUTSIDE


def _count(points: Sequence[Sequence[float]], loop: Sequence[Sequence[float]]) -> tuple[int | None, int]:
    """(inside, outside) counts of points against a loop; (None, 0) once both are positive."""
    inside = outside = 0
    # A point above or below all of the loop is OUTSIDE without arithmetic: every edge test of
    # point_in_polygon is then a false comparison (min/max skip NaN unless it comes first, and
    # a NaN bound skips nothing).
    lo = min((q[1] for q in loop), default=math.nan)
    hi = max((q[1] for q in loop), default=math.nan)
    for p in points:
        r = OUTSIDE if p[1] < lo or p[1] > hi else point_in_polygon(p, loop)
        if r == OUTSIDE:
            outside += 1
        elif r == INSIDE:
            inside += 1
        if inside and outside:
            return None, 0
    return inside, outside


# ----------------------------------------------------------------------------------- matrices


def identity() -> Matrix:
    """The identity transform."""
    return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]


def translation(v: Sequence[float]) -> Matrix:
    """T(v)."""
    return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [v[0], v[1], v[2]]]


def _rotate(m: Matrix, alpha: float, i: int, j: int) -> None:
    """TransMatrix3D::rotateX/rotateZ in place: columns i, j turned by alpha (m := m * R)."""
    s, c = sincos(alpha, snap=True)
    for row in m:
        xi = row[i]
        row[i] = xi * c - row[j] * s
        row[j] = xi * s + row[j] * c


def rotate_x(m: Matrix, alpha: float) -> None:
    """m := m * Rx(alpha) (y turns toward z)."""
    _rotate(m, alpha, 1, 2)


def rotate_z(m: Matrix, alpha: float) -> None:
    """m := m * Rz(alpha) (x turns toward y)."""
    _rotate(m, alpha, 0, 1)


def translate(m: Matrix, v: Sequence[float]) -> None:
    """TransMatrix3D::translate in place (m := m * T(v))."""
    m[3][0] += v[0]
    m[3][1] += v[1]
    m[3][2] += v[2]


def multiply(a: Matrix, b: Matrix) -> Matrix:
    """TransMatrix3D::operator*: a then b (row vectors)."""
    out = [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)] for i in range(3)]
    out.append([a[3][0] * b[0][j] + a[3][1] * b[1][j] + a[3][2] * b[2][j] + b[3][j] for j in range(3)])
    return out


def invert(m: Matrix) -> Matrix | None:
    """TransMatrix3D::invert (block inverse of an affine matrix); None if singular."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22), (m30, m31, m32) = m
    t00 = m11 * m22 - m12 * m21
    t10 = m10 * m22 - m12 * m20
    t20 = m10 * m21 - m11 * m20
    t01 = m01 * m22 - m02 * m21
    t11 = m00 * m22 - m02 * m20
    t21 = m00 * m21 - m01 * m20
    t02 = m01 * m12 - m02 * m11
    t12 = m00 * m12 - m02 * m10
    t22 = m00 * m11 - m01 * m10
    det = m00 * t00 - m01 * t10 + m02 * t20
    if abs(det) < EPS2:
        return None
    det = 1 / det
    t00 *= det
    t02 *= det
    t11 *= det
    t20 *= det
    t22 *= det
    det = -det
    t01 *= det
    t10 *= det
    t12 *= det
    t21 *= det
    return [[t00, t01, t02], [t10, t11, t12], [t20, t21, t22],
            [-(t00 * m30 + t10 * m31 + t20 * m32), -(t01 * m30 + t11 * m31 + t21 * m32),
             -(t02 * m30 + t12 * m31 + t22 * m32)]]


def transform_point(p: Sequence[float], m: Matrix) -> Vec:
    """p * M (Vector3D * TransMatrix3D)."""
    return (p[0] * m[0][0] + p[1] * m[1][0] + p[2] * m[2][0] + m[3][0],
            p[0] * m[0][1] + p[1] * m[1][1] + p[2] * m[2][1] + m[3][1],
            p[0] * m[0][2] + p[1] * m[1][2] + p[2] * m[2][2] + m[3][2])


def front_frame(v0: Vec, v1: Vec) -> Matrix:
    """F(v0, v1) = Rx(π/2) · Rz(atan2(a_y, a_x)) · T(v0), a = v1 − v0: x along the edge, y up,
    +z to the right of the edge (outwards for a counter-clockwise footprint)."""
    a = sub(v1, v0)
    m = identity()
    rotate_x(m, math.pi / 2)
    rotate_z(m, math.atan2(a[1], a[0]))
    translate(m, v0)
    return m


def to_mat4(m: Matrix) -> Mat4:
    """A BOOGA row-vector matrix as a node's `transform` (column-vector convention, 16 floats)."""
    return (m[0][0], m[1][0], m[2][0], m[3][0],
            m[0][1], m[1][1], m[2][1], m[3][1],
            m[0][2], m[1][2], m[2][2], m[3][2],
            0.0, 0.0, 0.0, 1.0)


def from_mat4(t: Mat4) -> Matrix:
    """A node's `transform` as a BOOGA row-vector matrix (its affine part)."""
    return [[t[0], t[4], t[8]], [t[1], t[5], t[9]], [t[2], t[6], t[10]], [t[3], t[7], t[11]]]
