"""NURBS curves with BOOGA's knot conventions, and interpolationcurve (spec §5.5)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsdl.functions import EPSILON
from bsdl.nurbs import OUT_OF_BOUNDS, InterpolationCurve, NurbsCurve, NurbsError, normalize_knots

VECTORS = Path(__file__).parents[3] / "shared" / "animation-vectors.json"


def vector_cases(section: str) -> list[Any]:
    """One pytest param per vector case, or a single skipped param naming the missing file."""
    if not VECTORS.exists():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no test vectors at {VECTORS}"))]
    return [pytest.param(c, id=c["id"]) for c in json.loads(VECTORS.read_text())[section]]


@pytest.mark.parametrize("case", vector_cases("nurbs_cases"))
def test_vector_nurbs(case: dict[str, Any]) -> None:
    curve, warnings = NurbsCurve.from_bsdl(
        case["uknots_bsdl"], case["vectors_bsdl"], case["weights_bsdl"]
    )
    assert warnings == []
    assert list(curve.knots) == case["full_knot_vector_used"]
    for e in case["evaluations"]:
        point, warnings = curve.point(e["u"])
        np.testing.assert_allclose(point, e["point"], rtol=0, atol=1e-14)
        assert warnings == (case["warnings"] or [])


QUARTER = ([1, 0, 0], [1, 1, 0], [0, 1, 0])
HALF = math.sqrt(0.5)


@pytest.mark.parametrize("knots", [[0, 0, 1, 1], [0, 0, 0, 1, 1, 1], [0, 1]])
def test_reduced_full_and_sloppy_knot_styles_agree(knots: list[float]) -> None:
    curve, _ = NurbsCurve.create(2, knots, QUARTER, [1, HALF, 1])
    assert curve.knots == (0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(curve.point(0.5)[0], [HALF, HALF, 0], atol=1e-15)


def test_knot_normalisation_caps_inner_multiplicity() -> None:
    assert normalize_knots(2, [0, 0.5, 0.5, 0.5, 0.5, 1]) == [0, 0, 0.5, 0.5, 1, 1]
    assert normalize_knots(3, [0, 0, 0, 0, 0, 1]) == [0, 0, 0, 1, 1, 1]
    # Knots within eps merge into the first of them.
    assert normalize_knots(1, [0, 3e-6, 0.5, 0.5 + 9e-6, 1, 1 + 4e-6]) == [0, 0.5, 1]
    with pytest.raises(NurbsError):
        normalize_knots(2, [1, 0.5, 0])
    with pytest.raises(NurbsError):
        normalize_knots(2, [0, 0, 0])


@pytest.mark.parametrize(
    ("degree", "knots", "points", "weights"),
    [
        (2, [0, 0.5, 1], QUARTER, [1, 1, 1]),  # 4 normalised knots needed, 5 given
        (2, [0, 1], QUARTER, [1, 1]),  # weights and points differ
        (0, [0, 1], QUARTER, [1, 1, 1]),  # degree must be >= 1
        (1.5, [0, 1], QUARTER, [1, 1, 1]),
    ],
)
def test_unusable_definitions_raise(
    degree: float, knots: list[float], points: Any, weights: list[float]
) -> None:
    with pytest.raises(NurbsError):
        NurbsCurve.create(degree, knots, points, weights)


def test_from_bsdl_checks_the_counts() -> None:
    with pytest.raises(NurbsError):
        NurbsCurve.from_bsdl([2, 0, 1], [4, *QUARTER], [3, 1, 1, 1])
    with pytest.raises(NurbsError):
        NurbsCurve.from_bsdl([2, 0, 1], [3, *QUARTER], [2, 1, 1])


def test_parameter_range_clamps_within_eps_and_rejects_beyond() -> None:
    curve, _ = NurbsCurve.create(2, [0.5, 1], QUARTER, [1, 1, 1])
    assert curve.domain == (0.5, 1.0)
    # The original loops forever just below the first knot; we clamp.
    np.testing.assert_array_equal(curve.point(0.5 - EPSILON / 2)[0], [1, 0, 0])
    np.testing.assert_array_equal(curve.point(1 + EPSILON / 2)[0], [0, 1, 0])
    for u in (0.5 - 2 * EPSILON, 1 + 2 * EPSILON, math.nan):
        point, warnings = curve.point(u)
        np.testing.assert_array_equal(point, [0, 0, 0])
        assert warnings == [OUT_OF_BOUNDS]


def test_non_positive_weight_warns() -> None:
    _, warnings = NurbsCurve.create(2, [0, 1], QUARTER, [1, 0, 1])
    assert warnings


units = st.floats(0, 1)


@given(u=units)
def test_rational_quarter_circle_is_exact(u: float) -> None:
    curve, _ = NurbsCurve.create(2, [0, 1], QUARTER, [1, HALF, 1])
    point, _ = curve.point(u)
    assert np.linalg.norm(point) == pytest.approx(1.0, abs=1e-14)
    assert point[0] >= -1e-15 and point[1] >= -1e-15


points3 = st.tuples(*[st.floats(-10, 10)] * 3)


@given(
    pts=st.lists(points3, min_size=4, max_size=8),
    weights=st.data(),
    u=units,
)
def test_partition_of_unity_and_convex_hull(
    pts: list[tuple[float, float, float]], weights: st.DataObject, u: float
) -> None:
    p, n = 3, len(pts)
    inner = [(i + 1) / (n - p) for i in range(n - p - 1)]
    ws = weights.draw(st.lists(st.floats(0.1, 5), min_size=n, max_size=n))
    curve, _ = NurbsCurve.create(p, [0.0, *inner, 1.0], pts, ws)
    assert sum(curve.basis(curve.span(u), u)) == pytest.approx(1.0)
    point, warnings = curve.point(u)
    assert warnings == []
    arr = np.array(pts)
    assert np.all(point >= arr.min(axis=0) - 1e-9) and np.all(point <= arr.max(axis=0) + 1e-9)


@given(pts=st.lists(points3, min_size=2, max_size=6), u=units)
def test_non_rational_bezier_matches_bernstein(
    pts: list[tuple[float, float, float]], u: float
) -> None:
    p = len(pts) - 1
    curve, _ = NurbsCurve.create(p, [0, 1], pts, [1.0] * len(pts))
    expected = sum(
        math.comb(p, i) * u**i * (1 - u) ** (p - i) * np.array(pt) for i, pt in enumerate(pts)
    )
    np.testing.assert_allclose(curve.point(u)[0], expected, atol=1e-10)
    np.testing.assert_array_equal(curve.point(1.0)[0], pts[-1])  # last span at the last knot
    np.testing.assert_array_equal(curve.point(0.0)[0], pts[0])


# -- interpolationcurve ----------------------------------------------------------------------


def test_interpolation_curve_ends_and_points() -> None:
    pts = [[0, 0, 0], [1, 2, 0], [3, 2, 1], [4, 0, 0]]
    curve, _ = InterpolationCurve.create(0.5, pts)
    np.testing.assert_array_equal(curve.point(-1)[0], pts[0])
    np.testing.assert_array_equal(curve.point(1.5)[0], pts[-1])
    for i, pt in enumerate(pts):
        np.testing.assert_allclose(curve.point(i / 3)[0], pt, atol=1e-12)
    single, _ = InterpolationCurve.create(1, [[1, 2, 3]])
    np.testing.assert_array_equal(single.point(0.5)[0], [1, 2, 3])
    with pytest.raises(NurbsError):
        InterpolationCurve.create(1, [])


@given(u=units, n=st.integers(2, 7))
def test_interpolation_curve_on_evenly_spaced_collinear_points_is_linear(u: float, n: int) -> None:
    # Follows from the Catmull-Rom tangent decision (uniform, one-sided at the ends).
    curve, _ = InterpolationCurve.create(1, [[2 * i, -i, 0] for i in range(n)])
    np.testing.assert_allclose(curve.point(u)[0], [2 * (n - 1) * u, -(n - 1) * u, 0], atol=1e-9)


def test_interpolation_curve_is_smooth_at_the_joins() -> None:
    curve, _ = InterpolationCurve.create(1, [[0, 0, 0], [1, 3, 0], [2, -1, 2], [5, 0, 1]])
    h = 1e-6
    for join in (1 / 3, 2 / 3):
        left = (curve.point(join)[0] - curve.point(join - h)[0]) / h
        right = (curve.point(join + h)[0] - curve.point(join)[0]) / h
        np.testing.assert_allclose(left, right, atol=1e-3)  # h * curvature; a kink is O(1)
