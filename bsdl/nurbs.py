"""Curves for tumble: BOOGA NURBS curves (Bächler's library) and `interpolationcurve` (spec §5.5).

Both expose `point(u) -> (xyz, warnings)`; neither applies a curve transform (BOOGA ignores them).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from bsdl.functions import EPSILON

Vec3 = tuple[float, float, float]

OUT_OF_BOUNDS = "nurbs: value out of bounds"


class NurbsError(ValueError):
    """A NURBS curve definition that cannot be evaluated (bad degree, counts or knots)."""


class Curve(Protocol):
    """What tumble needs from a curve: a point and the warnings its evaluation produced."""

    def point(self, u: float) -> tuple[np.ndarray, list[str]]: ...


def _vec3(p: Sequence[float]) -> Vec3:
    if len(p) != 3:
        raise NurbsError(f"expected a 3D point, got {list(p)!r}")
    return (float(p[0]), float(p[1]), float(p[2]))


def normalize_knots(degree: int, knots: Sequence[float]) -> list[float]:
    """BOOGA knot normalisation: merge within eps; end multiplicity exactly p, inner at most p."""
    groups: list[list[float]] = []  # [value, multiplicity]
    for k in map(float, knots):
        if groups and abs(k - groups[-1][0]) < EPSILON:  # `equal`: merge into the first value
            groups[-1][1] += 1
        elif groups and k < groups[-1][0]:
            raise NurbsError(f"knots must be non-decreasing, {k:g} follows {groups[-1][0]:g}")
        else:
            groups.append([k, 1])
    if len(groups) < 2:
        raise NurbsError("a knot vector needs at least two distinct knots")
    stored: list[float] = []
    for i, (value, mult) in enumerate(groups):
        end = i == 0 or i == len(groups) - 1
        stored.extend([value] * (degree if end else min(int(mult), degree)))
    return stored


@dataclass(frozen=True, slots=True)
class NurbsCurve:
    """A rational B-spline curve; `knots` is the full clamped vector U (length n + p + 1)."""

    degree: int
    knots: tuple[float, ...]
    points: tuple[Vec3, ...]
    weights: tuple[float, ...]

    @classmethod
    def create(
        cls,
        degree: float,
        knots: Sequence[float],
        points: Sequence[Sequence[float]],
        weights: Sequence[float],
    ) -> tuple[NurbsCurve, list[str]]:
        """Build from degree, knots, points and weights; raise NurbsError if unusable."""
        warnings: list[str] = []
        if not float(degree).is_integer() or degree < 1:
            raise NurbsError(f"NURBS degree must be a positive integer, got {degree!r}")
        p = int(degree)
        pts = tuple(_vec3(q) for q in points)
        ws = tuple(float(w) for w in weights)
        n = len(pts)
        if len(ws) != n:
            raise NurbsError(f"{len(ws)} weights for {n} control points")
        stored = normalize_knots(p, knots)
        if len(stored) != p + n - 1:
            # BOOGA only warns here and then reads past its arrays; we refuse instead.
            raise NurbsError(
                f"wrong number of knots and points: {len(stored)} normalised knots, "
                f"expected degree + points - 1 = {p + n - 1}"
            )
        if any(not w > 0 for w in ws):
            warnings.append("nurbs: non-positive weight; the curve may be undefined there")
        full = (stored[0], *stored, stored[-1])
        return cls(p, full, pts, ws), warnings

    @classmethod
    def from_bsdl(
        cls,
        uknots: Sequence[float],
        vectors: Sequence[float | Sequence[float]],
        weights: Sequence[float],
    ) -> tuple[NurbsCurve, list[str]]:
        """Build from the BSDL lists `uknots(p, k...)`, `vectors(n, P...)`, `weights(n, w...)`."""
        if not uknots or not vectors or not weights:
            raise NurbsError("uknots, vectors and weights are all required")
        n_p, n_w = vectors[0], weights[0]
        if not isinstance(n_p, (int, float)) or n_p != len(vectors) - 1:
            raise NurbsError(f"vectors: count {n_p!r} does not match {len(vectors) - 1} points")
        if not isinstance(n_w, (int, float)) or n_w != len(weights) - 1:
            raise NurbsError(f"weights: count {n_w!r} does not match {len(weights) - 1} weights")
        points = [v for v in vectors[1:] if not isinstance(v, (int, float))]
        if len(points) != len(vectors) - 1:
            raise NurbsError("vectors: expected 3D points after the count")
        return cls.create(uknots[0], uknots[1:], points, weights[1:])

    @property
    def domain(self) -> tuple[float, float]:
        """The parameter range [k_first, k_last]."""
        return self.knots[0], self.knots[-1]

    def span(self, u: float) -> int:
        """Knot span s with U[s] <= u < U[s+1]; u at the last knot uses the last span."""
        n, p, U = len(self.points), self.degree, self.knots
        return min(max(bisect_right(U, u) - 1, p), n - 1)

    def basis(self, s: int, u: float) -> list[float]:
        """The p + 1 non-zero basis functions N_{s-p..s,p}(u) (The NURBS Book A2.2)."""
        p, U = self.degree, self.knots
        N = [1.0] + [0.0] * p
        left = [0.0] * (p + 1)
        right = [0.0] * (p + 1)
        for j in range(1, p + 1):
            left[j] = u - U[s + 1 - j]
            right[j] = U[s + j] - u
            saved = 0.0
            for r in range(j):
                temp = N[r] / (right[r + 1] + left[j - r])
                N[r] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            N[j] = saved
        return N

    def point(self, u: float) -> tuple[np.ndarray, list[str]]:
        """C(u) by homogeneous Cox-de Boor (A4.1); (0,0,0) and a warning when u is out of range."""
        lo, hi = self.domain
        u = float(u)
        if not (lo - EPSILON <= u <= hi + EPSILON):
            return np.zeros(3), [OUT_OF_BOUNDS]
        # The original loops forever for u in [lo - eps, lo); clamp both ends instead.
        u = min(max(u, lo), hi)
        s = self.span(u)
        N = self.basis(s, u)
        cx = cy = cz = cw = 0.0
        for j, nj in enumerate(N):
            (x, y, z), w = self.points[s - self.degree + j], self.weights[s - self.degree + j]
            cx += nj * (w * x)
            cy += nj * (w * y)
            cz += nj * (w * z)
            cw += nj * w
        if cw == 0:
            return np.zeros(3), ["nurbs: zero weight sum"]
        return np.array([cx / cw, cy / cw, cz / cw]), []


@dataclass(frozen=True, slots=True)
class InterpolationCurve:
    """`interpolationcurve (r, P0..P_{N-1})`: piecewise cubic Bezier through the points.

    Decision (spec §8 leaves it open): segment tangents are uniform Catmull-Rom,
    m_i = (P_{i+1} - P_{i-1}) / 2, with one-sided m_0 = P_1 - P_0 and m_last = P_last - P_{last-1};
    the Bezier inner points are P_i + m_i / 3 and P_{i+1} - m_{i+1} / 3. The radius is display only.
    """

    radius: float
    points: tuple[Vec3, ...]

    @classmethod
    def create(
        cls, radius: float, points: Sequence[Sequence[float]]
    ) -> tuple[InterpolationCurve, list[str]]:
        """Build from the BSDL arguments; raise NurbsError without points."""
        pts = tuple(_vec3(q) for q in points)
        if not pts:
            raise NurbsError("interpolationcurve needs at least one point")
        return cls(float(radius), pts), []

    def _tangent(self, i: int) -> np.ndarray:
        P, last = self.points, len(self.points) - 1
        if i == 0:
            return np.subtract(P[1], P[0])
        if i == last:
            return np.subtract(P[last], P[last - 1])
        return np.subtract(P[i + 1], P[i - 1]) / 2

    def point(self, u: float) -> tuple[np.ndarray, list[str]]:
        """Point at u in [0, 1]; P0 below, the last point above (spec §5.5)."""
        P, segments = self.points, len(self.points) - 1
        u = float(u)
        if math.isnan(u):
            return np.zeros(3), ["interpolationcurve: parameter is NaN"]
        if u < 0 or segments == 0:
            return np.array(P[0]), []
        x = segments * u
        i = math.trunc(x) if u <= 1 else segments
        if i >= segments:  # u >= 1, including the end of the last segment
            return np.array(P[-1]), []
        t = x - i
        b0, b3 = np.array(P[i]), np.array(P[i + 1])
        b1 = b0 + self._tangent(i) / 3
        b2 = b3 - self._tangent(i + 1) / 3
        s = 1 - t
        return s * s * s * b0 + 3 * s * s * t * b1 + 3 * s * t * t * b2 + t * t * t * b3, []
