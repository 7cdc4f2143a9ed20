"""parse_frames: frame specs are values, half-open ranges start:stop[:step] (design.md) and inclusive
ranges start-end[xstep]."""

from __future__ import annotations

import math
from decimal import Decimal
from itertools import pairwise

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from renderfarm.errors import RenderError
from renderfarm.farm.frames import MAX_FRAMES, parse_frames


def test_thesis_swing_cycle_is_48_frames_half_open() -> None:
    frames = parse_frames("0:24:0.5")
    assert len(frames) == 48
    assert frames == [k / 2 for k in range(48)]
    assert frames[0] == 0.0 and frames[-1] == 23.5
    assert 24.0 not in frames


@pytest.mark.parametrize(("spec", "expected"), [
    ("0:3", [0.0, 1.0, 2.0]),  # default step 1, stop excluded
    ("5", [5.0]),
    ("12.5", [12.5]),
    ("-2.5", [-2.5]),
    ("-3:0", [-3.0, -2.0, -1.0]),
    ("-1:1:0.5", [-1.0, -0.5, 0.0, 0.5]),
    ("0.25:1.5:0.5", [0.25, 0.75, 1.25]),
    ("0:1:0.3", [0.0, 0.3, 0.6, 0.9]),  # stop need not be on the grid
    ("3:0:-1", [3.0, 2.0, 1.0]),  # negative step, stop still excluded
    ("1:0:-0.25", [1.0, 0.75, 0.5, 0.25]),
    ("0:-2:-0.5", [0.0, -0.5, -1.0, -1.5]),
    ("0:10:4", [0.0, 4.0, 8.0]),
    ("0:2,12,20:30:4", [0.0, 1.0, 12.0, 20.0, 24.0, 28.0]),
    ("30,0:2", [30.0, 0.0, 1.0]),  # in the order written
    ("1,0:3,2", [1.0, 0.0, 2.0]),  # duplicates removed, the first kept
    (" 0 : 2 , 5 ", [0.0, 1.0, 5.0]),  # blanks around items and colons
])
def test_parse_frames(spec: str, expected: list[float]) -> None:
    frames = parse_frames(spec)
    assert frames == expected
    assert all(type(f) is float for f in frames)


def test_decimal_steps_are_exact() -> None:
    frames = parse_frames("0:1:0.1")
    assert len(frames) == 10
    assert frames[3] == 0.3  # not 0.30000000000000004
    assert frames == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert parse_frames("0:0.3:0.1") == [0.0, 0.1, 0.2]  # no spurious frame at 0.3
    assert parse_frames("0:0.7:0.1")[-1] == 0.6
    assert len(parse_frames("0:100:0.01")) == 10_000
    assert parse_frames("1:1.3:0.1") == [1.0, 1.1, 1.2]
    assert parse_frames("0:1:0.1")[7] == 0.7


def test_range_frames_are_start_plus_k_step_not_accumulated() -> None:
    frames = parse_frames("0:100:0.1")
    assert frames == [float(Decimal(k) / 10) for k in range(1000)]
    assert frames[999] == 99.9


@pytest.mark.parametrize("spec", [
    "0:10:0",  # step 0
    "0:10:0.0",
    "abc",
    "1:x",
    "0:2:y",
    "1:2:3:4",
    "",
    "   ",
    "1,,2",
    "1,",
    ",1",
    "5:5",  # empty half-open range
    "5:0",  # positive step going down
    "0:5:-1",  # negative step going up
    "nan",
    "inf",
    "0:inf",
    "-inf:0",
    "0:2:nan",
    f"0:{MAX_FRAMES + 1}",  # too many frames
])
def test_bad_specs_raise_render_error(spec: str) -> None:
    with pytest.raises(RenderError):
        parse_frames(spec)


def test_error_messages_say_what_is_wrong() -> None:
    with pytest.raises(RenderError, match="step must not be 0"):
        parse_frames("0:10:0")
    with pytest.raises(RenderError, match="not a number"):
        parse_frames("0:abc")
    with pytest.raises(RenderError, match="empty"):
        parse_frames("5:5")
    with pytest.raises(RenderError, match="empty frame spec"):
        parse_frames("")


_DECIMALS = st.integers(-400, 400).map(lambda i: Decimal(i) / 4)
_STEPS = st.sampled_from(["0.1", "0.25", "0.5", "1", "2", "3", "0.3", "-0.1", "-0.5", "-1", "-2.5"]).map(Decimal)


