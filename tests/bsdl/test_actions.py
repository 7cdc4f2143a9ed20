"""Action timing: validation, computeValue, computeTicks and the cycle index (spec §2, §5.6)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from bsdl.actions import (
    ActionTiming,
    compute_ticks,
    compute_value,
    startframe_order,
    tumble_parameter,
    tumble_timing_warnings,
    validate_timing,
)
from bsdl.cycle import cycle_index, morph_mix, morph_weight
from bsdl.functions import FUNCTION_NAMES, ModellingFunction, validate_function

VECTORS = Path(__file__).parents[3] / "shared" / "animation-vectors.json"


def vector_cases(section: str) -> list[Any]:
    """One pytest param per vector case, or a single skipped param naming the missing file."""
    if not VECTORS.exists():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no test vectors at {VECTORS}"))]
    return [pytest.param(c, id=c["id"]) for c in json.loads(VECTORS.read_text())[section]]


def build(case: dict[str, Any], *, compat_booga: bool) -> tuple[Any, ActionTiming, list[str]]:
    fn, w1 = validate_function(case["function"], case["start"], case["end"], case["step"])
    timing, w2 = validate_timing(
        case["startframe"], case["endframe"], case["times"], case["wait"], compat_booga=compat_booga
    )
    return fn, timing, w1 + w2


@pytest.mark.parametrize("case", vector_cases("scalar_cases"))
def test_vector_ticks_bit_for_bit_compat(case: dict[str, Any]) -> None:
    fn, timing, warnings = build(case, compat_booga=True)
    eff = case["effective"]
    assert (timing.startframe, timing.endframe, timing.times, timing.wait) == (
        eff["startframe"],
        eff["endframe"],
        eff["times"],
        eff["wait"],
    )
    assert compute_value(fn, timing, case["frame"]) == case["computeValue"]
    assert compute_ticks(fn, timing, case["frame"]) == case["ticks"]
    assert warnings == case.get("warnings", [])


@pytest.mark.parametrize("case", vector_cases("scalar_cases"))
def test_vector_ticks_default_mode(case: dict[str, Any]) -> None:
    fn, timing, _ = build(case, compat_booga=False)
    expected_times = 1 if case["times"] < 0 else math.trunc(case["times"])  # Q16 fixed
    assert timing.times == expected_times
    if expected_times == case["effective"]["times"]:
        assert compute_ticks(fn, timing, case["frame"]) == case["ticks"]
    else:
        assert compute_ticks(fn, timing, case["frame"]) == compute_value(fn, timing, case["frame"])


def test_times_minus_half_is_one_run_by_default_and_endless_in_compat() -> None:
    fixed, w_fixed = validate_timing(0, 10, -0.5)
    compat, w_compat = validate_timing(0, 10, -0.5, compat_booga=True)
    assert (fixed.times, w_fixed) == (1, ["negative times -> 1"])
    assert (compat.times, w_compat) == (0, [])


def test_timing_validation_resets_without_swapping() -> None:
    timing, warnings = ActionTiming.create(10, 5, 2.7, -3)
    assert timing == ActionTiming(0.0, 1.0, 2, 0.0)
    assert len(warnings) == 2


def test_times_one_ignores_wait_and_tumble_warns_about_it() -> None:
    fn = ModellingFunction("id")
    assert compute_ticks(fn, ActionTiming(0, 10, 1, 50), 5) == 0.5
    assert tumble_timing_warnings(ActionTiming(0, 10, 3, 0))
    assert not tumble_timing_warnings(ActionTiming(0, 10))


def test_tumble_parameter_is_clamped_compute_value() -> None:
    fn = ModellingFunction("sin", 0, 0.1)
    timing = ActionTiming(0, 100, 3, 5)  # times and wait play no part (Q6)
    assert tumble_parameter(fn, timing, 25) == 1.0
    assert tumble_parameter(fn, timing, 75) == 0.0  # sin is -1 there, clamped


def test_startframe_order_is_stable_for_ties() -> None:
    items = [(5, "a"), (1, "b"), (5, "c"), (1, "d"), (3, "e")]
    assert [n for _, n in startframe_order(items, lambda i: i[0])] == ["b", "d", "e", "a", "c"]


# -- cycle and morph -------------------------------------------------------------------------


@pytest.mark.parametrize("case", vector_cases("cycle_cases"))
def test_vector_cycle_index(case: dict[str, Any]) -> None:
    K = 0.0
    for a in case["actions"]:
        fn, timing, _ = build(a, compat_booga=True)
        K += compute_ticks(fn, timing, case["frame"])
    assert K == case["ticks"]
    n = case["children"]
    assert cycle_index(K, n, compat_booga=True) == case["index"]
    # Default (Q12 decision): same as the code for K >= 0, floor for K < 0.
    expected = case["index"] if K >= 0 else math.floor(K * n) % n
    assert cycle_index(K, n) == expected


def test_cycle_index_quirks() -> None:
    assert cycle_index(1.0, 3) == 0  # the end of a times=1 action wraps to child 0
    # Truncation holds child 0 for two slots around K = 0; floor does not.
    assert [cycle_index(k, 3, compat_booga=True) for k in (-0.5, -0.2, 0.2)] == [2, 0, 0]
    assert [cycle_index(k, 3) for k in (-0.5, -0.2, 0.2)] == [1, 2, 0]
    assert cycle_index(math.inf, 3) == 0


@given(K=st.floats(-1e6, 1e6), n=st.integers(1, 50))
def test_cycle_index_in_range(K: float, n: int) -> None:
    assert 0 <= cycle_index(K, n) < n
    assert 0 <= cycle_index(K, n, compat_booga=True) < n


@given(slot=st.integers(-500, 500), frac=st.floats(0.01, 0.99), n=st.integers(1, 50))
def test_cycle_index_floor_gives_one_child_per_slot(slot: int, frac: float, n: int) -> None:
    K = (slot + frac) / n
    assert cycle_index(K, n) == slot % n
    assert cycle_index(K + 1, n) == slot % n  # one unit of K is one full cycle


def test_morph_weight_is_clamped_sum() -> None:
    assert morph_weight([(0.5, 1.0), (0.25, 2.0)]) == 1.0
    assert morph_weight([(0.5, 0.5), (0.1, 1.0)]) == pytest.approx(0.35)
    assert morph_weight([(1.0, -3.0)]) == 0.0
    assert morph_mix(2.0, 4.0, 0.25) == 2.5


# -- properties ------------------------------------------------------------------------------

frames = st.floats(-100, 100)
CONTINUOUS = ("id", "const", "smoothstep", "triangle", "quad")


@st.composite
def actions(draw: st.DrawFn, names: tuple[str, ...] = FUNCTION_NAMES) -> ModellingFunction:
    a, b = sorted((draw(st.floats(0, 1)), draw(st.floats(0, 1))))
    return ModellingFunction(draw(st.sampled_from(names)), a, b, 0.0)


@given(
    fn=actions(CONTINUOUS),
    S=frames,
    length=st.floats(0.5, 50),
    wait=st.floats(0, 20),
    x=frames,
)
def test_endless_action_repeats_with_the_gain_of_one_run(
    fn: ModellingFunction, S: float, length: float, wait: float, x: float
) -> None:
    timing = ActionTiming(S, S + length, 0, wait)
    P = length + wait
    b = fn.value(S, S + length, S + length) - fn.value(S, S + length, S)
    # Continuous functions tolerate the last-bit differences of x + P; the eps jumps of AFT
    # are at most 4 * 1e-5 / length here.
    assert compute_ticks(fn, timing, x + P) == pytest.approx(
        compute_ticks(fn, timing, x) + b, abs=1e-3
    )


@given(
    fn=actions(),
    S=frames,
    length=st.floats(0.5, 50),
    wait=st.floats(0, 20),
    times=st.sampled_from([0, 2, 3, 5]),
    j=st.integers(-4, 5),
)
def test_ticks_are_continuous_at_run_boundaries(
    fn: ModellingFunction, S: float, length: float, wait: float, times: int, j: int
) -> None:
    # Each run starts where the previous one ended ("continuous continuation"); the eps snap
    # of AFT at both ends makes this exact for every function, within rounding.
    assume(times == 0 or 1 <= j <= times)
    timing = ActionTiming(S, S + length, times, wait)
    x = S + j * (length + wait)
    before = compute_ticks(fn, timing, x - 1e-6)
    after = compute_ticks(fn, timing, x + 1e-6)
    assert before == pytest.approx(after, abs=1e-9)


@given(
    name=st.sampled_from(["saw", "pulse", "triangle", "quad", "sqrt"]),
    S=frames,
    length=st.floats(0.5, 50),
    wait=st.floats(0, 20),
    j=st.integers(-4, 5),
    phase=st.floats(0, 1),
)
def test_functions_with_equal_ends_repeat_periodically(
    name: str, S: float, length: float, wait: float, j: int, phase: float
) -> None:
    # f(end) = f(start) on [0,1], so the gain is 0 and run j looks exactly like run 0.
    fn = ModellingFunction(name)
    timing = ActionTiming(S, S + length, 0, wait)
    P = length + wait
    x = S + phase * P
    assume(min(abs(phase * P - d) for d in (0, length, P)) > 1e-3)  # away from the snaps
    assume(all(abs(fn.argument(S, S + length, x) - t) > 1e-3 for t in (0.25, 0.5, 0.75, 1)))
    assert compute_ticks(fn, timing, x + j * P) == pytest.approx(
        compute_ticks(fn, timing, x), abs=1e-6
    )


@given(fn=actions(), S=frames, length=st.floats(0.5, 50), times=st.integers(2, 5), x=frames)
def test_finite_repetitions_hold_the_final_value(
    fn: ModellingFunction, S: float, length: float, times: int, x: float
) -> None:
    timing = ActionTiming(S, S + length, times, 0.0)
    ticks = compute_ticks(fn, timing, x)
    first, last = fn.value(S, S + length, S), fn.value(S, S + length, S + length)
    if x <= S:
        assert ticks == first  # before S: f(start), not necessarily 0 (Q21)
    if x >= S + times * length:
        assert ticks == pytest.approx((times - 1) * (last - first) + last)
