"""pose(scene, frame): the posed scene through real BSDL text (animation-semantics.md §2-§6).

Every test vector is written as a small BSDL scene, parsed and posed, so the whole chain
parser -> builder -> pose is checked, not only the maths modules.
"""

from __future__ import annotations

import json
import math
import random
import re
import subprocess
import sys
from decimal import Decimal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bsdl
from bsdl.pose import pose, to_json
from bsdl.transforms import to_booga
from renderfarm.cli import main as cli_main
from renderfarm.farm.frames import parse_frames

SHARED = Path(__file__).parents[3] / "shared"
VECTORS = SHARED / "animation-vectors.json"
CORPUS = SHARED / "corpus"

EXACT = 1e-12  # cases the code computes exactly (and every compat="booga" matrix)
CLOSE = 1e-9  # default mode (exact trigonometry instead of BOOGA's snapping)

HEADER = """using 3D;
camera { perspective { eye [0,-20,5]; lookat [0,0,0]; } }
pointLight (1, [1,1,1]) { position [0,0,10]; }
"""

PROPS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------------------------ helpers


def vector_cases(section: str) -> list[Any]:
    """One pytest param per vector case, or one skipped param when the vectors are absent."""
    if not VECTORS.exists():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no test vectors at {VECTORS}"))]
    return [pytest.param(c, id=c["id"]) for c in json.loads(VECTORS.read_text())[section]]


def num(x: float) -> str:
    """A BSDL number that reads back as exactly the same double (no exponent notation)."""
    r = repr(float(x))
    if "e" in r or "E" in r:
        r = format(Decimal(r), "f")
    return r


def vec(v) -> str:  # noqa: ANN001
    return "[" + ", ".join(num(c) for c in v) + "]"


def fn_args(a: dict[str, Any]) -> str:
    return f'"{a["function"]}", {num(a["start"])}, {num(a["end"])}, {num(a["step"])}'


def action_head(a: dict[str, Any]) -> str:
    return (f"action ({num(a['startframe'])}, {num(a['endframe'])}, {num(a.get('times', 1))}, "
            f"{num(a.get('wait', 0))})")


_COUNTER = iter(range(10**9))


def scene_of(directory: Path, body: str, header: str = HEADER) -> bsdl.Scene:
    """Write `header + body` to a fresh file in `directory` and parse it."""
    path = directory / f"scene{next(_COUNTER)}.bsdl3"
    path.write_text(header + body + "\n")
    return bsdl.parse(path)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """scene(body) -> parsed Scene, cached by text (for property tests that reuse scenes)."""
    directory = tmp_path_factory.mktemp("pose_scenes")
    cache: dict[str, bsdl.Scene] = {}

    def make(body: str, header: str = HEADER) -> bsdl.Scene:
        key = header + body
        if key not in cache:
            cache[key] = scene_of(directory, body, header)
        return cache[key]

    return make


def only_shape(posed):  # noqa: ANN001, ANN201
    assert len(posed.shapes) == 1, [s.path for s in posed.shapes]
    return posed.shapes[0]


def origin_of(m: np.ndarray) -> np.ndarray:
    return (m @ np.array([0.0, 0.0, 0.0, 1.0]))[:3]


def rodrigues(axis, degrees: float) -> np.ndarray:  # noqa: ANN001
    """The usual right-handed rotation matrix (column form), computed independently of bsdl."""
    n = np.asarray(axis, dtype=float)
    n = n / np.linalg.norm(n)
    a = math.radians(degrees)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    R = np.eye(4)
    R[:3, :3] = np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * (K @ K)
    return R


def translate(t) -> np.ndarray:  # noqa: ANN001
    m = np.eye(4)
    m[:3, 3] = t
    return m


def warned(messages, text: str) -> bool:  # noqa: ANN001
    return any(text in (m if isinstance(m, str) else m.format()) for m in messages)


# ------------------------------------------------------------------------ 1. the test vectors

# Where the default mode follows the spec's recommendation instead of the code the vectors
# reproduce: Q16 (validate `times` before truncating, so -0.5 is "negative -> 1", not infinite).
SCALAR_DEFAULT_MODE = {"times-minus-half": (1.0, "negative times -> 1")}


def move_scene_text(a: dict[str, Any]) -> str:
    return f"move {{ {action_head(a)} {{ direction ([1,0,0], {fn_args(a)}); }} sphere (1, [0,0,0]); }}"


@pytest.mark.parametrize("compat", [None, "booga"])
@pytest.mark.parametrize("case", vector_cases("scalar_cases"))
def test_scalar_case_ticks_as_move_translation(tmp_path: Path, case: dict[str, Any], compat: str | None) -> None:
    scene = scene_of(tmp_path, move_scene_text(case))
    posed = pose(scene, case["frame"], compat=compat)
    m = only_shape(posed).to_world
    expected, warning = case["ticks"], None
    if compat is None and case["id"] in SCALAR_DEFAULT_MODE:
        expected, warning = SCALAR_DEFAULT_MODE[case["id"]]
    assert abs(m[0, 3] - expected) <= EXACT, (case["id"], m[0, 3], expected)
    # Nothing else moves: the move translates by direction * ticks only.
    assert np.array_equal(m[:3, :3], np.eye(3)) and m[1, 3] == 0 and m[2, 3] == 0
    for w in [*(case.get("warnings") or []), *([warning] if warning else [])]:
        assert warned(posed.warnings, w), (w, posed.warnings)