@settings(max_examples=100, deadline=None)
@given(start=_DECIMALS, stop=_DECIMALS, step=_STEPS)
def test_range_matches_decimal_slice_semantics(start: Decimal, stop: Decimal, step: Decimal) -> None:
    count = max(0, math.ceil((stop - start) / step))
    spec = f"{start}:{stop}:{step}"
    if count == 0:
        with pytest.raises(RenderError):
            parse_frames(spec)
        return
    frames = parse_frames(spec)
    assert frames == [float(start + k * step) for k in range(count)]
    # half-open: every frame is on the start side of stop, and one more step would reach it
    for f in frames:
        assert (Decimal(repr(f)) < stop) if step > 0 else (Decimal(repr(f)) > stop)
    last = start + (count - 1) * step
    assert (last + step >= stop) if step > 0 else (last + step <= stop)
    # strictly monotonic in the direction of the step
    assert all((b - a) * float(step) > 0 for a, b in pairwise(frames))


# --- frame file names ---------------------------------------------------------------------------

from renderfarm.farm.frames import frame_filename  # noqa: E402


def test_frame_names_are_stable() -> None:
    """The names output folders already hold (a change would orphan every rendered frame)."""
    assert frame_filename(0.0) == frame_filename(-0.0) == "frame_+000000.000000.exr"
    assert frame_filename(12.5) == "frame_+000012.500000.exr"
    assert frame_filename(23.5) == "frame_+000023.500000.exr"
    assert frame_filename(-1.5) == "frame_-000001.500000.exr"
    assert frame_filename(0.123456) == "frame_+000000.123456.exr"


def test_frames_that_differ_past_six_decimals_get_their_own_files() -> None:
    """0.3 and 0.3000001 were both frame_+000000.300000: the second overwrote the first."""
    assert frame_filename(0.3000001) == "frame_+000000.3000001.exr" != frame_filename(0.3)
    assert frame_filename(1e-7) == "frame_+000000.0000001.exr" != frame_filename(0.0)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.decimals(min_value=0, max_value=999_999, places=9, allow_nan=False, allow_infinity=False),
                min_size=2, max_size=30, unique_by=float))
def test_non_negative_frame_names_are_unique_and_sort_in_frame_order(values: list[Decimal]) -> None:
    frames = sorted({float(v) for v in values})
    names = [frame_filename(f) for f in frames]
    assert len(set(names)) == len(names)
    assert sorted(names) == names


@settings(max_examples=300, deadline=None)
@given(st.lists(st.decimals(min_value=-999_999, max_value=999_999, places=9, allow_nan=False,
                            allow_infinity=False), min_size=2, max_size=30, unique_by=float))
def test_frame_names_never_collide(values: list[Decimal]) -> None:
    frames = {float(v) for v in values} - {-0.0}
    assert len({frame_filename(f) for f in frames}) == len(frames)


def test_a_frame_with_too_many_decimals_is_refused() -> None:
    with pytest.raises(RenderError, match="more than 9 decimals"):
        parse_frames("0.1234567891")
    with pytest.raises(RenderError, match="more than 9 decimals"):
        parse_frames("5e-324")
    assert parse_frames("0.123456789") == [0.123456789]


# --- inclusive ranges start-end[xstep] (the farm managers' and fileseq's syntax) ------------------

@pytest.mark.parametrize(("spec", "expected"), [
    ("1-10", [float(k) for k in range(1, 11)]),  # both ends included
    ("1-10x2", [1.0, 3.0, 5.0, 7.0, 9.0]),  # 10 is off the grid
    ("1-10x3", [1.0, 4.0, 7.0, 10.0]),
    ("0-23.5x0.5", [k / 2 for k in range(48)]),  # the swing cycle, 23.5 included
    ("-5-5", [float(k) for k in range(-5, 6)]),
    ("-10--2x2", [-10.0, -8.0, -6.0, -4.0, -2.0]),
    ("-3", [-3.0]),
    ("5-5", [5.0]),
    ("10-1", [float(k) for k in range(10, 0, -1)]),  # counts down, as fileseq's 10-1
    ("10-1x4", [10.0, 6.0, 2.0]),
    ("5--3x2", [5.0, 3.0, 1.0, -1.0, -3.0]),
    ("0-1x0.1", [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]),
    ("0-0.3x0.1", [0.0, 0.1, 0.2, 0.3]),  # decimal: 0.3 is on the grid and included
    (" 1 - 3 x 1 ", [1.0, 2.0, 3.0]),
    ("1-10,20:30", [*(float(k) for k in range(1, 11)), *(float(k) for k in range(20, 30))]),
    ("1-3,2:5,-1", [1.0, 2.0, 3.0, 4.0, -1.0]),  # duplicates removed across forms
    ("1e-3", [0.001]),  # a number, not a range
])
def test_inclusive_ranges(spec: str, expected: list[float]) -> None:
    frames = parse_frames(spec)
    assert frames == expected
    assert all(type(f) is float for f in frames)


