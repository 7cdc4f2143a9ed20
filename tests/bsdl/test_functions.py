"""Modelling functions: validation, the AFT interval transformation and the 10 shapes (spec §3)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsdl.functions import (
    EPSILON,
    FUNCTION_NAMES,
    ModellingFunction,
    aft,
    shape,
    shape_each,
    validate_function,
)

VECTORS = Path(__file__).parents[3] / "shared" / "animation-vectors.json"


def vector_cases(section: str) -> list[Any]:
    """One pytest param per vector case, or a single skipped param naming the missing file."""
    if not VECTORS.exists():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no test vectors at {VECTORS}"))]
    return [pytest.param(c, id=c["id"]) for c in json.loads(VECTORS.read_text())[section]]


@pytest.mark.parametrize("case", vector_cases("scalar_cases"))
def test_vector_function_argument_and_value(case: dict[str, Any]) -> None:
    fn, _ = validate_function(case["function"], case["start"], case["end"], case["step"])
    eff = case["effective"]
    assert (fn.name, fn.start, fn.end, fn.step) == (
        eff["function"],
        eff["start"],
        eff["end"],
        eff["step"],
    )
    S, E = eff["startframe"], eff["endframe"]
    # Bit-for-bit: same operation order as the original.
    assert fn.argument(S, E, case["frame"]) == case["function_argument_AFT"]
    assert fn.value(S, E, case["frame"]) == case["computeValue"]


@pytest.mark.parametrize(
    ("name", "t", "expected"),
    [
        ("id", 0.3, 0.3),
        ("pulse", 0.25 - 2 * EPSILON, 0.0),
        ("pulse", 0.25 - EPSILON / 2, 1.0),
        ("pulse", 0.75 - 2 * EPSILON, 1.0),
        ("pulse", 0.75 - EPSILON / 2, 0.0),
        ("quad", 0.5, 0.0),
        ("quad", 0.0, 1.0),
        ("saw", 1 - 2 * EPSILON, 1 - 2 * EPSILON),
        ("saw", 1 - EPSILON, 0.0),
        ("smoothstep", 0.5, 0.5),
        ("sqrt", 0.0, 1.0),
        ("sqrt", 0.5, 0.0),
        ("step", 0.5 - 2 * EPSILON, 0.0),
        ("step", 0.5 - EPSILON / 2, 1.0),
        ("triangle", 0.5 - 1e-9, 1 - 2e-9),
        ("triangle", 0.5, 1.0),
        ("triangle", 1.0, 0.0),
        ("sin", 0.025, 1.0),
    ],
)
def test_shape_values_and_epsilon_thresholds(name: str, t: float, expected: float) -> None:
    assert shape(name, t) == pytest.approx(expected, abs=1e-15)


def test_const_returns_start_whatever_the_frame() -> None:
    fn, _ = validate_function("const", 0.4, 0.9)
    assert {fn.value(0, 10, x) for x in (-5, 0, 3.3, 10, 99)} == {0.4}


def test_unknown_name_falls_back_to_id_keeping_parameters() -> None:
    fn, warnings = validate_function("Sin", 0.2, 0.6, 0.1)  # names are case-sensitive
    assert fn == ModellingFunction("id", 0.2, 0.6, 0.1)
    assert warnings == ["unknown function 'Sin' -> id"]
    with pytest.raises(ValueError):
        ModellingFunction("Sin")  # direct construction does not fall back


@pytest.mark.parametrize(
    ("start", "end", "step"),
    [(-0.1, 1, 0), (0, 1.5, 0), (0, 1, 160), (0.8, 0.2, 0), (0, 1, -0.1), (math.nan, 1, 0)],
)
def test_invalid_parameters_reset_all_three(start: float, end: float, step: float) -> None:
    fn, warnings = ModellingFunction.create("saw", start, end, step)
    assert (fn.start, fn.end, fn.step) == (0.0, 1.0, 0.0)
    assert warnings == ["bad start/end/step -> 0,1,0"]


def test_staircase_is_anchored_at_zero_and_ends_are_not_stepped() -> None:
    # Q2: start 0.3, step 0.25 gives 0.25 just after S; the endpoints stay exact.
    assert aft(0.3, 0.8, 0.25, 0, 10, 0.5) == 0.25
    assert aft(0.3, 0.8, 0.25, 0, 10, 0) == 0.3
    assert aft(0.3, 0.8, 0.25, 0, 10, 10 - EPSILON / 2) == 0.8
    assert aft(0, 1, EPSILON, 0, 100, 33.3) == pytest.approx(0.333)  # step <= eps: no staircase


def test_start_equal_end_gives_end_after_start() -> None:
    assert aft(0.4, 0.4, 0, 0, 10, 5) == 0.4
    assert aft(0.4, 0.4, 0, 0, 10, 0) == 0.4


frames = st.floats(-1e3, 1e3, allow_nan=False)
unit = st.floats(0, 1, allow_nan=False)


@st.composite
def functions(draw: st.DrawFn) -> ModellingFunction:
    a, b = sorted((draw(unit), draw(unit)))
    return ModellingFunction(draw(st.sampled_from(FUNCTION_NAMES)), a, b, draw(unit))


@given(fn=functions(), S=frames, length=st.floats(1e-3, 1e3), x=frames)
def test_aft_stays_on_the_clamped_ends(
    fn: ModellingFunction, S: float, length: float, x: float
) -> None:
    E = S + length
    t = fn.argument(S, E, x)
    if x <= S + EPSILON:
        assert t == fn.start
    elif x >= E - EPSILON or fn.start == fn.end:
        assert t == fn.end
    elif fn.step > EPSILON:
        # Inside, a stepped argument is a multiple of step, possibly below start (Q2).
        assert t / fn.step == pytest.approx(round(t / fn.step), abs=1e-9)
        assert fn.start - fn.step <= t <= fn.end + 1e-12
    else:
        assert fn.start <= t <= fn.end + 1e-12


@given(fn=functions(), S=frames, length=st.floats(1e-3, 1e3), x1=frames, x2=frames)
def test_aft_without_staircase_is_monotone_in_the_frame(
    fn: ModellingFunction, S: float, length: float, x1: float, x2: float
) -> None:
    # With a staircase it is not: just after S the value can drop below start (Q2).
    fn = ModellingFunction(fn.name, fn.start, fn.end, 0.0)
    lo, hi = sorted((x1, x2))
    E = S + length
    assert fn.argument(S, E, lo) <= fn.argument(S, E, hi)


@given(
    name=st.text(max_size=12),
    start=st.floats(-2, 2),
    end=st.floats(-2, 2),
    step=st.floats(-2, 2),
)
def test_validation_always_yields_a_usable_function(
    name: str, start: float, end: float, step: float
) -> None:
    fn, warnings = validate_function(name, start, end, step)
    assert fn.name in FUNCTION_NAMES
    assert 0 <= fn.start <= fn.end <= 1 and 0 <= fn.step <= 1
    assert bool(warnings) == (
        name not in FUNCTION_NAMES or (fn.start, fn.end, fn.step) != (start, end, step)
    )


# One implementation for the walker's floats and the plan's arrays: the same bits either way.

_EDGES = [0.25 - EPSILON, 0.75 - EPSILON, 0.5 - EPSILON, 0.5, 1 - EPSILON, 0.0, 1.0, 0.025, 0.05, 0.125]


@given(ts=st.lists(st.one_of(unit, st.sampled_from(_EDGES)), min_size=1, max_size=40), start=unit)
def test_shapes_give_the_same_bits_for_floats_and_arrays(ts: list[float], start: float) -> None:
    t = np.array(ts)
    for i, name in enumerate(FUNCTION_NAMES):
        each = shape_each(np.full(len(ts), i), t, np.full(len(ts), start))
        assert [shape(name, x, start) for x in ts] == each.tolist(), name  # == on floats: bit equality (no NaN here)
    mixed = np.arange(len(ts)) % len(FUNCTION_NAMES)
    assert shape_each(mixed, t, np.full(len(ts), start)).tolist() == [
        shape(FUNCTION_NAMES[i], x, start) for i, x in zip(mixed, ts)]


def test_sin_of_arrays_is_the_c_librarys() -> None:
    """np.sin (float64) and math.sin agree here to the bit; were a numpy build to vectorise it
    differently, walker and plan could differ in the last bit (the pose hash rounds to 30 bits)."""
    t = np.linspace(0, 1, 20001)
    assert shape_each(np.full(len(t), FUNCTION_NAMES.index("sin")), t, t).tolist() == [shape("sin", x) for x in t]


@given(fn=functions(), S=frames, length=st.floats(1e-3, 1e3), xs=st.lists(frames, min_size=1, max_size=20))
def test_aft_gives_the_same_bits_for_floats_and_arrays(fn: ModellingFunction, S: float, length: float,
                                                       xs: list[float]) -> None:
    E = S + length
    n = len(xs)
    arrays = aft(np.full(n, fn.start), np.full(n, fn.end), np.full(n, fn.step), np.full(n, S), np.full(n, E),
                 np.array(xs))
    assert arrays.tolist() == [fn.argument(S, E, x) for x in xs]


def test_aft_of_an_empty_interval_does_not_divide_by_zero() -> None:
    assert aft(0.2, 0.7, 0.0, 3.0, 3.0, 3.0) == 0.2  # x <= S + eps
    assert aft(0.2, 0.7, 0.0, 3.0, 3.0, 5.0) == 0.7  # past E - eps