@pytest.mark.parametrize("case", vector_cases("scalar_cases"))
def test_scalar_case_compute_value_as_tumble_parameter(tmp_path: Path, case: dict[str, Any]) -> None:
    """Tumble uses computeValue (no repetitions, no waits), clamped to [0,1]: along a straight
    degree-1 path from [0,0,0] to [1,0,0] the shape's x translation is that value."""
    curve = 'nurbs "curve" { uknots (1, 0, 1); vectors (2, [0,0,0], [1,0,0]); weights (2, 1, 1); }'
    body = (f"tumble {{ {action_head(case)} {{ tumblepath ({fn_args(case)}) {{ {curve} }} }} "
            "sphere (1, [0,0,0]); }")
    scene = scene_of(tmp_path, body)
    posed = pose(scene, case["frame"])
    m = only_shape(posed).to_world
    assert abs(m[0, 3] - min(max(case["computeValue"], 0.0), 1.0)) <= EXACT, (m[0, 3], case["computeValue"])
    times = 1 if case["times"] < 0 else math.trunc(case["times"])  # the default mode's validation (Q16 fixed)
    if times != 1 or case["wait"] > 0:
        assert warned(posed.warnings, "tumble ignores times")  # Q6


_MATRIX_ACTION_KEYS = {"startframe", "endframe", "times", "wait", "function", "start", "end", "step", "ticks",
                       "scalefactor", "direction", "alpha_degrees", "shearfactor", "axis", "center"}


def matrix_action_text(kind: str, a: dict[str, Any]) -> str:
    unknown = set(a) - _MATRIX_ACTION_KEYS
    assert not unknown, f"vector action has fields this test does not express: {unknown}"
    attrs = {
        "grow": lambda: f"scalefactor ({vec(a['scalefactor'])}, {fn_args(a)});",
        "move": lambda: f"direction ({vec(a['direction'])}, {fn_args(a)});",
        "turn": lambda: f"alpha ({num(a['alpha_degrees'])}, {fn_args(a)});",
        "shear": lambda: f"shearfactor ({vec(a['shearfactor'])}, {fn_args(a)});",
    }[kind]()
    if "axis" in a:
        attrs += f" axis {vec(a['axis'])};"
    if isinstance(a.get("center"), list):
        attrs += f" center {vec(a['center'])};"
    return f"{action_head(a)} {{ {attrs} }}"


def matrix_scene_text(case: dict[str, Any]) -> str:
    actions = case["actions"]
    starts = [a["startframe"] for a in actions]
    if len(set(starts)) == len(starts):
        # Distinct startframes: write them in reverse so the startframe sort (§4.2) is exercised.
        actions = list(reversed(actions))
    if "child_bounds" in case:
        lo, hi = case["child_bounds"]
        child = f"box ({vec(lo)}, {vec(hi)});"
    else:
        assert all(isinstance(a.get("center", [0]), list) for a in actions), "default centre needs child_bounds"
        child = "sphere (1, [0,0,0]);"
    return f"{case['kind']} {{ {' '.join(matrix_action_text(case['kind'], a) for a in actions)} {child} }}"


@pytest.mark.parametrize("compat", [None, "booga"])
@pytest.mark.parametrize("case", vector_cases("matrix_cases"))
def test_matrix_case(tmp_path: Path, case: dict[str, Any], compat: str | None) -> None:
    scene = scene_of(tmp_path, matrix_scene_text(case))
    m = only_shape(pose(scene, case["frame"], compat=compat)).to_world
    if compat == "booga":
        expected, tol = np.array(case["matrix_column_vector"]), EXACT
        np.testing.assert_allclose(to_booga(m), np.array(case["matrix_booga_row_vector"]), rtol=0, atol=EXACT)
    else:
        expected = np.array(case.get("matrix_column_vector_thesis_intent", case["matrix_column_vector"]))
        tol = CLOSE
    np.testing.assert_allclose(m, expected, rtol=0, atol=tol)


@pytest.mark.parametrize("case", vector_cases("matrix_cases"))
def test_matrix_case_action_ticks(tmp_path: Path, case: dict[str, Any]) -> None:
    """Each action's own ticks, seen through a move with the same timing and function."""
    for a in case["actions"]:
        m = only_shape(pose(scene_of(tmp_path, move_scene_text(a)), case["frame"])).to_world
        assert abs(m[0, 3] - a["ticks"]) <= EXACT, (a, m[0, 3])


def nurbs_text(knots: list[float], points: list[list[float]], weights: list[float]) -> str:
    return (f'nurbs "curve" {{ uknots ({", ".join(num(k) for k in knots)}); '
            f'vectors ({len(points)}, {", ".join(vec(p) for p in points)}); '
            f'weights ({len(weights)}, {", ".join(num(w) for w in weights)}); }}')


def tumble_scene_text(case: dict[str, Any]) -> str:
    a, c = case["action"], case["nurbs_input"]
    k, w = c["uknots_bsdl"], c["weights"]
    path = nurbs_text(k, c["path"], w)
    center = nurbs_text(k, c["center"], w)
    direction = nurbs_text(k, c["direction"], w)
    return (f"tumble {{ {action_head(a)} {{ tumblepath ({fn_args(a)}) {{ {path} }} "
            f"tumblecenter {{ {center} }} tumbledirection {{ {direction} }} }} box ([0,0,0], [1,1,1]); }}")


@pytest.mark.parametrize("compat", [None, "booga"])
@pytest.mark.parametrize("case", vector_cases("tumble_cases"))
def test_tumble_case(tmp_path: Path, case: dict[str, Any], compat: str | None) -> None:
    scene = scene_of(tmp_path, tumble_scene_text(case))
    posed = pose(scene, case["frame"], compat=compat)
    m = only_shape(posed).to_world
    tol = EXACT if compat == "booga" else CLOSE
    np.testing.assert_allclose(m, np.array(case["matrix_column_vector"]), rtol=0, atol=tol)
    assert not posed.warnings, posed.warnings


@pytest.mark.parametrize("case", vector_cases("nurbs_cases"))
def test_nurbs_case_as_tumble_path(tmp_path: Path, case: dict[str, Any]) -> None:
    """The NURBS vectors through a tumblepath with "id" on action (0, 1): at frame u the shape is
    moved by C(u) - C(0) (the path displacement is relative to the curve's point at u = 0)."""
    knots, (count, *points), (wcount, *weights) = case["uknots_bsdl"], case["vectors_bsdl"], case["weights_bsdl"]
    assert count == len(points) and wcount == len(weights)
    curve = nurbs_text(knots, points, weights)
    scene = scene_of(tmp_path, f'tumble {{ action (0, 1) {{ tumblepath ("id") {{ {curve} }} }} sphere (1, [0,0,0]); }}')
    at = {e["u"]: np.array(e["point"]) for e in case["evaluations"]}
    # C(0): a clamped curve starts at its first control point; outside the knot range BOOGA gives (0,0,0)
    c0 = at.get(0, np.array(points[0], dtype=float) if abs(knots[1]) < 1e-5 else np.zeros(3))
    for u, point in at.items():
        posed = pose(scene, u)
        m = only_shape(posed).to_world
        np.testing.assert_allclose(m[:3, 3], point - c0, rtol=0, atol=EXACT)
        np.testing.assert_array_equal(m[:3, :3], np.eye(3))
        for w in case.get("warnings") or []:
            assert warned(posed.warnings, w), posed.warnings


def cycle_scene_text(case: dict[str, Any]) -> str:
    actions = " ".join(f"{action_head(a)} {{ cycling ({fn_args(a)}); }}" for a in case["actions"])
    boxes = " ".join(f"box ([{10 * i}, 0, 0], [{10 * i + 1}, 1, 1]);" for i in range(case["children"]))
    return f"cycle {{ {actions} {boxes} }}"


@pytest.mark.parametrize("compat", [None, "booga"])
@pytest.mark.parametrize("case", vector_cases("cycle_cases"))
def test_cycle_case(tmp_path: Path, case: dict[str, Any], compat: str | None) -> None:
    scene = scene_of(tmp_path, cycle_scene_text(case))
    shape = only_shape(pose(scene, case["frame"], compat=compat))
    shown = int(shape.node.corner1[0]) // 10
    expected = case["index"]
    if compat is None and case["ticks"] < 0:
        # Q12 decided (bsdl/cycle.py): for K < 0 the default mode uses floor, so every slot is one
        # child wide; the vectors (and compat="booga") keep the code's truncation toward zero.
        expected = math.floor(case["ticks"] * case["children"]) % case["children"]
    assert shown == expected, (case["id"], shown, expected)
    assert np.array_equal(shape.to_world, np.eye(4))  # cycle sets no transform


# --------------------------------------------------------------------------- 2. properties


_PERIODIC_FUNCTIONS = ["triangle", "quad", "sqrt", "const", "id", "smoothstep", "sin"]


@PROPS
@given(
    fn=st.sampled_from(_PERIODIC_FUNCTIONS),
    S=st.integers(-5, 5),
    length=st.integers(1, 12),
    W=st.sampled_from([0, 2, 5]),
    eighths=st.integers(-800, 800),
    turns=st.integers(-2, 3),
)
def test_times_zero_repeats_every_period(scenes, fn, S, length, W, eighths, turns) -> None:  # noqa: ANN001
    """With times 0 the pose at f + k*P equals the pose at f, plus k times the gain of one run
    (0 for functions with f(end) = f(start)). Frames are multiples of 1/8 so that no frame lands
    within rounding of an epsilon threshold."""
    end = "0.05" if fn == "sin" else "1"
    E, P = S + length, length + W
    body = f'move {{ action ({S}, {E}, 0, {W}) {{ direction ([1,2,-3], "{fn}", 0, {end}, 0); }} sphere (1, [0,0,0]); }}'
    scene = scenes(body)
    f = eighths / 8
    a = pose(scene, f).shapes[0].to_world
    b = pose(scene, f + turns * P).shapes[0].to_world
    gain = pose(scene, E).shapes[0].to_world[:3, 3] - pose(scene, S).shapes[0].to_world[:3, 3]
    # sqrt(|2t - 1|) has an infinite slope at t = 1/2: a 1e-16 rounding of the phase there (the
    # original's own operation order, walker and plan alike) becomes ~1e-8 in the value.
    atol = 1e-6 if fn == "sqrt" else CLOSE
    np.testing.assert_allclose(b[:3, 3], a[:3, 3] + turns * gain, rtol=0, atol=atol)
    np.testing.assert_array_equal(b[:3, :3], a[:3, :3])


@PROPS
@given(
    fn=st.sampled_from(["id", "smoothstep", "triangle", "quad", "sqrt", "sin"]),
    S=st.sampled_from([-3, 0, 5]),
    length=st.sampled_from([2, 10]),
    W=st.sampled_from([0, 2.5]),
    times=st.sampled_from([0, 2, 3]),
)
def test_ticks_continuous_at_run_boundaries(scenes, fn, S, length, W, times) -> None:  # noqa: ANN001
    """Each run starts where the previous one ended ("continuous continuation"), at the start and
    end of every run and at the end of every pause."""
    end = "0.05" if fn == "sin" else "1"
    E, P = S + length, length + W
    body = (f'move {{ action ({S}, {E}, {times}, {W}) {{ direction ([1,0,0], "{fn}", 0, {end}, 0); }} '
            "sphere (1, [0,0,0]); }")
    scene = scenes(body)
    runs = range(-2, 4) if times == 0 else range(0, times + 1)
    delta = 1e-7
    for k in runs:
        for boundary in (S + k * P, E + k * P):
            left = pose(scene, boundary - delta).shapes[0].to_world[0, 3]
            right = pose(scene, boundary + delta).shapes[0].to_world[0, 3]
            assert abs(right - left) < 1e-3, (k, boundary, left, right)