def test_inclusive_decimal_steps_are_exact() -> None:
    frames = parse_frames("0-1x0.1")
    assert frames[3] == 0.3 and frames[-1] == 1.0
    assert parse_frames("0-99.9x0.1") == [float(Decimal(k) / 10) for k in range(1000)]
    assert parse_frames("1-1.3x0.1") == [1.0, 1.1, 1.2, 1.3]


@pytest.mark.parametrize(("spec", "message"), [
    ("1-10x0", "step must not be 0"),
    ("1-10x-1", "must be positive"),
    (f"0-{MAX_FRAMES}", "more than"),  # MAX_FRAMES + 1 frames, both ends included
    ("0-1x0.0000000001", "more than"),
    ("0.1234567891-1", "more than 9 decimals"),
    ("1-", "neither a frame nor a range"),
    ("1-2-3", "neither a frame nor a range"),
    ("1-10y2", "neither a frame nor a range"),
    ("1-abc", "neither a frame nor a range"),
    ("abc", "'abc' is not a number"),
    ("1:2:3:4", "neither a frame nor"),
])
def test_bad_inclusive_specs_say_what_is_wrong(spec: str, message: str) -> None:
    with pytest.raises(RenderError, match=message):
        parse_frames(spec)


@pytest.mark.parametrize("spec", ["abc", "1-", "1:2:3:4", "1-10y2"])
def test_unknown_forms_show_both_syntaxes(spec: str) -> None:
    with pytest.raises(RenderError) as info:
        parse_frames(spec)
    text = str(info.value)
    assert "start-end[xstep] (1-10, 1-10x2)" in text and "start:stop[:step] (0:24:0.5)" in text


def test_max_frames_inclusive_boundary() -> None:
    assert len(parse_frames(f"1-{MAX_FRAMES}")) == MAX_FRAMES


@settings(max_examples=100, deadline=None)
@given(start=_DECIMALS, end=_DECIMALS, step=st.sampled_from(["0.1", "0.25", "0.5", "1", "2", "3", "0.3"]).map(Decimal))
def test_inclusive_range_is_start_plus_k_step_to_end(start: Decimal, end: Decimal, step: Decimal) -> None:
    frames = parse_frames(f"{start}-{end}x{step}")
    signed = step if end >= start else -step
    count = math.floor((end - start) / signed) + 1
    assert frames == [float(start + k * signed) for k in range(count)]
    assert frames[0] == float(start)
    # inclusive: no frame beyond end, and one more step would pass it
    last = start + (count - 1) * signed
    assert (last <= end < last + step) if signed > 0 else (last - step < end <= last)


@pytest.mark.parametrize(("spec", "message"), [
    ("1:", "'1:' is missing a number"),
    (":5", "':5' is missing a number"),
    ("0:2:", "'0:2:' is missing a number"),
    ("0:abc", "'abc' is not a number"),
    ("0:inf", "not a finite number"),
    ("0:10:0", "step must not be 0"),
    ("1-10x-1", "must be positive"),
    ("5:5", "is empty"),
    ("1,,2", "empty item between commas"),
    (f"0:{MAX_FRAMES + 1}", "more than"),
    ("0.1234567891", "more than 9 decimals"),
    ("", "empty frame spec"),
])
def test_every_frame_spec_error_shows_the_accepted_forms(spec: str, message: str) -> None:
    """Not only an unknown form: a range missing an end (`1:`), a zero step, an empty range...
    each says what is wrong and how a spec is written."""
    with pytest.raises(RenderError) as info:
        parse_frames(spec)
    text = str(info.value)
    assert message in text
    assert "start-end[xstep] (1-10, 1-10x2)" in text and "start:stop[:step] (0:24:0.5)" in text
