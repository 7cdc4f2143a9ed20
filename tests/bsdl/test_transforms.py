"""Per-kind animation matrices and their composition (spec §0, §4.2, §5.1-§5.5)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from bsdl import transforms as tr
from bsdl.actions import ActionTiming, compute_ticks, tumble_parameter, validate_timing
from bsdl.functions import EPSILON, ModellingFunction, validate_function
from bsdl.nurbs import InterpolationCurve, NurbsCurve

VECTORS = Path(__file__).parents[3] / "shared" / "animation-vectors.json"


def vector_cases(section: str) -> list[Any]:
    """One pytest param per vector case, or a single skipped param naming the missing file."""
    if not VECTORS.exists():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no test vectors at {VECTORS}"))]
    return [pytest.param(c, id=c["id"]) for c in json.loads(VECTORS.read_text())[section]]


def action_transform(
    kind: str, a: dict[str, Any], ticks: float, center: Any, compat: bool
) -> tr.ActionTransform:
    if kind == "grow":
        return tr.grow(a["scalefactor"], ticks, center)
    if kind == "move":
        return tr.move(a["direction"], ticks)
    if kind == "turn":
        return tr.turn(a["alpha_degrees"], a["axis"], ticks, center, compat_booga=compat)
    return tr.shear(a["shearfactor"], a["axis"], ticks, center, compat_booga=compat)


@pytest.mark.parametrize("compat", [True, False], ids=["compat", "default"])
@pytest.mark.parametrize("case", vector_cases("matrix_cases"))
def test_vector_matrices(case: dict[str, Any], compat: bool) -> None:
    parts = []
    for a in case["actions"]:
        fn, _ = validate_function(a["function"], a["start"], a["end"], a["step"])
        timing, _ = validate_timing(a["startframe"], a["endframe"], a["times"], a["wait"])
        ticks = compute_ticks(fn, timing, case["frame"])
        assert ticks == a["ticks"]
        center = a.get("center")
        if center == "bounding-box center":
            center = tr.bounds_center(*case["child_bounds"])
        parts.append((timing.startframe, action_transform(case["kind"], a, ticks, center, compat)))
    M = tr.compose_actions(parts)
    if compat:  # the code's numerics, reproduced bit for bit
        np.testing.assert_array_equal(M, case["matrix_column_vector"])
        np.testing.assert_array_equal(tr.to_booga(M), case["matrix_booga_row_vector"])
    else:
        expected = case.get("matrix_column_vector_thesis_intent", case["matrix_column_vector"])
        np.testing.assert_allclose(M, expected, rtol=0, atol=1e-12)


def tumble_curves(ni: dict[str, Any]) -> list[NurbsCurve]:
    p, *knots = ni["uknots_bsdl"]
    curves = []
    for name in ("path", "center", "direction"):
        curve, warnings = NurbsCurve.create(p, knots, ni[name], ni["weights"])
        assert warnings == []
        curves.append(curve)
    return curves


@pytest.mark.parametrize("compat", [True, False], ids=["compat", "default"])
@pytest.mark.parametrize("case", vector_cases("tumble_cases"))
def test_vector_tumble(case: dict[str, Any], compat: bool) -> None:
    a = case["action"]
    fn, _ = validate_function(a["function"], a["start"], a["end"], a["step"])
    timing, _ = validate_timing(a["startframe"], a["endframe"])
    u = tumble_parameter(fn, timing, case["frame"])
    assert u == case["u"]
    t = tr.tumble(u, *tumble_curves(case["nurbs_input"]), compat_booga=compat)
    assert t.warnings == ()
    if compat:
        np.testing.assert_array_equal(t.matrix, case["matrix_column_vector"])
        np.testing.assert_array_equal(tr.to_booga(t.matrix), case["matrix_booga_row_vector"])
    else:
        expected = case.get("matrix_column_vector_thesis_intent", case["matrix_column_vector"])
        np.testing.assert_allclose(t.matrix, expected, rtol=0, atol=1e-12)


# -- elementary matrices ---------------------------------------------------------------------

coord = st.floats(-100, 100)
vec3 = st.tuples(coord, coord, coord)
axes = vec3.filter(lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3)
angles = st.floats(-4 * math.pi, 4 * math.pi)


def apply(M: np.ndarray, p: Any) -> np.ndarray:
    return tr.transform_point(M, p)


def test_rotation_is_right_handed_column_convention() -> None:
    R, warnings = tr.rotation([0, 0, 2], math.pi / 2)
    assert warnings == []
    np.testing.assert_allclose(apply(R, [1, 0, 0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(tr.to_booga(R), R.T)
    np.testing.assert_array_equal(tr.from_booga(tr.to_booga(R)), R)


@given(axis=axes, angle=angles, snap=st.booleans())
def test_rotation_is_proper_orthogonal_and_fixes_its_axis(
    axis: tuple[float, float, float], angle: float, snap: bool
) -> None:
    R, _ = tr.rotation(axis, angle, snap=snap)
    L = R[:3, :3]
    np.testing.assert_allclose(L @ L.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(L) == pytest.approx(1.0)
    np.testing.assert_allclose(L @ np.array(axis), axis, atol=1e-9)


def test_sincos_snapping_q4() -> None:
    assert tr.sincos(math.radians(90.1), snap=True) == (1.0, 0.0)
    assert tr.sincos(math.radians(0.25), snap=True) == (0.0, 1.0)
    assert tr.sincos(math.radians(180.2), snap=True) == (0.0, -1.0)
    assert tr.sincos(math.radians(-90.2), snap=True) == (-1.0, 0.0)
    assert tr.sincos(math.radians(0.3), snap=True)[0] > 0  # 0.3 deg is outside the window
    assert tr.sincos(math.radians(0.25))[0] > 0


def test_slow_turn_stands_still_only_in_compat_mode() -> None:
    compat = tr.turn(6, [0, 0, 1], 1 / 30, [0, 0, 0], compat_booga=True).matrix
    exact = tr.turn(6, [0, 0, 1], 1 / 30, [0, 0, 0]).matrix
    np.testing.assert_array_equal(compat, np.eye(4))
    assert exact[1, 0] == pytest.approx(math.sin(math.radians(0.2)))


def test_zero_axis_q17() -> None:
    R, warnings = tr.rotation([0, 0, 0], math.pi / 3)
    np.testing.assert_array_equal(R, np.eye(4))
    assert warnings
    R, warnings = tr.rotation([0, 0, 0], math.pi / 3, compat_booga=True)
    np.testing.assert_allclose(R, np.diag([0.5, 0.5, 0.5, 1.0]), atol=1e-15)
    assert tr.turn(90, [0, 0, 0], 1, [1, 2, 3]).warnings


@given(axis=axes, center=vec3, compat=st.booleans(), turns=st.integers(-3, 3))
def test_full_turns_return_to_identity(
    axis: tuple[float, float, float], center: tuple[float, float, float], compat: bool, turns: int
) -> None:
    M = tr.turn(360 * turns, axis, 1.0, center, compat_booga=compat).matrix
    np.testing.assert_allclose(M, np.eye(4), atol=1e-10)
    if compat:  # sincos snaps 2*pi*k onto exactly (1, 0)
        np.testing.assert_array_equal(M, np.eye(4))


def test_full_turn_action_at_its_end_is_identity() -> None:
    fn = ModellingFunction("id")
    timing = ActionTiming(0, 10, 0, 0)
    for frame in (10, 20, 30):
        ticks = compute_ticks(fn, timing, frame)
        M = tr.turn(360, [1, 1, 0], ticks, [3, 0, 1]).matrix
        np.testing.assert_allclose(M, np.eye(4), atol=1e-12)


@given(s=vec3, center=vec3, p=vec3)
def test_grow_scales_about_the_centre(
    s: tuple[float, float, float], center: tuple[float, float, float], p: tuple[float, float, float]
) -> None:
    np.testing.assert_allclose(tr.grow(s, 0.0, center).matrix, np.eye(4), atol=1e-12)
    M = tr.grow(s, 1.0, center).matrix
    np.testing.assert_allclose(apply(M, center), center, atol=1e-9)
    expected = np.array(center) + np.array(s) * (np.array(p) - np.array(center))
    np.testing.assert_allclose(apply(M, p), expected, atol=1e-9)


def test_move_is_a_scaled_translation() -> None:
    np.testing.assert_allclose(apply(tr.move([1, 2, -3], 0.5).matrix, [1, 1, 1]), [1.5, 2, -0.5])


@pytest.mark.parametrize("compat", [True, False])
@pytest.mark.parametrize(
    ("axis", "expected"),
    [
        ([0, 0, 1], lambda x, y, z, sx, sy: (x + sx * z, y + sy * z, z)),
        ([0, 0, -1], lambda x, y, z, sx, sy: (x - sx * z, y + sy * z, z)),
        ([1, 0, 0], lambda x, y, z, sx, sy: (x, y + sy * x, z - sx * x)),
    ],
)
def test_shear_directions_for_the_documented_axes(
    axis: list[float], expected: Any, compat: bool
) -> None:
    p, (sx, sy) = (0.3, -1.2, 2.5), (0.4, -0.7)
    M = tr.shear((sx, sy), axis, 1.0, (0, 0, 0), compat_booga=compat).matrix
    np.testing.assert_allclose(apply(M, p), expected(*p, sx, sy), atol=1e-12)


@given(axis=axes, sh=st.tuples(coord, coord), center=vec3, p=vec3)
def test_shear_default_fixes_the_plane_normal_to_the_axis(
    axis: tuple[float, float, float],
    sh: tuple[float, float],
    center: tuple[float, float, float],
    p: tuple[float, float, float],
) -> None:
    # Thesis intent (Q3): `axis` is the shear-plane normal; the plane through the centre stays,
    # and every point moves parallel to that plane.
    # Within eps of z the code treats the axis as z exactly; keep clear of that snap.
    assume(np.linalg.norm(axis[:2]) == 0 or np.linalg.norm(axis[:2]) > 1e-2)
    n = np.array(axis) / np.linalg.norm(axis)
    M = tr.shear(sh, axis, 1.0, center).matrix
    rel = np.array(p) - np.array(center)
    on_plane = np.array(center) + rel - (rel @ n) * n
    tol = 1e-11 * (1 + max(map(abs, sh))) * (1 + np.abs(rel).max() + np.abs(center).max())
    np.testing.assert_allclose(apply(M, on_plane), on_plane, atol=tol)
    assert (apply(M, p) - np.array(p)) @ n == pytest.approx(0, abs=tol)


def test_shear_compat_uses_the_xy_projection_of_an_oblique_axis() -> None:
    M = tr.shear((0.5, 0), (0, 1, 1), 1.0, (0, 0, 0), compat_booga=True).matrix
    same = tr.shear((0.5, 0), (0, 1, 0), 1.0, (0, 0, 0), compat_booga=True).matrix
    np.testing.assert_array_equal(M, same)
    assert not np.allclose(M, tr.shear((0.5, 0), (0, 1, 1), 1.0, (0, 0, 0)).matrix)


# -- composition -----------------------------------------------------------------------------


@given(d=vec3, angle=st.floats(10, 170), p=vec3)
def test_actions_compose_in_startframe_order(
    d: tuple[float, float, float], angle: float, p: tuple[float, float, float]
) -> None:
    assume(np.linalg.norm(d[:2]) > 1e-2)
    move = tr.move(d, 1.0)
    turn = tr.turn(angle, [0, 0, 1], 1.0, [0, 0, 0])
    # The earlier startframe acts first on points, whatever the input order.
    M = tr.compose_actions([(5.0, turn), (0.0, move)])
    expected = apply(turn.matrix, apply(move.matrix, p))
    np.testing.assert_allclose(apply(M, p), expected, atol=1e-9)
    other = tr.compose_actions([(0.0, turn), (5.0, move)])
    assert not np.allclose(M, other, atol=1e-6)  # the two do not commute


def test_ties_keep_input_order_and_plain_matrices_are_accepted() -> None:
    move = tr.move([1, 0, 0], 1.0)
    turn = tr.turn(90, [0, 0, 1], 1.0, [0, 0, 0])
    a = tr.compose_actions([(2.0, move), (2.0, turn)])
    b = tr.compose_actions([(2.0, turn.matrix), (2.0, move.matrix)])
    np.testing.assert_allclose(apply(a, [0, 0, 0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(apply(b, [0, 0, 0]), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(tr.compose([move.matrix, turn.matrix]), turn.matrix @ move.matrix)


def test_small_helpers() -> None:
    big = sys.float_info.max
    np.testing.assert_array_equal(tr.bounds_center([big] * 3, [-big] * 3), [0, 0, 0])
    np.testing.assert_array_equal(tr.bounds_center([-1, -1, -1], [1, 3, 1]), [0, 1, 0])
    assert tr.matrices_equal(np.eye(4), np.eye(4) + EPSILON / 2)
    assert not tr.matrices_equal(np.eye(4), tr.move([0, 0, 2 * EPSILON], 1).matrix)
    with pytest.raises(ValueError):
        tr.move([1, 0, 0], 1).steps[0][0, 3] = 5  # steps are read-only


# -- tumble ----------------------------------------------------------------------------------


def linear(points: list[list[float]], degree: int = 1) -> NurbsCurve:
    curve, _ = NurbsCurve.create(degree, [0, 1], points, [1.0] * len(points))
    return curve


ORIGIN = linear([[0, 0, 0], [0, 0, 0]])
LONG_PATH = linear([[0, 0, 0], [1e5, 0, 0]])


def test_tumble_antiparallel_retry_q5() -> None:
    # The direction swings through +y to exactly -x at u = 1: antiparallel to the start.
    direction = linear([[1, 0, 0], [1, 2, 0], [-1, 2, 0], [-1, 0, 0]], degree=3)
    for compat, dx in ((False, 1e5), (True, 1e5 * (1 - 2 * EPSILON))):
        t = tr.tumble(1.0, LONG_PATH, ORIGIN, direction, compat_booga=compat)
        M = t.matrix
        np.testing.assert_allclose(M[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-9)
        # Default keeps the translation at u; the code moves from u - 2 eps.
        assert M[0, 3] == pytest.approx(dx, abs=1e-6)


def test_tumble_still_degenerate_after_retry_q5() -> None:
    direction = linear([[1, 0, 0], [-1, 0, 0]])  # stays on the x axis
    fixed = tr.tumble(1.0, ORIGIN, ORIGIN, direction).matrix[:3, :3]
    np.testing.assert_allclose(fixed @ [1, 0, 0], [-1, 0, 0], atol=1e-12)
    assert np.linalg.det(fixed) == pytest.approx(1.0)  # a half-turn, not a reflection
    code = tr.tumble(1.0, ORIGIN, ORIGIN, direction, compat_booga=True)
    np.testing.assert_allclose(code.matrix, np.diag([-1.0, -1.0, -1.0, 1.0]), atol=1e-12)


def test_tumble_rotates_about_the_current_centre_then_moves() -> None:
    center = linear([[0, 0, 0], [0, 0, 10]])
    direction = linear([[1, 0, 0], [0, 1, 10]])
    path = linear([[5, 5, 5], [6, 5, 5]])
    M = tr.tumble(1.0, path, center, direction).matrix
    # C(1) = (0,0,10) stays put under the rotation, then moves by P(1) - P(0) = (1,0,0).
    np.testing.assert_allclose(apply(M, [0, 0, 10]), [1, 0, 10], atol=1e-12)
    np.testing.assert_allclose(apply(M, [1, 0, 10]), [1, 1, 10], atol=1e-12)


def test_tumble_drops_orientation_without_a_matching_pair() -> None:
    direction = linear([[1, 0, 0], [0, 1, 0]])
    interp, _ = InterpolationCurve.create(1.0, [[0, 0, 0], [0, 0, 0]])
    path = linear([[0, 0, 0], [2, 0, 0]])
    for center, d in ((None, direction), (interp, direction)):
        t = tr.tumble(0.5, path, center, d)
        np.testing.assert_allclose(t.matrix, tr.move([1, 0, 0], 1).matrix)
        assert t.warnings


def test_tumble_reports_out_of_range_curve_warnings() -> None:
    path, _ = NurbsCurve.create(1, [0.5, 1], [[0, 0, 0], [1, 0, 0]], [1, 1])
    t = tr.tumble(0.75, path)
    np.testing.assert_allclose(t.matrix, tr.move([0.5, 0, 0], 1).matrix)  # P(0) is (0,0,0)
    assert t.warnings == ("nurbs: value out of bounds",)