_AXES = st.tuples(st.integers(-3, 3), st.integers(-3, 3), st.integers(-3, 3)).filter(lambda v: any(v))


@PROPS
@given(axis=_AXES, center=st.tuples(*[st.integers(-20, 20)] * 3), times=st.sampled_from([0, 1]),
       k=st.integers(-3, 3), compat=st.sampled_from([None, "booga"]))
def test_full_turn_returns_to_start(scenes, axis, center, times, k, compat) -> None:  # noqa: ANN001
    body = (f'turn {{ action (2, 12, {times}) {{ alpha (360, "id", 0, 1, 0); axis {vec(axis)}; center {vec(center)}; }} '
            "box ([-1,-2,-3], [4,5,6]); }")
    scene = scenes(body)
    frame = 2 + 10 * (k if times == 0 else max(k, 1))  # the end of a whole number of runs
    m = pose(scene, frame, compat=compat).shapes[0].to_world
    np.testing.assert_allclose(m, np.eye(4), rtol=0, atol=CLOSE)
    # and at the start too (ticks 0)
    np.testing.assert_allclose(pose(scene, 2, compat=compat).shapes[0].to_world, np.eye(4), rtol=0, atol=CLOSE)


_ANGLES = st.integers(1, 11).map(lambda i: 15 * i)  # non-zero and not 180: rotations about x, y do not commute


@PROPS
@given(ax=_ANGLES, ay=_ANGLES, x_first=st.booleans())
def test_actions_compose_in_startframe_order(scenes, ax, ay, x_first) -> None:  # noqa: ANN001
    """Two turns about x and y: the one with the smaller startframe acts first, whatever order
    the actions are written in (written here latest-first)."""
    sx, sy = (0, 5) if x_first else (5, 0)
    first, second = (f"action ({sy}, {sy + 1}) {{ alpha ({ay}); axis [0,1,0]; center [0,0,0]; }}",
                     f"action ({sx}, {sx + 1}) {{ alpha ({ax}); axis [1,0,0]; center [0,0,0]; }}")
    written = f"{first} {second}" if x_first else f"{second} {first}"  # latest startframe written first
    scene = scenes(f"turn {{ {written} box ([0,0,0], [1,2,3]); }}")
    m = pose(scene, 10).shapes[0].to_world
    Rx, Ry = rodrigues([1, 0, 0], ax), rodrigues([0, 1, 0], ay)
    expected, other = (Ry @ Rx, Rx @ Ry) if x_first else (Rx @ Ry, Ry @ Rx)
    np.testing.assert_allclose(m, expected, rtol=0, atol=CLOSE)
    assert not np.allclose(m, other, atol=1e-6)


def test_actions_with_equal_startframes_compose_in_written_order(tmp_path: Path) -> None:
    body = ("turn { action (0, 1) { alpha (90); axis [1,0,0]; center [0,0,0]; } "
            "action (0, 1) { alpha (90); axis [0,1,0]; center [0,0,0]; } box ([0,0,0], [1,2,3]); }")
    m = only_shape(pose(scene_of(tmp_path, body), 1)).to_world
    np.testing.assert_allclose(m, rodrigues([0, 1, 0], 90) @ rodrigues([1, 0, 0], 90), atol=CLOSE)


def test_nested_turn_and_move_compose_inner_first(tmp_path: Path) -> None:
    """turn { move { box } } moves, then turns; move { turn { box } } turns, then moves."""
    turn_action = "action (0, 1) { alpha (90); axis [0,0,1]; center [0,0,0]; }"
    move_action = "action (0, 1) { direction ([5,0,0]); }"
    turn_outer = f"turn {{ {turn_action} move {{ {move_action} box ([0,0,0], [1,1,1]); }} }}"
    move_outer = f"move {{ {move_action} turn {{ {turn_action} box ([0,0,0], [1,1,1]); }} }}"
    R, T = rodrigues([0, 0, 1], 90), translate([5, 0, 0])
    a = only_shape(pose(scene_of(tmp_path, turn_outer), 1)).to_world
    b = only_shape(pose(scene_of(tmp_path, move_outer), 1)).to_world
    np.testing.assert_allclose(a, R @ T, atol=CLOSE)
    np.testing.assert_allclose(b, T @ R, atol=CLOSE)
    np.testing.assert_allclose(origin_of(a), [0, 5, 0], atol=CLOSE)
    np.testing.assert_allclose(origin_of(b), [5, 0, 0], atol=CLOSE)


def test_zero_turn_axis(tmp_path: Path) -> None:
    """Q17: a zero axis is no rotation (with a warning); BOOGA's code gives cos(alpha) * I."""
    scene = scene_of(tmp_path, "turn { action (0, 1) { alpha (60); axis [0,0,0]; center [0,0,0]; } sphere (1, [0,0,0]); }")
    posed = pose(scene, 1)
    np.testing.assert_array_equal(only_shape(posed).to_world, np.eye(4))
    assert warned(posed.warnings, "zero axis")
    booga = only_shape(pose(scene, 1, compat="booga")).to_world
    np.testing.assert_allclose(booga, np.diag([0.5, 0.5, 0.5, 1.0]), atol=CLOSE)


def test_second_object_replaces_the_first(tmp_path: Path) -> None:
    """Q13: a single-child animation keeps the last object, with a warning."""
    scene = scene_of(tmp_path, "move { action (0, 1) { direction ([1,0,0]); } sphere (1, [0,0,0]); box ([0,0,0], [1,1,1]); }")
    assert warned(scene.warnings, "replaced by a later one")
    assert [s.type for s in pose(scene, 0.5).shapes] == ["box"]


