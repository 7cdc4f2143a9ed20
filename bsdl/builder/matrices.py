"""Static BSDL transforms (translate, scale, rotate*, matrix) as 4x4 column-convention tuples.

Used while building, where every object composes its transforms: plain tuples are several times
cheaper than small numpy arrays there and keep the nodes immutable and hashable. The keywords
that make them are built in transforms.py; the animation matrices (grow, turn, shear, tumble),
evaluated per frame, are numpy in bsdl/transforms.py.

BSDL lists transforms in application order (row vectors: p' = p·M1·M2); in the column
convention that is M = M2 @ M1, so each new transform multiplies from the left.
"""

from __future__ import annotations

import math

from ..nodes import IDENTITY, Mat4, Vec3


def matmul(a: Mat4, b: Mat4) -> Mat4:
    """4x4 product a @ b of row-major tuples."""
    return tuple(
        a[r * 4] * b[c] + a[r * 4 + 1] * b[4 + c] + a[r * 4 + 2] * b[8 + c] + a[r * 4 + 3] * b[12 + c]
        for r in range(4)
        for c in range(4)
    )


def then(current: Mat4, new: Mat4) -> Mat4:
    """Compose so that `new` acts after `current` (BSDL source order)."""
    if current == IDENTITY:
        return new
    return matmul(new, current)


def translation(v: Vec3) -> Mat4:
    return (1.0, 0.0, 0.0, v[0], 0.0, 1.0, 0.0, v[1], 0.0, 0.0, 1.0, v[2], 0.0, 0.0, 0.0, 1.0)


def scaling(v: Vec3) -> Mat4:
    return (v[0], 0.0, 0.0, 0.0, 0.0, v[1], 0.0, 0.0, 0.0, 0.0, v[2], 0.0, 0.0, 0.0, 0.0, 1.0)


def rotation(angle_deg: float, axis: Vec3) -> Mat4 | None:
    """Right-handed rotation about `axis` (any length); None for a zero axis."""
    n = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    if n < 1e-12:
        return None
    x, y, z = axis[0] / n, axis[1] / n, axis[2] / n
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    t = 1.0 - c
    return (
        t * x * x + c, t * x * y - s * z, t * x * z + s * y, 0.0,
        t * x * y + s * z, t * y * y + c, t * y * z - s * x, 0.0,
        t * x * z - s * y, t * y * z + s * x, t * z * z + c, 0.0,
        0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip


def rotation_x(angle_deg: float) -> Mat4:
    return rotation(angle_deg, (1.0, 0.0, 0.0))  # type: ignore[return-value]


def rotation_y_booga(angle_deg: float) -> Mat4:
    """BOOGA's rotateY is left-handed (x turns towards +z): rotate(-a, [0,1,0])."""
    return rotation(-angle_deg, (0.0, 1.0, 0.0))  # type: ignore[return-value]


def rotation_z(angle_deg: float) -> Mat4:
    return rotation(angle_deg, (0.0, 0.0, 1.0))  # type: ignore[return-value]


def from_rows(rows: tuple) -> Mat4 | None:
    """`matrix [[..],[..],[..](,[..])]`: rows are the images of x, y, z and the translation
    (row-vector convention); returns the column-convention matrix, None if singular."""
    r0, r1, r2 = rows[0], rows[1], rows[2]
    t = rows[3] if len(rows) == 4 else (0.0, 0.0, 0.0)
    det = (
        r0[0] * (r1[1] * r2[2] - r1[2] * r2[1])
        - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
        + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0])
    )
    if abs(det) < 1e-12:
        return None
    return (
        r0[0], r1[0], r2[0], t[0],
        r0[1], r1[1], r2[1], t[1],
        r0[2], r1[2], r2[2], t[2],
        0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip
