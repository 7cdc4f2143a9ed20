"""BSL's built-ins (bsl-reference.md §9), operators (§4.3), statements (§3.3), scoping (§5), nested
programs (§6.3) and the float32 `Col` (§7.3), through whole programs: each function once with constant
arguments (folded by the compiler) and once with arguments that differ per point (the context's
`WPos`, `WNorm`, `Eye`), against values computed by hand or with Python's math."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bsl_host import TestHost, colour, m, program, run, write  # noqa: I001 - activates the backend first

from materials.bsl import BSLTypeError
from materials.bsl.images import bsl_texel_np

NAN, INF = math.nan, math.inf
E = math.e
P1 = (1.3, -2.7, 0.25)
DNOISE_HALF = (0.614776611328125, 0.36246681213378906, 0.57111549377441406)
CHAOS_HALF = (0.61170272827148442, 0.57327415466308596, 0.51530298233032223, 0.52651138305664058,
              0.52863679655136597, 0.52795288850717459, 0.52854548523502964, 0.53192681074142456)


def close(got, expected, rtol=2e-7) -> None:
    expected = np.broadcast_to(np.asarray(expected, dtype=np.float64).astype(np.float32), np.shape(got))
    np.testing.assert_allclose(got, expected, rtol=rtol, atol=1e-30, equal_nan=True)


def lit(value) -> str:
    """A BSL literal for a real or a vector constant."""
    if isinstance(value, tuple):
        return "[" + ", ".join(lit(v) for v in value) + "]"
    return f"({value!r})" if value < 0 or (value == 0 and math.copysign(1, value) < 0) else repr(float(value))


# (call template, argument kinds, arguments, expected): R real, V vector, C a real that must be constant.
FUNCTIONS = [
    ("sin({})", "R", (30.0,), 0.5),
    ("sin({})", "R", (-90.0,), -1.0),
    ("cos({})", "R", (60.0,), math.cos(math.radians(60.0))),
    ("tan({})", "R", (45.0,), math.tan(45.0 * math.pi / 180.0)),
    ("asin({})", "R", (0.5,), math.asin(0.5) * 180.0 / math.pi),
    ("asin({})", "R", (2.0,), NAN),
    ("acos({})", "R", (0.5,), math.acos(0.5) * 180.0 / math.pi),
    ("atan({})", "R", (1.0,), 45.0),
    ("sqrt({})", "R", (2.0,), math.sqrt(2.0)),
    ("sqrt({})", "R", (-1.0,), NAN),
    ("exp({})", "R", (1.0,), E),
    ("log({})", "R", (1000.0,), 3.0),  # log10
    ("log({})", "R", (0.0,), -INF),
    ("log({})", "R", (-1.0,), NAN),
    ("ln({})", "R", (E,), 1.0),
    ("ln({})", "R", (-1.0,), NAN),
    ("abs({})", "R", (-2.5,), 2.5),
    ("min({}, {})", "RR", (3.0, 1.0), 3.0),  # the first argument
    ("max({}, {})", "RR", (1.0, 3.0), 1.0),
    ("mod({}, {})", "RR", (-5.0, 3.0), 1.0),
    ("mod({}, {})", "RR", (5.0, -3.0), 2.0),
    ("mod({}, {})", "RR", (-5.0, -3.0), -5.0),
    ("mod({}, {})", "RR", (5.5, 2.0), 1.5),
    ("mod({}, {})", "RR", (7.0, 0.0), 7.0),  # x86: the int conversion of inf gives INT_MIN, the result is a
    ("floor({})", "R", (-2.0,), -3.0),
    ("floor({})", "R", (-1.5,), -2.0),
    ("floor({})", "R", (2.7,), 2.0),
    ("floor({})", "R", (-0.0,), 0.0),
    ("simplefloor({})", "R", (-2.0,), -3.0),
    ("simplefloor({})", "R", (3.5,), 3.0),
    ("frac({})", "R", (-1.3,), -1.3 + 1.0),
    ("frac({})", "R", (2.25,), 0.25),
    ("clamp({}, {}, {})", "RRR", (5.0, 0.0, 1.0), 1.0),
    ("clamp({}, {}, {})", "RRR", (-1.0, 0.0, 1.0), 0.0),
    ("clamp({}, {}, {})", "RRR", (0.5, 0.0, 1.0), 0.5),
    ("step({}, {})", "RR", (2.0, 1.0), 1.0),  # x first
    ("step({}, {})", "RR", (1.0, 2.0), 0.0),
    ("step({}, {})", "RR", (1.0, 1.0), 1.0),
    ("pulse({}, {}, {})", "RRR", (0.5, 0.0, 1.0), 1.0),
    ("pulse({}, {}, {})", "RRR", (1.0, 0.0, 1.0), 0.0),
    ("pulse({}, {}, {})", "RRR", (-1.0, 0.0, 1.0), 0.0),
    ("pulse({}, {}, {})", "RRR", (0.5, 1.0, 0.0), -1.0),  # b <= x < a
    ("smoothstep({}, {}, {})", "RRR", (0.25, 0.0, 1.0), 0.15625),  # x first
    ("smoothstep({}, {}, {})", "RRR", (-1.0, 0.0, 1.0), 0.0),
    ("smoothstep({}, {}, {})", "RRR", (2.0, 0.0, 1.0), 1.0),
    ("smoothstep({}, {}, {})", "RRR", (3.0, 2.0, 4.0), 0.5),
    ("noise({})", "V", ((0.0, 0.0, 0.0),), 0.74066162109375),
    ("noise({})", "V", ((0.5, 0.5, 0.5),), 0.614776611328125),
    ("noise({})", "V", (P1,), 0.50095996992333303),
    *[("chaos({}, {})", "VC", ((0.5, 0.5, 0.5), float(k)), CHAOS_HALF[k - 1]) for k in range(1, 9)],
    ("chaos({}, {})", "VC", (P1, 6.0), 0.53737551921535742),
    ("chaos({}, {})", "VC", (P1, 0.0), 0.0),
    ("getx({})", "V", ((1.0, 2.0, 3.0),), 1.0),
    ("gety({})", "V", ((1.0, 2.0, 3.0),), 2.0),
    ("getz({})", "V", ((1.0, 2.0, 3.0),), 3.0),
    ("length({})", "V", ((3.0, 4.0, 12.0),), 13.0),
    ("distance({}, {})", "VV", ((1.0, 1.0, 1.0), (4.0, 5.0, 1.0)), 5.0),
    ("normalize({})", "V", ((0.0, 3.0, 4.0),), (0.0, 0.6, 0.8)),
    ("normalize({})", "V", ((0.0, 0.0, 0.0),), (0.0, 0.0, 0.0)),  # BOOGA warns and uses [0,0,0]
    ("normalize({})", "V", ((0.0, 0.0, 1e-6),), (0.0, 0.0, 0.0)),  # shorter than EPSILON
    ("faceforward({}, {})", "VV", ((0.0, 0.0, 1.0), (0.0, 0.6, 0.8)), (-0.0, -0.0, -1.0)),
    ("faceforward({}, {})", "VV", ((0.0, 0.0, 1.0), (0.0, 0.6, -0.8)), (0.0, 0.0, 1.0)),
    ("cmult({}, {})", "VV", ((1.0, 2.0, 3.0), (0.5, -1.0, 2.0)), (0.5, -2.0, 6.0)),
    ("mix({}, {}, {})", "VVR", ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0), 0.25), (0.25, 0.5, 0.75)),
    ("mix({}, {}, {})", "VVR", ((1.0, 1.0, 1.0), (3.0, 5.0, 7.0), 1.5), (4.0, 7.0, 10.0)),
]

CONTEXT_VECTORS = ("WPos", "WNorm", "Eye")


def _sources(template: str, kinds: str, args: tuple) -> tuple[str, str, dict]:
    """The call with literal arguments, the call with per-point arguments, and the context that
    gives those per-point arguments their values."""
    const_call = template.format(*(lit(a) for a in args))
    vectors = [a for a, k in zip(args, kinds, strict=True) if k == "V"]
    names = iter(CONTEXT_VECTORS)
    context = {}
    parts = []
    real_holder = CONTEXT_VECTORS[len(vectors)]
    reals = iter("xyz")
    real_values = [0.0, 0.0, 0.0]
    for a, k in zip(args, kinds, strict=True):
        if k == "V":
            name = next(names)
            context[name] = a
            parts.append(name)
        elif k == "C":
            parts.append(lit(a))
        else:
            axis = next(reals)
            real_values["xyz".index(axis)] = a
            parts.append(f"get{axis}({real_holder})")
    if any(k == "R" for k in kinds):
        context[real_holder] = tuple(real_values)
    return const_call, template.format(*parts), context


def _wrap(call: str, vector_result: bool) -> str:
    return f"surface t() {{ Col = {call}; }}" if vector_result else f"surface t() {{ Col = [{call}, 0, 0]; }}"


def _run_with_context(prog, context: dict, lanes: int = 3) -> np.ndarray:
    wpos = context.get("WPos", (0.0, 0.0, 1.0))
    return run(prog, TestHost(), wpos=[wpos] * lanes, wnorm=context.get("WNorm", (0.0, 0.0, 1.0)),
               eye=context.get("Eye", (0.0, 0.0, 5.0)), rdir=(0.0, 0.0, -1.0))


@pytest.mark.parametrize(("template", "kinds", "args", "expected"), FUNCTIONS,
                         ids=[f"{c[0].split('(')[0]}-{i}" for i, c in enumerate(FUNCTIONS)])
def test_function_constant_and_per_point(tmp_path, template, kinds, args, expected) -> None:
    vector_result = isinstance(expected, tuple)
    want = expected if vector_result else (expected, 0.0, 0.0)
    const_call, point_call, context = _sources(template, kinds, args)
    folded = program(tmp_path, _wrap(const_call, vector_result))
    assert not folded.warnings
    close(_run_with_context(folded, {}), want)
    per_point = program(tmp_path, _wrap(point_call, vector_result))
    assert not per_point.warnings
    close(_run_with_context(per_point, context), want)


def test_function_values_differ_per_lane(tmp_path) -> None:
    xs = [-2.0, -1.5, -0.3, 0.0, 0.7, 2.0, 30.0, 1000.0]
    src = "surface t() { real x; x = getx(WPos); Col = [floor(x), frac(x), mod(x, 0.75)]; }"
    got = colour(tmp_path, src, wpos=[(x, 1.0, 1.0) for x in xs])

    def mod(a, b):
        r = a - b * math.trunc(a / b)
        return r + b if r < 0 else r

    close(got, [(math.trunc(x) - 1 if x < 0 else math.trunc(x), x - math.trunc(x), mod(x, 0.75)) for x in xs])
    src = "surface t() { real x; x = getx(WPos); Col = [sin(x), log(abs(x) + 1), sqrt(abs(x))]; }"
    got = colour(tmp_path, src, wpos=[(x, 1.0, 1.0) for x in xs])
    close(got, [(math.sin(math.radians(x)), math.log10(abs(x) + 1), math.sqrt(abs(x))) for x in xs], rtol=1e-6)


def test_min_max_never_evaluate_the_second_argument(tmp_path) -> None:
    src = "surface t() { real y; Col = [min(2, y = 5), max(getx(WPos), y = 5), y]; }"
    close(colour(tmp_path, src, wpos=[(7.0, 0.0, 0.0)]), (2.0, 7.0, 0.0))


def test_print_returns_its_argument_with_a_warning(tmp_path) -> None:
    prog = program(tmp_path, "surface t() { Col = print([getx(WPos), 2, 3]) + [print(1), 0, 0]; }")
    assert any("print" in w.message for w in prog.warnings)
    close(run(prog, wpos=[(5.0, 0.0, 0.0)]), (6.0, 2.0, 3.0))
    close(colour(tmp_path, "surface t() { real z; Col = [print(z = 4), z, 0]; }"), (1.0, 4.0, 0.0))


def test_rand_per_lane_and_at_parse_time(tmp_path) -> None:
    values = [0.1, 0.25, 0.75, 0.9]
    host = TestHost(random=values)
    got = colour(tmp_path, "surface t() { Col = [rand(), 0, 0]; }", host=host, wpos=[(0, 0, 1)] * 4)
    close(got[:, 0], values)
    assert host.random_sites  # drawn at run time, not folded
    # a parameter default is evaluated at parse time: the original's first draw (§6.6)
    prog = program(tmp_path, "surface t(r = rand()) { Col = [r, 0, 0]; }")
    assert prog.params["r"] == 0.20501007820990225


def test_setx_setz_and_sety_does_nothing(tmp_path) -> None:
    src = ("surface t() { vector v = [1, 2, 3]; real r; r = setx(v, 9) + sety(v, 5) + setz(v, getx(WPos));"
           " Col = v + [0, r, 0]; }")
    close(colour(tmp_path, src, wpos=[(7.0, 0.0, 1.0), (-1.0, 0.0, 1.0)]), [(9.0, 5.0, 7.0), (9.0, 5.0, -1.0)])
    # on a context variable: the point moves
    src = "surface t() { setx(WPos, 4); setz(WPos, gety(WPos)); Col = WPos; }"
    close(colour(tmp_path, src, wpos=[(1.0, 2.0, 3.0)]), (4.0, 2.0, 2.0))


def test_getnormal(tmp_path) -> None:
    host = TestHost(centre=(0.0, 0.0, 0.0))
    close(colour(tmp_path, "surface t() { Col = getnormal([0, 0, 2]); }", host=host), (0.0, 0.0, 1.0))
    close(colour(tmp_path, "surface t() { Col = getnormal(WPos); }", host=host, wpos=[(0, 3, 4), (2, 0, 0)]),
          [(0.0, 0.6, 0.8), (1.0, 0.0, 0.0)])


# ---------------------------------------------------------------------- lighting (§9.4)


def f32(x) -> np.float32:
    return np.float32(x)


def test_diffuse_constant_and_per_point(tmp_path) -> None:
    # p = (0,0,1), N = (0,0,1); lights: one at 45 degrees, one straight above, one below the surface
    lights = [((10.0, 0.0, 11.0), (1.0, 0.5, 0.25), 1.0), ((0.0, 0.0, 3.0), (0.5, 0.5, 0.5), 1.0),
              ((0.0, 0.0, -5.0), (9.0, 9.0, 9.0), 1.0)]
    c = f32(1.0 / math.sqrt(2.0))
    d = np.array([f32(1.0) * c, f32(0.5) * c, f32(0.25) * c], dtype=np.float32) + np.float32(0.5)
    k = np.array([0.8, 0.6, 0.4], dtype=np.float32)
    for src in ("surface t() { Col = diffuse([.8, .6, .4]); }",
                "surface t() { Col = diffuse([.8, .6, .4] + 0 * WPos); }"):
        prog = program(tmp_path, src)
        assert prog.lit
        got = colour(tmp_path, src, host=TestHost(lights), wpos=[(0.0, 0.0, 1.0)] * 2, wnorm=(0.0, 0.0, 1.0))
        close(got, k * d, rtol=1e-6)


def test_sdiffuse_and_sspecular_skip_blocked_lights(tmp_path) -> None:
    lights = [((0.0, 0.0, 10.0), (1.0, 1.0, 1.0), 1.0), ((0.0, 0.0, 20.0), (0.5, 0.5, 0.5), 1.0)]
    for blocked, want in (((), 1.5), ((0,), 0.5), ((0, 1), 0.0)):
        host = TestHost(lights, blocked=blocked)
        got = colour(tmp_path, "surface t() { Col = sdiffuse([1, 1, 1]); }", host=host, wnorm=(0, 0, 1))
        close(got, (want,) * 3)
        assert host.visible_calls == 2
        got = colour(tmp_path, "surface t() { Col = sspecular([1, 1, 1], 3); }", host=TestHost(lights, blocked=blocked),
                     wnorm=(0, 0, 1), eye=(0.0, 0.0, 5.0))
        close(got, (want,) * 3)
    # the unshadowed variants never ask
    host = TestHost(lights, blocked=(0, 1))
    got = colour(tmp_path, "surface t() { Col = diffuse([1, 1, 1]) + specular([1, 1, 1], 3); }", host=host,
                 wnorm=(0, 0, 1))
    close(got, (3.0,) * 3)
    assert host.visible_calls == 0


def test_specular_takes_the_absolute_value(tmp_path) -> None:
    lights = [((0.0, 0.0, 10.0), (1.0, 1.0, 1.0), 1.0)]  # L = N = (0,0,1): r = (0,0,1)
    src = "surface t() { Col = specular([1, .5, .25], 2); }"
    # viewer at (3,0,5) from (0,0,1): v = (.6, 0, .8), r.v = .8
    close(colour(tmp_path, src, host=TestHost(lights), wnorm=(0, 0, 1), eye=(3.0, 0.0, 5.0)),
          np.array([1, .5, .25], dtype=np.float32) * f32(0.8 ** 2), rtol=1e-6)
    # viewer below the surface: r.v = -1, |r.v|^2 = 1
    close(colour(tmp_path, src, host=TestHost(lights), wnorm=(0, 0, 1), eye=(0.0, 0.0, -5.0)),
          (1.0, 0.5, 0.25))
    # per-point power
    src = "surface t() { Col = specular([1, 1, 1], getx(WPos) + 2); }"
    close(colour(tmp_path, src, host=TestHost(lights), wpos=[(0.0, 0.0, 1.0)], wnorm=(0, 0, 1), eye=(3.0, 0.0, 5.0)),
          (f32(0.8 ** 2),) * 3, rtol=1e-6)


def test_ambient_and_phong(tmp_path) -> None:
    lights = [((0.0, 0.0, 10.0), (1.0, 1.0, 1.0), 1.0)]
    host = TestHost(lights, ambient=(0.1, 0.2, 0.3))
    got = colour(tmp_path, "surface t() { Col = ambient([1, .5, 2]); }", host=host)
    close(got, np.array([1, .5, 2], dtype=np.float32) * np.array([.1, .2, .3], dtype=np.float32))
    got = colour(tmp_path, "surface t() { Col = ambient(WPos); }", host=host, wpos=[(1.0, 2.0, 3.0)])
    close(got, np.array([1, 2, 3], dtype=np.float32) * np.array([.1, .2, .3], dtype=np.float32))
    # phong = ka A + kd D + ks S, D = 1 (N = L), S = |r.v|^p = .8^3
    got = colour(tmp_path, "surface t() { Col = phong([1, 1, 1], [.5, .5, .5], [.25, .25, .25], 3); }", host=host,
                 wnorm=(0, 0, 1), eye=(3.0, 0.0, 5.0))
    a = np.array([.1, .2, .3], dtype=np.float32)
    close(got, (a + np.float32(0.5)) + np.float32(0.25) * f32(0.8 ** 3), rtol=1e-6)


def test_lighting_in_a_parameter_default_sees_no_lights(tmp_path) -> None:
    prog = program(tmp_path, "surface t(color c = diffuse([1, 1, 1])) { Col = c; }")
    close(run(prog, TestHost([((0.0, 0.0, 10.0), (1.0, 1.0, 1.0), 1.0)])), (0.0, 0.0, 0.0))


def test_trace_hit_and_miss(tmp_path) -> None:
    src = "surface t() { Col = [.2, .3, .4]; Col = trace(WPos, RDir); }"
    prog = program(tmp_path, src)
    assert prog.traces
    close(run(prog, TestHost()), (0.2, 0.3, 0.4))  # a miss: the current Col, not the background
    close(run(prog, TestHost(trace_colour=(1.0, 0.0, 0.5))), (1.0, 0.0, 0.5))
    # only the lanes that run the trace see it
    src = "surface t() { Col = [.2, .3, .4]; if (getx(WPos) > 0) Col = trace(WPos, [0, 0, 2]); }"
    host = TestHost(trace_colour=(1.0, 1.0, 1.0))
    close(colour(tmp_path, src, host=host, wpos=[(1.0, 0, 0), (-1.0, 0, 0)]), [(1, 1, 1), (0.2, 0.3, 0.4)])
    _, direction, _, _ = host.traced[0]
    close(np.array(direction).reshape(3, -1).T[:1], [(0.0, 0.0, 1.0)])  # normalised


def test_bump(tmp_path) -> None:
    want = tuple(2.0 * d - 1.0 for d in DNOISE_HALF)
    close(colour(tmp_path, "surface t() { Col = bump(1, 1); }", wpos=[(0.5, 0.5, 0.5)]), want)
    close(colour(tmp_path, "surface t() { Col = bump(getz(WPos) * 4, 1); }", wpos=[(0.5, 0.5, 0.5)]),
          tuple(2.0 * w for w in want))
    # TPos is the object's coordinates: the host's offset moves it
    host = TestHost(offset=(0.5, 0.5, 0.5))
    close(colour(tmp_path, "surface t() { Col = bump(.5, 2); }", host=host, wpos=[(0.75, 0.75, 0.75)]),
          tuple(0.5 * w for w in want))


# ---------------------------------------------------------------------- mapping (§9.6)

UV = [((0.6, -0.8, 0.0), (0.10241638234956671, 0.5, 0.0)),
      ((-0.48, -0.6, 0.64), (0.89261164373863866, 0.72106566388642901, 0.0)),
      ((0.0, 0.0, 1.0), (-1.0, 0.0, 0.0))]  # the pole: theta = 0/0, u fails the range test


@pytest.mark.parametrize(("pos", "uv"), UV)
def test_getuv(tmp_path, pos, uv) -> None:
    got = colour(tmp_path, f"surface t() {{ Col = getuv({lit(pos)}, [0, 1, 1], [0, 1, 1]); }}")
    close(got, uv)
    got = colour(tmp_path, "surface t() { Col = getuv(WPos, [0, 1, 1], [0, 1, 1]); }", wpos=[pos])
    close(got, uv)


def test_getuv_ranges(tmp_path) -> None:
    src = "surface t(vector uP = [0, .5, 2], vector vP = [.6, 1, 1]) { Col = getuv(WPos, uP, vP); }"
    got = colour(tmp_path, src, wpos=[(0.6, -0.8, 0.0), (-0.48, -0.6, 0.64)])
    u1 = 2 * 0.10241638234956671 / 0.5
    v2 = (0.72106566388642901 - 0.6) / 0.4
    close(got, [(u1 - math.trunc(u1), -1.0, 0.0), (-1.0, v2, 0.0)], rtol=1e-6)
    # about the host's centre
    host = TestHost(centre=(1.0, 1.0, 1.0))
    got = colour(tmp_path, "surface t() { Col = getuv(WPos, [0, 1, 1], [0, 1, 1]); }", host=host,
                 wpos=[(1.6, 0.2, 1.0)])
    close(got, UV[0][1])


def _ppm(path, pixels_top_first: np.ndarray) -> None:
    h, w, _ = pixels_top_first.shape
    path.write_bytes(f"P6\n{w} {h}\n255\n".encode() + pixels_top_first.astype(np.uint8).tobytes())


def test_texturemap(tmp_path) -> None:
    codes = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255]],
                      [[10, 20, 30], [200, 100, 50], [255, 255, 255]]], dtype=np.uint8)  # 3 x 2, top row first
    _ppm(tmp_path / "img.ppm", codes)
    bottom_first = (np.float32(1.0) / np.float32(255.0) * codes.astype(np.float32))[::-1]
    us = [0.1, 0.45, 0.5, 0.9, 0.99, 1.25]
    vs = [0.2, 0.5, 0.7, 0.05, 0.99, 0.3]
    src = ('surface t() { Col = [.1, .2, .3]; Col = texturemap("img.ppm", [getx(WPos), gety(WPos), 0]); }')
    got = colour(tmp_path, src, wpos=list(zip(us, vs, [0.0] * 6, strict=True)))
    xs = np.fmod(np.array(us) * 3, 3.0)
    ys = np.fmod(np.array(vs) * 2, 2.0)
    close(got, bsl_texel_np(bottom_first, xs, ys), rtol=1e-6)
    # constant coordinates, a pixel centre: that pixel (bottom row first)
    got = colour(tmp_path, 'surface t() { Col = texturemap("img.ppm", [.5, .25, 0]); }')
    close(got, bottom_first[0, 1])
    # u or v below 0: the current Col
    got = colour(tmp_path, 'surface t() { Col = [.1, .2, .3]; Col = texturemap("img.ppm", [-1, .5, 0]); }')
    close(got, (0.1, 0.2, 0.3))


def test_texturemap_missing_image_is_black_with_a_warning(tmp_path) -> None:
    prog = program(tmp_path, 'surface t() { Col = [1, 1, 1]; Col = texturemap("nothere.ppm", WPos); }')
    assert any("couldn't read" in w.message for w in prog.warnings)
    close(run(prog), (0.0, 0.0, 0.0))


# ---------------------------------------------------------------------- operators (§4.3, §3.2)

OPERATORS = [
    ("getx([1, 0, 0] * [0, 1, 0])", 0.0), ("getz([1, 0, 0] * [0, 1, 0])", 1.0),  # cross product
    ("gety([1, 2, 3] * [4, 5, 6])", 3 * 4 - 1 * 6),
    ("[1, 2, 3] ^ [4, 5, 6]", 32.0),  # dot product
    ("2 ^ 3 ^ 2", 64.0), ("-2 ^ 2", 4.0), ("2 * 3 ^ 2", 18.0), ("-(2 ^ 2)", -4.0), ("2 - -3", 5.0),
    ("1 < 2 < 3", 1.0), ("3 > 2 > 1", 0.0), ("1 == 1 == 1", 1.0), ("2 != 1 < 3", 1.0),
    ("0.000001 && 1", 1.0), ("0 || 0.000001", 1.0), ("0 && 1", 0.0), ("2 || 0", 1.0),
    ("7 % 3", 1.0), ("-7 % 3", -1.0), ("1 / 0", INF), ("[1, 2, 3] == [1, 2, 3.000001]", 1.0),
    ("[1, 2, 3] != [1, 2, 3.1]", 1.0), ("getx([2, 4, 6] / 2)", 1.0), ("getz(2 * [1, 2, 3])", 6.0),
    ("getz([1, 2, 3] * 2)", 6.0), ("getx(-[1, 2, 3])", -1.0), ("1 + \"2\"", 3.0), ("2 ^ \"3\"", 8.0),
    ("getx([1, 0, 0] * \"2\")", 2.0), ("(\"a\" + 1 == \"a1\")", 1.0), ("(\"x\" + .1 == \"x0.1\")", 1.0),
    ("(\"x\" + 100000 == \"x100000\")", 1.0), ("(\"x\" + 1/3 == \"x0.333333\")", 1.0),
    ("(\"v\" + [1, 2.5, 3] == \"v\" + [1, 2.5, 3.0000001])", 1.0),  # 6 significant digits
    ("(\"v\" + [1, 2.5, 3] == \"v\" + [1, 2.5, 3.1])", 0.0), ("(\"b\" > \"a\")", 1.0), ("(\"ab\" < \"a\")", 0.0),
    ("2 * \"1.5\"", 3.0), ("1 + \"0x10\"", 17.0), ("0 + \"nan\" != 0 + \"nan\"", 1.0), ("(\"a\" + \"b\" == \"ab\")", 1.0), ("(\"ab\" != \"ab\")", 0.0), ("PI", math.pi), ("1e2 + 5. + .5", 105.5),
]


@pytest.mark.parametrize(("expression", "expected"), OPERATORS, ids=[o[0] for o in OPERATORS])
def test_operator_constant(tmp_path, expression, expected) -> None:
    prog = program(tmp_path, f"surface t() {{ Col = [{expression}, 0, 0]; }}")
    assert not prog.warnings
    close(run(prog), (expected, 0.0, 0.0))


POINT_OPERATORS = [  # x = getx(WPos) = 2, v = WPos = [2, 3, 4]
    ("x ^ 3 ^ 2", 64.0), ("-x ^ 2", 4.0), ("x * 3 ^ 2", 18.0), ("-(x ^ 2)", -4.0),
    ("v ^ [1, 1, 1]", 9.0), ("getx(v * [0, 0, 1])", 3.0), ("gety(v * [0, 0, 1])", -2.0), ("x % 0.75", 0.5),
    ("x < 3 < 2", 1.0), ("x > 1 > 0", 1.0), ("(x - 2 + 0.000001) && 1", 1.0), ("(x - 2) || 0", 0.0),
    ("x + \"2\"", 4.0), ("getz(v / x)", 2.0), ("getz(x * v)", 8.0), ("getz(-v)", -4.0), ("v == [2, 3, 4]", 1.0),
    ("x ^ 0.5", math.sqrt(2.0)), ("(-x) ^ 3", -8.0), ("(-x) ^ 0.5", NAN), ("x ^ -1", 0.5), ("x / 0", INF),
]


@pytest.mark.parametrize(("expression", "expected"), POINT_OPERATORS, ids=[o[0] for o in POINT_OPERATORS])
def test_operator_per_point(tmp_path, expression, expected) -> None:
    src = f"surface t() {{ real x; vector v; x = getx(WPos); v = WPos; Col = [{expression}, 0, 0]; }}"
    prog = program(tmp_path, src)
    assert not prog.warnings
    close(run(prog, wpos=[(2.0, 3.0, 4.0)] * 2), (expected, 0.0, 0.0))


@pytest.mark.parametrize("expression", ['"2" * [1, 0, 0]', '"1.5" * 2', '"2" ^ 1', '"2" - 1', '"a" + 1 + WPos',
                                        '1 + "1_0"', '1 + "x"', '1 + "1e"'])
def test_string_operand_type_errors(tmp_path, expression) -> None:
    with pytest.raises(BSLTypeError):  # "S op anything" is only +, comparisons (§4.3)
        program(tmp_path, f'surface t() {{ Col = [1, 0, 0] * ({expression}); }}')


def test_assignment_value_is_one(tmp_path) -> None:
    close(colour(tmp_path, "surface t() { real x, y; x = y = 3; Col = [x, y, 0]; }"), (1.0, 3.0, 0.0))
    close(colour(tmp_path, "surface t() { real x, y; x = (y = getx(WPos)); Col = [x, y, 0]; }", wpos=[(5, 0, 0)]),
          (1.0, 5.0, 0.0))
    src = "surface t() { real a, b, c; a = 2; b = a += 3; c = a++; Col = [a, b, c]; }"
    close(colour(tmp_path, src), (6.0, 1.0, 1.0))
    # a + x = b * c parses as a + (x = (b*c))
    close(colour(tmp_path, "surface t() { real a, x, r; a = 5; r = a + x = 2 * 3; Col = [a, x, r]; }"),
          (5.0, 6.0, 6.0))


def test_if_uses_epsilon_truth(tmp_path) -> None:
    for value, want in ((0.000001, 0.0), (0.5, 1.0), (-0.00002, 1.0)):
        close(colour(tmp_path, f"surface t() {{ Col = [0, 0, 0]; if ({lit(value)}) Col = [1, 0, 0]; }}"),
              (want, 0.0, 0.0))
        close(colour(tmp_path, "surface t() { Col = [0, 0, 0]; if (getx(WPos)) Col = [1, 0, 0]; else "
                     "Col = [0, 1, 0]; }", wpos=[(value, 0, 0)]), (want, 1.0 - want, 0.0))
    close(colour(tmp_path, "surface t() { Col = [0, 0, 0]; if ([0, 0.000001, 0]) Col = [1, 0, 0]; }"), (0, 0, 0))
    close(colour(tmp_path, 'surface t() { string s; Col = [0, 0, 0]; if (s) Col = [1, 0, 0]; }'), (1, 0, 0))


def test_loops(tmp_path) -> None:
    src = "surface t() { real i, s; for (i = 0; i < getx(WPos); i++) s += i; Col = [s, i, 0]; }"
    close(colour(tmp_path, src, wpos=[(0, 0, 0), (1, 0, 0), (4, 0, 0)]), [(0, 0, 0), (0, 1, 0), (6, 4, 0)])
    src = "surface t() { real i; i = 1; while (i < 100) i *= 3; Col = [i, 0, 0]; }"
    close(colour(tmp_path, src), (243.0, 0.0, 0.0))


# ---------------------------------------------------------------------- statements, scoping, nesting


def test_expression_statements_that_are_not_evaluated(tmp_path) -> None:
    src = "surface t() { real x, y; (x = 5); y + (x = 6); -setx(WPos, 9); x = x + 1; Col = [x, y, getx(WPos)]; }"
    close(colour(tmp_path, src, wpos=[(2.0, 0, 0)]), (1.0, 0.0, 2.0))


def test_declarators_cannot_see_each_other(tmp_path) -> None:
    prog = program(tmp_path, "surface t() { real a = 1, b = a + 5; Col = [a, b, 0]; }")
    assert [w.message for w in prog.warnings] == ["Unknown Name: a"]
    assert (prog.warnings[0].loc.line, prog.warnings[0].loc.column) == (1, 31)
    close(run(prog), (1.0, 5.0, 0.0))
    # parameters see the earlier ones
    close(colour(tmp_path, "surface t(p = 1, q = p + 1) { Col = [p, q, 0]; }"), (1.0, 2.0, 0.0))


def test_shadowing(tmp_path) -> None:
    src = "surface t(a = 1) { real b = a; { real a = 5; b = b + a; } Col = [a, b, 0]; }"
    close(colour(tmp_path, src), (1.0, 6.0, 0.0))
    # a declared name shadows a context variable: the real Col is not assigned
    src = "surface t() { { color Col; Col = [1, 0, 0]; } }"
    close(colour(tmp_path, src, col=(0.25, 0.5, 0.75)), (0.25, 0.5, 0.75))


def test_duplicate_declaration_warns_and_is_dropped(tmp_path) -> None:
    prog = program(tmp_path, "surface t() { real a; real a = 7; Col = [a, 0, 0]; }")
    assert any("already declared" in w.message for w in prog.warnings)
    close(run(prog), (0.0, 0.0, 0.0))
    prog = program(tmp_path, "surface t(a = 2, a = 3) { Col = [a, 0, 0]; }", (5.0, 6.0))
    assert any("already declared" in w.message for w in prog.warnings)
    close(run(prog), (5.0, 0.0, 0.0))


def test_nested_shader_with_dynamic_scoping(tmp_path) -> None:
    write(tmp_path, "surface n(f = 1) { Col = [f, k, getx(WPos)]; k = 42; }", "nested.bsl")
    src = ('surface t() { real k = 7; shader("nested.bsl", 3); Col = Col + [0, 0, k]; }')
    prog = program(tmp_path, src)
    assert not prog.warnings
    close(run(prog, wpos=[(2.0, 0, 0)]), (3.0, 7.0, 44.0))
    # per-point argument: bound per point here (§6.8)
    src = 'surface t() { real k = 1; shader("nested.bsl", getx(WPos) * 2); }'
    close(colour(tmp_path, src, wpos=[(2.0, 0, 0), (3.0, 0, 0)]), [(4.0, 1.0, 2.0), (6.0, 1.0, 3.0)])
    # default parameter of the nested program; too many arguments warn
    prog = program(tmp_path, 'surface t() { real k; shader("nested.bsl"); shader("nested.bsl", 1, 2); }')
    assert any("too many" in w.message for w in prog.warnings)


def test_nested_shader_in_a_branch(tmp_path) -> None:
    write(tmp_path, "surface n(color c = [1, 0, 0]) { Col = c; }", "paint.bsl")
    src = ('surface t() { if (getx(WPos) > 0) shader("paint.bsl", [0, 1, 0]); else shader("paint.bsl"); }')
    close(colour(tmp_path, src, wpos=[(1.0, 0, 0), (-1.0, 0, 0)]), [(0, 1, 0), (1, 0, 0)])


def test_col_is_stored_as_float32(tmp_path) -> None:
    src = "surface t() { real x; Col = [.1, 0, 0]; x = getx(Col); Col = [(x - .1) * 1e9, 0, 0]; }"
    close(colour(tmp_path, src), ((float(np.float32(0.1)) - 0.1) * 1e9, 0.0, 0.0), rtol=1e-6)
    src = "surface t() { real x; Col = WPos; x = getx(Col); Col = [(x - .1) * 1e9, 0, 0]; }"
    close(colour(tmp_path, src, wpos=[(0.1, 0, 0)]), ((float(np.float32(0.1)) - 0.1) * 1e9, 0.0, 0.0), rtol=1e-6)


@pytest.mark.parametrize(("point", "value"), [((0.0, 0.0, 0.0), 0.74066162109375),
                                              ((0.5, 0.5, 0.5), 0.614776611328125),
                                              (P1, 0.50095996992333303)])
def test_noise_through_a_program(tmp_path, point, value) -> None:
    close(colour(tmp_path, "surface t() { Col = [noise(TPos), 0, 0]; }", wpos=[point]), (value, 0.0, 0.0))
    host = TestHost(offset=(1.0, 1.0, 1.0))  # TPos = WPos - offset
    got = colour(tmp_path, "surface t() { Col = [noise(TPos), 0, 0]; }", host=host,
                 wpos=[tuple(c + 1.0 for c in point)])
    close(got, (value, 0.0, 0.0), rtol=1e-5)  # the + 1 - 1 rounding moves the fractions


def test_checker3d_worked_example() -> None:
    """§13.2 through the corpus programs (checker3D.bsl calling marble.bsl)."""
    from materials.bsl import load_program

    corpus = "/work/shared/corpus/shader"
    prog = load_program(f"{corpus}/checker3D.bsl", (4.0, 4.0, 4.0), search=[corpus])
    wpos = [(0.7370120048404587, 0.90173173268793894, 1.098268267312061),
            (0.67455510035205535, 1.1830771159389772, 1.2719525440375525),
            (0.49887317930634811, 0.56009014565549209, 1.3465614967352593)]
    wnorm = [(0.98268267312062763, -0.13102435641608356, 0.1310243564160834),
             (0.89940680046940547, 0.24410282125196919, 0.36260339205006936),
             (0.66516423907512312, -0.58654647245933711, 0.46208199564700708)]
    eye = np.array([7.5, 0.0, 2.0])
    rdir = np.array(wpos) - eye
    rdir /= np.linalg.norm(rdir, axis=1, keepdims=True)
    host = TestHost([((120.0, 20.0, 100.0), (1.0, 1.0, 1.0), 1.0)], offset=(0.0, 1.0, 1.0))
    got = run(prog, host, wpos=wpos, wnorm=np.array(wnorm), eye=eye, rdir=rdir)
    want = np.array([(0.795060039, 0.663718939, 0.550598562), (0.960927069, 0.808771968, 0.677725077),
                     (0.405940413, 0.541253865, 0.60891062)], dtype=np.float32)
    assert np.array_equal(got, want)
    assert m is not None


def test_derived_context_assignments_in_branches_and_loops(tmp_path) -> None:
    """OPos, TPos, ONorm are stored through WPos / WNorm and Eye also sets RDir: a masked branch or loop
    must merge those (it raised KeyError: 'OPos')."""
    host = TestHost(offset=(0.0, 1.0, 0.0))
    pts = [(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)]
    got = colour(tmp_path, "surface t() { if (getx(WPos) > 0) OPos = [1, 2, 3]; Col = WPos; }", host=host, wpos=pts)
    close(got, [(1.0, 3.0, 3.0), (-1.0, 0.0, 0.0)])
    got = colour(tmp_path, "surface t() { if (getx(WPos) > 0) setz(TPos, 5); Col = TPos; }", host=host, wpos=pts)
    close(got, [(1.0, -1.0, 5.0), (-1.0, -1.0, 0.0)])
    got = colour(tmp_path, "surface t() { if (getx(WPos) < 0) ONorm = [0, 2, 0]; Col = WNorm; }", wpos=pts,
                 wnorm=(0.0, 0.0, 1.0))
    close(got, [(0.0, 0.0, 1.0), (0.0, 2.0, 0.0)])  # no object transform: not normalised
    got = colour(tmp_path, "surface t() { if (getx(WPos) > 0) Eye = [1, 3, 4]; Col = RDir; }", wpos=pts,
                 eye=(0.0, 0.0, 5.0), rdir=(0.0, 0.0, -1.0))
    close(got, [(0.0, -0.6, -0.8), (0.0, 0.0, -1.0)])
    got = colour(tmp_path, "surface t() { while (getx(OPos) > 0) OPos = OPos - [0.75, 0, 0]; Col = WPos; }",
                 wpos=[(2.0, 0.0, 0.0), (-1.0, 0.0, 0.0)])
    close(got, [(-0.25, 0.0, 0.0), (-1.0, 0.0, 0.0)])


def test_a_constant_colour_has_one_lane_per_point(tmp_path) -> None:
    got = colour(tmp_path, "surface t() { Col = [1, 0, 0]; }", wpos=[(0.0, 0.0, 1.0)] * 5)
    assert got.shape == (5, 3)
    close(got, [(1.0, 0.0, 0.0)] * 5)


def test_caller_constants_survive_a_nested_program_that_does_not_assign_them(tmp_path) -> None:
    """A shader() call forgot every constant of the caller: a string parameter then crashed the next
    shader(s, ...) ("must be the same string") or `1 + s` (AttributeError in numeric_string)."""
    write(tmp_path, "surface n(f = 1) { Col = Col + [f, 0, 0]; }", "add.bsl")
    src = 'surface t(string s = "add.bsl", real k = 2) { Col = [0, 0, 0]; shader(s, 1); shader(s, k); }'
    close(colour(tmp_path, src), (3.0, 0.0, 0.0))
    with pytest.raises(BSLTypeError):
        program(tmp_path, 'surface t(string s = "add.bsl") { shader(s, 1); Col = [1 + s, 0, 0]; }')
    # one that assigns the caller's variable: its new value is used
    write(tmp_path, "surface n() { k = k + 5; }", "bump_k.bsl")
    src = 'surface t() { real k = 1; shader("bump_k.bsl"); Col = [k, 0, 0]; }'
    close(colour(tmp_path, src), (6.0, 0.0, 0.0))
    write(tmp_path, "surface n() { if (getx(WPos) > 0) k = 5; }", "branch_k.bsl")
    src = 'surface t() { real k = 1; shader("branch_k.bsl"); Col = [k, 0, 0]; }'
    close(colour(tmp_path, src, wpos=[(1.0, 0, 0), (-1.0, 0, 0)]), [(5.0, 0, 0), (1.0, 0, 0)])
