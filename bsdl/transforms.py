"""4x4 float64 transforms for the BOOGA animation kinds, in the column-vector convention.

p' = M @ [x, y, z, 1]. BOOGA itself uses row vectors with post-multiplication (spec §0): its
`M = A·B·C` is our `C @ B @ A`, and its matrix is our transpose (`to_booga`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from bsdl.actions import startframe_order
from bsdl.functions import EPSILON
from bsdl.nurbs import Curve

Matrix = np.ndarray
VecLike = Sequence[float] | np.ndarray


def identity() -> Matrix:
    """The 4x4 identity."""
    return np.eye(4)


def translation(t: VecLike) -> Matrix:
    """T(t): translate by t."""
    M = np.eye(4)
    M[:3, 3] = t
    return M


def scaling(s: VecLike) -> Matrix:
    """S(s): non-uniform scale about the origin."""
    return np.diag([float(s[0]), float(s[1]), float(s[2]), 1.0])


def to_booga(M: Matrix) -> Matrix:
    """The same transform in BOOGA's row-vector form (translation in the last row)."""
    return np.ascontiguousarray(np.asarray(M, dtype=float).T)


def from_booga(M_row: Matrix) -> Matrix:
    """A BOOGA row-vector matrix in our column-vector form."""
    return np.ascontiguousarray(np.asarray(M_row, dtype=float).T)


def transform_point(M: Matrix, p: VecLike) -> np.ndarray:
    """M applied to the point p."""
    return (M @ np.array([p[0], p[1], p[2], 1.0], dtype=float))[:3]


def matrices_equal(a: Matrix, b: Matrix) -> bool:
    """BOOGA's doTransform test: all 12 affine entries within eps (Q19: use only as a hint)."""
    return bool(np.all(np.abs(np.asarray(a)[:3, :] - np.asarray(b)[:3, :]) < EPSILON))


def bounds_center(bmin: VecLike, bmax: VecLike) -> np.ndarray:
    """Default centre 0.5*(bbmin + bbmax) (§4.4); an empty box (+max, -max) gives (0,0,0)."""
    return 0.5 * (np.asarray(bmin, dtype=float) + np.asarray(bmax, dtype=float))


def matmul(A: Matrix, B: Matrix) -> Matrix:
    """A @ B summed left to right over k with no fused multiply-add, so results are reproducible."""
    return A[:, 0, None] * B[0] + A[:, 1, None] * B[1] + A[:, 2, None] * B[2] + A[:, 3, None] * B[3]


def _vec(v: VecLike) -> np.ndarray:
    return np.array([float(v[0]), float(v[1]), float(v[2])])


@dataclass(frozen=True, slots=True, eq=False)
class ActionTransform:
    """One action's transform as BOOGA's sequence of elementary steps, with its warnings.

    Keeping the steps (not only their product) lets `compose_actions` accumulate exactly like BOOGA.
    """

    steps: tuple[Matrix, ...]
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for m in self.steps:
            m.setflags(write=False)

    @property
    def matrix(self) -> Matrix:
        """The action's own 4x4 matrix (column form)."""
        return compose(self.steps)


def sincos(angle: float, *, snap: bool = False) -> tuple[float, float]:
    """(sin, cos) of angle; `snap` reproduces BOOGA's snapping near multiples of 90 degrees (Q4)."""
    s, c = math.sin(angle), math.cos(angle)
    if snap:  # this exact order: the cos tests first, then the sin tests
        if c > 1 - EPSILON:
            c, s = 1.0, 0.0
        elif c < -1 + EPSILON:
            c, s = -1.0, 0.0
        if s > 1 - EPSILON:
            c, s = 0.0, 1.0
        elif s < -1 + EPSILON:
            c, s = 0.0, -1.0
    return s, c


def _length(v: VecLike) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _cross(a: VecLike, b: VecLike) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def normalized(v: VecLike) -> tuple[np.ndarray, list[str]]:
    """BOOGA normalisation: v * (1/|v|), or the zero vector with a warning when |v| < eps."""
    n = _length(v)
    if n < EPSILON:
        return np.zeros(3), ["normalize: zero-length vector"]
    inv = 1 / n  # multiply by the reciprocal, as BOOGA does, for identical rounding
    return np.array([v[0] * inv, v[1] * inv, v[2] * inv], dtype=float), []


def rotation(
    axis: VecLike, angle: float, *, snap: bool = False, compat_booga: bool = False
) -> tuple[Matrix, list[str]]:
    """R(axis, angle in radians), right-handed; zero axis: identity, or cos*I with compat (Q17)."""
    n, warnings = normalized(axis)
    if warnings and not compat_booga:
        return np.eye(4), ["rotation: zero axis, no rotation"]
    s, c = sincos(angle, snap=snap)
    n1, n2, n3 = n
    t = 1 - c
    # BOOGA's row-vector matrix exactly as written in spec §0 (with n = 0 it is c*I, Q17).
    R_row = np.array(
        [
            [n1 * n1 + (1 - n1 * n1) * c, n1 * n2 * t + n3 * s, n1 * n3 * t - n2 * s, 0.0],
            [n1 * n2 * t - n3 * s, n2 * n2 + (1 - n2 * n2) * c, n2 * n3 * t + n1 * s, 0.0],
            [n1 * n3 * t + n2 * s, n2 * n3 * t - n1 * s, n3 * n3 + (1 - n3 * n3) * c, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    return R_row.T.copy(), warnings


def grow(scalefactor: VecLike, ticks: float, center: VecLike) -> ActionTransform:
    """Grow (§5.1): scale by 1 + (s - 1)*k per component about the centre."""
    c = _vec(center)
    s = [1 + (float(scalefactor[i]) - 1) * ticks for i in range(3)]
    return ActionTransform((translation(-c), scaling(s), translation(c)))


def move(direction: VecLike, ticks: float) -> ActionTransform:
    """Move (§5.2): translate by d*k."""
    return ActionTransform((translation([float(direction[i]) * ticks for i in range(3)]),))


def turn(
    alpha_degrees: float,
    axis: VecLike,
    ticks: float,
    center: VecLike,
    *,
    compat_booga: bool = False,
) -> ActionTransform:
    """Turn (§5.3): rotate by alpha*k degrees about the axis through the centre."""
    c = _vec(center)
    angle = ((alpha_degrees * ticks) * math.pi) / 180  # the original's evaluation order
    R, warnings = rotation(axis, angle, snap=compat_booga, compat_booga=compat_booga)
    return ActionTransform((translation(-c), R, translation(c)), tuple(warnings))


def shear(
    shearfactor: VecLike,
    axis: VecLike,
    ticks: float,
    center: VecLike,
    *,
    compat_booga: bool = False,
) -> ActionTransform:
    """Shear (§5.4): x += shx*k*z', y += shy*k*z' in a frame whose z' is the axis, about the centre.

    Default: alpha = angle(axis, z), the thesis intent; compat: the code's alpha = pi/2 (Q3).
    """
    warnings: list[str] = []
    c = _vec(center)
    a = _vec(axis)
    if _length(a) < EPSILON:
        warnings.append("shear: zero axis, using the -z normal as BOOGA does")
    w = [a[1], -a[0], 0.0]  # axis x (0,0,1)
    wlen = _length(w)
    if wlen < EPSILON:
        w, alpha = [1.0, 0.0, 0.0], (0.0 if a[2] > 0 else math.pi)
    elif compat_booga:
        alpha = math.acos(w[2] / wlen)  # always pi/2: w_z is 0 (Q3)
    else:
        alpha = math.acos(min(1.0, max(-1.0, a[2] / _length(a))))
    SH = np.eye(4)
    SH[0, 2] = float(shearfactor[0]) * ticks
    SH[1, 2] = float(shearfactor[1]) * ticks
    R_to, _ = rotation(w, alpha, snap=compat_booga, compat_booga=compat_booga)
    R_back, _ = rotation(w, -alpha, snap=compat_booga, compat_booga=compat_booga)
    # BOOGA: T(-c)·R(w,a)·SH·R(w,-a)·T(c), applied in that order.
    steps = (translation(-c), R_to, SH, R_back, translation(c))
    return ActionTransform(steps, tuple(warnings))


def _perpendicular(x: np.ndarray) -> np.ndarray:
    # Any axis perpendicular to x: cross with the coordinate axis least aligned with it.
    e = np.zeros(3)
    e[int(np.argmin(np.abs(x)))] = 1.0
    return _cross(x, e)


def tumble(
    u: float,
    path: Curve,
    center: Curve | None = None,
    direction: Curve | None = None,
    *,
    compat_booga: bool = False,
) -> ActionTransform:
    """Tumble (§5.5) at u: turn D(0)-C(0) onto D(u)-C(u) about C(u), then move by P(u)-P(0).

    Default follows Q5's recommendation for the antiparallel case; compat reproduces the code.
    """
    warnings: list[str] = []

    def at(curve: Curve, v: float) -> np.ndarray:
        p, ws = curve.point(v)
        warnings.extend(ws)
        return p

    steps: list[Matrix] = []
    u_move = u
    if center is not None and direction is not None and type(center) is type(direction):
        v = at(center, u)
        x, wx = normalized(at(direction, 0.0) - at(center, 0.0))
        y, wy = normalized(at(direction, u) - v)
        if wx or wy:
            warnings.append("tumble: zero direction vector, no rotation")
        else:
            w = _cross(x, y)
            if _length(w) < EPSILON:
                if np.all(np.abs(x - y) < EPSILON):
                    w, alpha = np.array([1.0, 0.0, 0.0]), 0.0
                else:  # antiparallel: take the axis from a slightly earlier u (Q5)
                    u_back = max(u - 2 * EPSILON, 0.0)
                    y_back, _ = normalized(at(direction, u_back) - at(center, u_back))
                    w, alpha = _cross(x, y_back), math.pi
                    if compat_booga:
                        u_move = u_back  # the code also moves along the path from u_back
                    elif _length(w) < EPSILON:
                        w = _perpendicular(x)  # still degenerate: half-turn about any normal
            else:
                alpha = math.acos(min(1.0, max(-1.0, x[0] * y[0] + x[1] * y[1] + x[2] * y[2])))
            R, ws = rotation(w, alpha, snap=compat_booga, compat_booga=compat_booga)
            warnings.extend(ws)
            steps += [translation(-v), R, translation(v)]
    elif center is not None or direction is not None:
        warnings.append(
            "tumble: tumblecenter and tumbledirection need each other and the same curve type;"
            " orientation dropped"
        )
    steps.append(translation(at(path, u_move) - at(path, 0.0)))
    return ActionTransform(tuple(steps), tuple(dict.fromkeys(warnings)))


def compose(steps: Iterable[Matrix]) -> Matrix:
    """Compose in application order (first acts first): BOOGA's M1·M2·…·Mn, i.e. Mn @ … @ M1."""
    M = np.eye(4)
    for X in steps:
        M = matmul(X, M)  # BOOGA's post-multiplication M <- M·X, one step at a time
    return M


def compose_actions(actions: Iterable[tuple[float, ActionTransform | Matrix]]) -> Matrix:
    """Compose one animation object's (startframe, transform) pairs in startframe order.

    Ties keep their input order. The elementary steps of all actions are applied one by one, as
    BOOGA accumulates them, which makes the result bit-for-bit equal to the original.
    """
    ordered = startframe_order(actions, lambda a: a[0])
    return compose(
        step for _, t in ordered for step in (t.steps if isinstance(t, ActionTransform) else (t,))
    )