def test_several_modelling_attributes_last_function_wins(tmp_path: Path) -> None:
    """Q14: the last attribute's function is used, and every kind flag stays set."""
    body = ('move { action (0, 10) { direction ([1,0,0], "id"); scalefactor ([2,2,2], "const", 0.5); } '
            "sphere (1, [0,0,0]); }")
    scene = scene_of(tmp_path, body)
    assert warned(scene.warnings, "several modelling attributes")
    for f in (0, 3, 10, 20):
        np.testing.assert_array_equal(only_shape(pose(scene, f)).to_world, translate([0.5, 0, 0]))


@pytest.mark.parametrize("body", [
    "move { action (0, 1) { alpha (90); axis [0,0,1]; } sphere (1, [0,0,0]); }",
    "turn { action (0, 1) { alpha (90); } sphere (1, [0,0,0]); }",  # turn needs alpha AND axis
    "shear { action (0, 1) { shearfactor ([1,0]); } sphere (1, [0,0,0]); }",  # shear needs shearfactor AND axis
    "grow { action (0, 1) { direction ([1,0,0]); } sphere (1, [0,0,0]); }",
])
def test_action_of_the_wrong_kind_is_skipped(tmp_path: Path, body: str) -> None:
    posed = pose(scene_of(tmp_path, body), 1)
    np.testing.assert_array_equal(only_shape(posed).to_world, np.eye(4))
    assert warned(posed.warnings, "not of type")


# A scene with every kind, nesting, default centres, a define used twice, and a cycle.
PURITY_SCENE = """
define spinner turn { action (0, 8, 0) { alpha (360, "smoothstep"); axis [0,0,1]; }
                      box ([0,0,0], [1,2,1]); }
grow { action (0, 10, 0, 2) { scalefactor ([2,1,1], "triangle"); }
  list {
    move { action (0, 6, 3, 1) { direction ([4,0,0], "quad", 0.5, 1); } spinner; }
    shear { action (1, 9, 0) { shearfactor ([0.5,0], "sin", 0, 0.1); axis [1,0,0]; } sphere (1, [0,3,0]); }
    spinner { translate [0,0,4]; }
  }
}
cycle { action (0, 3, 0) { cycling; } box ([5,0,0],[6,1,1]); sphere (1, [5,0,0]); cone (1, [5,0,0], 0.5, [5,0,1]); }
"""


@PROPS
@given(frames=st.lists(st.integers(-80, 160).map(lambda i: i / 4), min_size=2, max_size=12, unique=True),
       seed=st.integers(0, 2**16))
def test_pose_is_pure_in_any_order(scenes, frames, seed) -> None:  # noqa: ANN001
    scene = scenes(PURITY_SCENE)
    in_order = {f: pose(scene, f).hash for f in frames}
    shuffled = list(frames)
    random.Random(seed).shuffle(shuffled)
    cache: dict = {}
    assert {f: pose(scene, f, cache=cache).hash for f in shuffled} == in_order
    assert {f: pose(scene, f, cache=cache).hash for f in frames} == in_order  # again, same cache


def test_same_frame_twice_gives_same_hash_and_matrices(scenes) -> None:  # noqa: ANN001
    scene = scenes(PURITY_SCENE)
    a, b = pose(scene, 3.75), pose(scene, 3.75)
    assert a.hash == b.hash
    assert to_json(a) == to_json(b)
    assert len({pose(scene, f).hash for f in (0, 1.5, 3.75, 7)}) == 4  # and the scene does animate


@pytest.mark.integration
def test_pose_in_a_subprocess_gives_the_same_hash(tmp_path: Path) -> None:
    path = tmp_path / "purity.bsdl3"
    path.write_text(HEADER + PURITY_SCENE)
    frames = [-3.25, 0.0, 2.5, 11.75]
    here = [pose(bsdl.parse(path), f).hash for f in frames]
    code = ("import sys, bsdl; from bsdl.pose import pose; s = bsdl.parse(sys.argv[1]); "
            "print(' '.join(pose(s, float(f)).hash for f in sys.argv[2:]))")
    out = subprocess.run([sys.executable, "-c", code, str(path), *map(str, frames)], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.split() == here


# ----------------------------------------------------------------- 3. semantics from the spec


def test_animation_matrix_replaces_the_nodes_own_transform(tmp_path: Path) -> None:
    """Q7: a transform written on a move is overwritten by the animation (with a warning); the
    child's own transform is kept and acts first."""
    body = ("move { translate [100,0,0]; action (0, 10) { direction ([10,0,0]); } "
            "sphere (1, [0,0,0]) { translate [0,3,0]; } }")
    scene = scene_of(tmp_path, body)
    assert warned(scene.warnings, "replaced by the animation")
    m = only_shape(pose(scene, 5)).to_world
    np.testing.assert_array_equal(m, translate([5, 3, 0]))


def test_off_animation_keeps_its_own_transform(tmp_path: Path) -> None:
    body = "move { off; translate [7,0,0]; action (0, 10) { direction ([10,0,0]); } sphere (1, [0,0,0]); }"
    scene = scene_of(tmp_path, body)
    for f in (0, 5, 20):
        np.testing.assert_array_equal(only_shape(pose(scene, f)).to_world, translate([7, 0, 0]))


def test_off_outer_animation_does_not_stop_inner_ones(tmp_path: Path) -> None:
    body = ("move { off; action (0, 10) { direction ([10,0,0]); } "
            "move { action (0, 10) { direction ([0,10,0]); } sphere (1, [0,0,0]); } }")
    m = only_shape(pose(scene_of(tmp_path, body), 5)).to_world
    np.testing.assert_array_equal(m, translate([0, 5, 0]))


def test_cycle_and_morph_keep_their_own_transform(tmp_path: Path) -> None:
    body = ("cycle { translate [0,0,5]; action (0, 2, 0) { cycling; } box ([0,0,0],[1,1,1]); box ([2,0,0],[3,1,1]); }"
            "morph { translate [0,0,-5]; action (0, 10) { morphing (1); } sphere (1, [0,0,0]); sphere (3, [4,0,0]); }")
    scene = scene_of(tmp_path, body)
    assert not warned(scene.warnings, "replaced by the animation")
    posed = pose(scene, 1.5)
    assert [s.type for s in posed.shapes] == ["box", "sphere"]
    np.testing.assert_array_equal(posed.shapes[0].to_world, translate([0, 0, 5]))
    assert posed.shapes[0].node.corner1 == (2.0, 0.0, 0.0)  # K = 0.75 -> child 1 of 2
    np.testing.assert_array_equal(posed.shapes[1].to_world, translate([0, 0, -5]))


def test_default_centre_is_the_childs_box_centre_including_its_transform(tmp_path: Path) -> None:
    body = "turn { action (0, 1) { alpha (180); axis [0,0,1]; } sphere (1, [0,0,0]) { translate [3,1,0]; } }"
    m = only_shape(pose(scene_of(tmp_path, body), 1)).to_world
    np.testing.assert_allclose(origin_of(m), [3, 1, 0], atol=CLOSE)  # turned about its own centre
    np.testing.assert_allclose(m[:3, :3], rodrigues([0, 0, 1], 180)[:3, :3], atol=CLOSE)


@pytest.mark.parametrize("frame", [0.0, 2.5, 5.0, 7.25, 10.0])
def test_default_centre_of_nested_animation_has_no_lag(tmp_path: Path, frame: float) -> None:
    """Q8 fixed: the outer grow scales about the centre of its child's box *at this frame*, with
    the inner move already applied; so the moved sphere's centre is a fixed point of the grow."""
    body = ("grow { action (0, 10) { scalefactor ([3,3,3]); } "
            "move { action (0, 10) { direction ([10,0,0]); } sphere (1, [0,0,0]); } }")
    scene = scene_of(tmp_path, body)
    m = only_shape(pose(scene, frame)).to_world
    x = frame  # the move's translation at this frame
    s = 1 + 2 * frame / 10  # the grow's scale
    np.testing.assert_allclose(origin_of(m), [x, 0, 0], atol=CLOSE)
    np.testing.assert_allclose(m[:3, :3], s * np.eye(3), atol=CLOSE)
    # pose is pure: the answer is the same whatever was posed before
    pose(scene, 10 - frame)
    np.testing.assert_array_equal(only_shape(pose(scene, frame)).to_world, m)


CAMERA_LIST = """
list { translate [1,2,3];
  camera { perspective { eye [0,-10,0]; lookat [0,0,0]; up [0,0,1]; } }
  pointLight (1, [1,1,1]) { position [0,0,10]; }
  sphere (1, [0,0,0]);
}
"""


def test_cameras_and_lights_move_with_a_transformed_list(tmp_path: Path) -> None:
    scene = scene_of(tmp_path, CAMERA_LIST, header="using 3D;\n")
    posed = pose(scene, 0)
    np.testing.assert_allclose(posed.camera.eye, [1, -8, 3])
    np.testing.assert_allclose(posed.camera.lookat, [1, 2, 3])
    np.testing.assert_allclose(posed.camera.up, [0, 0, 1])
    np.testing.assert_allclose(posed.lights[0].position, [1, 2, 13])
    np.testing.assert_allclose(posed.camera.to_world[:3, 3], [1, -8, 3])


def test_compat_booga_cameras_and_lights_ignore_transforms(tmp_path: Path) -> None:
    scene = scene_of(tmp_path, CAMERA_LIST, header="using 3D;\n")
    posed = pose(scene, 0, compat="booga")
    np.testing.assert_allclose(posed.camera.eye, [0, -10, 0])
    np.testing.assert_allclose(posed.camera.lookat, [0, 0, 0])
    np.testing.assert_allclose(posed.lights[0].position, [0, 0, 10])
    np.testing.assert_allclose(posed.shapes[0].to_world, translate([1, 2, 3]))  # shapes still move


def test_cameras_and_lights_inside_an_animation_move_with_it(tmp_path: Path) -> None:
    body = ("move { action (0, 10) { direction ([0,0,10]); } list { "
            "camera { perspective { eye [0,-10,0]; lookat [0,0,0]; } } "
            "pointLight (1, [1,1,1]) { position [0,0,10]; } sphere (1, [0,0,0]); } }")
    scene = scene_of(tmp_path, body, header="using 3D;\n")
    posed = pose(scene, 5)
    np.testing.assert_allclose(posed.camera.eye, [0, -10, 5])
    np.testing.assert_allclose(posed.lights[0].position, [0, 0, 15])
    booga = pose(scene, 5, compat="booga")
    np.testing.assert_allclose(booga.camera.eye, [0, -10, 0])
    np.testing.assert_allclose(booga.lights[0].position, [0, 0, 10])


def test_shapes_in_document_pre_order_one_per_instance(tmp_path: Path) -> None:
    body = """
define pair list { sphere (1, [0,0,0]); box ([0,0,0], [1,1,1]); }
cone (1, [0,0,0], 0.5, [0,0,1]);
list { pair; cylinder (1, [0,0,0], [0,0,1]); pair { translate [0,0,9]; } }
torus (2, 0.5, [0,0,0], [0,0,1]);
"""
    posed = pose(scene_of(tmp_path, body), 0)
    assert [s.type for s in posed.shapes] == ["cone", "sphere", "box", "cylinder", "sphere", "box", "torus"]
    assert [s.path for s in posed.shapes] == ["cone", "list/pair/list/sphere", "list/pair/list/box", "list/cylinder",
                                              "list/pair/list/sphere", "list/pair/list/box", "torus"]
    assert posed.shapes[1].node is posed.shapes[4].node  # one shared definition
    np.testing.assert_array_equal(posed.shapes[1].to_world, np.eye(4))
    np.testing.assert_array_equal(posed.shapes[4].to_world, translate([0, 0, 9]))


def test_define_instances_share_one_animation_state(tmp_path: Path) -> None:
    """Q25: all instances of a defined animation move in sync (each with its own placement)."""
    body = ("define slider move { action (0, 10) { direction ([10,0,0]); } sphere (1, [0,0,0]); }"
            "slider; slider { translate [0,5,0]; }")
    posed = pose(scene_of(tmp_path, body), 4)
    np.testing.assert_array_equal(posed.shapes[0].to_world, translate([4, 0, 0]))
    np.testing.assert_array_equal(posed.shapes[1].to_world, translate([4, 5, 0]))


def test_bbox_is_the_aabb_of_the_eight_transformed_corners(tmp_path: Path) -> None:
    body = ("box ([0,0,0], [1,2,3]) { scale [2,1,1]; rotate (30, [0,0,1]); translate [1,-1,4]; }"
            "sphere (2, [1,1,1]) { scale [1,2,3]; }")
    posed = pose(scene_of(tmp_path, body), 0)
    box, sphere = posed.shapes
    corners = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 2) for z in (0, 3)])
    world = corners @ box.to_world.T
    np.testing.assert_allclose(box.bbox_min, world[:, :3].min(axis=0), atol=EXACT)
    np.testing.assert_allclose(box.bbox_max, world[:, :3].max(axis=0), atol=EXACT)
    # the transform is the one written: scale, then rotate, then translate
    np.testing.assert_allclose(box.to_world, translate([1, -1, 4]) @ rodrigues([0, 0, 1], 30) @ np.diag([2, 1, 1, 1]),
                               atol=CLOSE)
    # a sphere's local box is centre +- r, then transformed
    np.testing.assert_allclose(sphere.bbox_min, [-1, -2, -3], atol=EXACT)
    np.testing.assert_allclose(sphere.bbox_max, [3, 6, 9], atol=EXACT)


def test_bbox_follows_the_animation(tmp_path: Path) -> None:
    body = "turn { action (0, 1) { alpha (45); axis [0,0,1]; center [0,0,0]; } box ([0,0,0], [1,1,1]); }"
    shape = only_shape(pose(scene_of(tmp_path, body), 1))
    h = math.sqrt(0.5)
    np.testing.assert_allclose(shape.bbox_min, [-h, 0, 0], atol=CLOSE)
    np.testing.assert_allclose(shape.bbox_max, [h, 2 * h, 1], atol=CLOSE)


def test_texture_precedence_deepest_wins(tmp_path: Path) -> None:
    body = """
define red matte { diffuse [0.5,0.1,0.1]; }
define green matte { diffuse [0.1,0.5,0.1]; }
define blue matte { diffuse [0.1,0.1,0.5]; }
define ball sphere (1, [0,0,0]) { green; }
define plain sphere (1, [0,0,0]);
list { red;
  sphere (2, [0,0,0]) { blue; }
  box ([0,0,0], [1,1,1]);
  ball { blue; }
  plain { blue; }
}
cone (1, [0,0,0], 0.5, [0,0,1]);
"""
    posed = pose(scene_of(tmp_path, body), 0)
    diffuse = [s.material.materials[-1].diffuse if s.material else None for s in posed.shapes]
    assert diffuse == [(0.1, 0.1, 0.5),  # own texture beats the list's
                       (0.5, 0.1, 0.1),  # inherits the list's
                       (0.1, 0.5, 0.1),  # the definition's own texture beats the instance's
                       (0.1, 0.1, 0.5),  # an untextured definition takes the instance's
                       None]  # no texture on the path
    record = to_json(posed)["shapes"]
    assert record[0]["material"]["diffuse"] == [0.1, 0.1, 0.5]
    assert record[4]["material"] == {"type": "background"}


def test_multiobject_replicas(tmp_path: Path) -> None:
    body = "multiobject (2, [1,0,0], 3, [0,2,0]) { box ([0,0,0], [0.5,0.5,0.5]) { translate [0,0,7]; } }"
    posed = pose(scene_of(tmp_path, body), 0)
    origins = [tuple(origin_of(s.to_world)) for s in posed.shapes]
    assert origins == [(0, 0, 7), (1, 0, 7), (0, 2, 7), (1, 2, 7), (0, 4, 7), (1, 4, 7)]
    assert len({s.path for s in posed.shapes}) == 6


def test_level_of_detail_uses_the_first_child(tmp_path: Path) -> None:
    body = "levelOfDetail (10, 20) { cone (1, [0,0,0], 0.5, [0,0,1]); cylinder (1, [0,0,0], [0,0,1]); sphere; }"
    posed = pose(scene_of(tmp_path, body), 0)
    assert [s.type for s in posed.shapes] == ["cone"]


@pytest.mark.parametrize(("frame", "radius", "center"), [(0, 1, 0), (5, 2, 2), (10, 3, 4), (20, 3, 4), (2.5, 1.5, 1)])
def test_morph_interpolates_two_spheres(tmp_path: Path, frame: float, radius: float, center: float) -> None:
    body = 'morph { action (0, 10) { morphing (1, "id", 0, 1, 0); } sphere (1, [0,0,0]); sphere (3, [4,0,0]); }'
    shape = only_shape(pose(scene_of(tmp_path, body), frame))
    assert shape.type == "sphere"
    assert shape.node.radius == pytest.approx(radius, abs=EXACT)
    assert shape.node.center == pytest.approx((center, 0, 0), abs=EXACT)
    np.testing.assert_allclose(shape.bbox_min, [center - radius, -radius, -radius], atol=EXACT)


# ------------------------------------------------------------------- 4. the animated corpus

_ANIMATION_KEYWORD = re.compile(r"\b(grow|move|turn|shear|tumble|cycle|morph)\s*\{")


def animated_corpus() -> list[Any]:
    if not CORPUS.is_dir():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no corpus at {CORPUS}"))]
    found = set((CORPUS / "animation").glob("*.bsdl3")) if (CORPUS / "animation").is_dir() else set()
    for path in CORPUS.rglob("*.bsdl3"):
        if _ANIMATION_KEYWORD.search(path.read_text(errors="replace")):
            found.add(path)
    return [pytest.param(p, id=str(p.relative_to(CORPUS))) for p in sorted(found)]


CORPUS_FRAMES = parse_frames("0:100:0.5")


@pytest.mark.parametrize("path", animated_corpus())
def test_animated_corpus_scene_poses_at_every_frame(path: Path) -> None:
    scene = bsdl.parse(path)
    hashes = set()
    for compat in (None, "booga"):
        cache: dict = {}
        for f in CORPUS_FRAMES:
            posed = pose(scene, f, compat=compat, cache=cache)
            for s in posed.shapes:
                assert np.all(np.isfinite(s.to_world)), (f, s.path)
                if s.type != "nullobject":  # listed, as the original lists it, with no box
                    assert np.all(np.isfinite(s.bbox_min)) and np.all(np.isfinite(s.bbox_max)), (f, s.path)
            if posed.camera is not None:
                assert np.all(np.isfinite(posed.camera.to_world)), f
            for light in posed.lights:
                assert np.all(np.isfinite(light.to_world)), f
            if compat is None:
                hashes.add(posed.hash)
    if path.parent.name == "animation":
        assert len(hashes) > 1, "an animation scene that does not animate"


# -------------------------------------------------------------------------------- 5. the CLI


@pytest.fixture
def cli_scene(tmp_path: Path) -> Path:
    path = tmp_path / "cli.bsdl3"
    path.write_text(HEADER + 'define red matte { diffuse [0.5,0.1,0.1]; }\n'
                    'move { action (0, 2) { direction ([2,0,0]); } sphere (1, [0,0,0]) { red; } }\n')
    return path


def test_cli_pose_json_lines(cli_scene: Path) -> None:
    result = CliRunner().invoke(cli_main, ["pose", str(cli_scene), "--frames", "0:2:0.5", "--json"])
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 4
    assert [d["frame"] for d in lines] == [0.0, 0.5, 1.0, 1.5]
    for d in lines:
        assert {"frame", "camera", "lights", "shapes", "hash"} <= set(d)
        assert {"type", "eye", "lookat", "up", "fov_deg", "resolution", "background", "to_world"} <= set(d["camera"])
        assert np.array(d["camera"]["to_world"]).shape == (4, 4)
        assert len(d["lights"]) == 1 and {"type", "to_world"} <= set(d["lights"][0])
        (shape,) = d["shapes"]
        assert {"type", "path", "params", "to_world", "bbox", "material"} <= set(shape)
        assert set(shape["bbox"]) == {"min", "max"}
        assert shape["type"] == "sphere" and shape["params"]["radius"] == 1.0
        assert shape["material"]["diffuse"] == [0.5, 0.1, 0.1]
        assert shape["to_world"][0][3] == pytest.approx(d["frame"])
        assert shape["bbox"]["min"] == pytest.approx([d["frame"] - 1, -1, -1])
    assert len({d["hash"] for d in lines}) == 4
    # the same hash as the Python API
    scene = bsdl.parse(cli_scene)
    assert [d["hash"] for d in lines] == [pose(scene, f).hash for f in (0, 0.5, 1, 1.5)]


@pytest.mark.integration
def test_cli_console_script_runs(cli_scene: Path) -> None:
    exe = Path(sys.executable).with_name("render-anim")
    if not exe.exists():
        pytest.skip(f"no console script at {exe}")
    out = subprocess.run([str(exe), "pose", str(cli_scene), "--frame", "1.5", "--json"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    (line,) = out.stdout.splitlines()
    assert json.loads(line)["shapes"][0]["to_world"][0][3] == 1.5


@pytest.mark.parametrize(("spec", "message"), [("0:2:0", "step must not be 0"), ("abc", "'abc' is not a number"),
                                               ("5:5", "is empty"), ("1:2:3:4", "neither a frame nor"),
                                               ("", "empty frame spec")])
def test_cli_bad_frame_spec_exits_2_with_a_message(cli_scene: Path, spec: str, message: str) -> None:
    result = CliRunner().invoke(cli_main, ["pose", str(cli_scene), "--frames", spec, "--json"])
    assert result.exit_code == 2
    assert "--frames" in result.stderr and message in result.stderr, result.stderr
    assert "Traceback" not in result.output
    assert result.stdout == ""


def test_cli_frame_and_frames_are_mutually_exclusive(cli_scene: Path) -> None:
    both = CliRunner().invoke(cli_main, ["pose", str(cli_scene), "--frame", "1", "--frames", "0:2"])
    assert both.exit_code == 2 and "exactly one" in both.stderr
    neither = CliRunner().invoke(cli_main, ["pose", str(cli_scene)])
    assert neither.exit_code == 2 and "exactly one" in neither.stderr


def test_cli_pose_text_output(cli_scene: Path) -> None:
    result = CliRunner().invoke(cli_main, ["pose", str(cli_scene), "--frame", "1"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("frame 1  hash ")
    assert "sphere" in result.stdout


def test_hash_does_not_depend_on_what_was_read_first() -> None:
    """The plan's fast hash must equal itself whether or not the shapes were materialised first
    (the CLI reads the JSON before the hash, the farm only the hash)."""
    scene = bsdl.parse(Path(__file__).resolve().parents[2] / "scenes" / "swing.bsdl3")
    for f in (0.0, 3.5):
        a = pose(scene, f)
        b = pose(scene, f)
        _ = b.shapes, to_json(b)
        assert a.hash == b.hash
