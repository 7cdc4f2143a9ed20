"""BSL's built-in functions (bsl-reference.md §9), each compiled to a closure over its
arguments' closures. Their quirks are the original's and are kept (§14): degrees in the
trigonometry, `min`/`max` returning their first argument, `floor` of negative integers, `frac`
of negatives, `step`'s and `smoothstep`'s argument order, `sety` doing nothing, `specular`'s
absolute value. Lighting results are float32 computations widened to double, as in BOOGA."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import tree as t
from .context import context_reader
from .errors import BSLLimitError, BSLTypeError
from .expr import _NOT_CONST, E, State, _const
from .values import REAL, STRING, VECTOR, Ops

Compiler = Scope = Any  # materials.bsl.compiler's (which imports this module)


@dataclass(frozen=True, slots=True)
class Builtin:
    arity: int
    compile: Callable[..., Any]  # (compiler, call, scope, known) -> E


BUILTINS: dict[str, Builtin] = {}


def _args(c: Compiler, call: t.Call, scope: Scope, known: dict, kinds: str) -> list[E]:
    """The arguments compiled and converted: R real (numeric strings too), V vector, A any."""
    out = []
    for node, kind in zip(call.args, kinds, strict=True):
        e = c.expr(node, scope, known)
        if kind == "R":
            e = c.real_arg(e, node.at, f"argument of {call.name}()")
        elif kind == "V":
            e = c.vector_arg(e, node.at, f"argument of {call.name}()")
        out.append(e)
    return out


def _pure(name: str, kinds: str, result: str, fn: Callable[..., Any]) -> None:
    """A function of its arguments only: folded when they are constants."""

    def compile_(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:
        return c._fold(result, _args(c, call, scope, known, kinds), fn)

    BUILTINS[name] = Builtin(len(kinds), compile_)


def _runtime(name: str, kinds: str, result: str, fn: Callable[..., Any], *, lit: bool = False,
             traces: bool = False) -> None:
    """A function of the shading context (lights, the hit, the scene): never folded."""

    def compile_(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:

        args = _args(c, call, scope, known, kinds)
        c.lit |= lit
        c.traces |= traces
        if c.parse_time:  # a parameter default: no lights, no scene (§5.2)
            return _const(result, (0.0, 0.0, 0.0) if result == VECTOR else 0.0)
        fns = [a.fn for a in args]
        return E(result, _NOT_CONST, lambda st: fn(st, *(f(st) for f in fns)))

    BUILTINS[name] = Builtin(len(kinds), compile_)


# ---------------------------------------------------------------------- §9.1, §9.2


def _print(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:

    (x,) = _args(c, call, scope, known, "A")
    c.warn("print() in a shader: its values are not printed per point here", call.at, BSLTypeError)
    if x.is_const:
        return x
    return E(x.kind, _NOT_CONST, x.fn)


BUILTINS["print"] = Builtin(1, _print)
_pure("sin", "R", REAL, lambda o, x: o.sin(x))
_pure("cos", "R", REAL, lambda o, x: o.cos(x))
_pure("tan", "R", REAL, lambda o, x: o.tan(x))
_pure("asin", "R", REAL, lambda o, x: o.asin(x))
_pure("acos", "R", REAL, lambda o, x: o.acos(x))
_pure("atan", "R", REAL, lambda o, x: o.atan(x))
_pure("sqrt", "R", REAL, lambda o, x: o.sqrt(x))
_pure("exp", "R", REAL, lambda o, x: o.exp(x))
_pure("log", "R", REAL, lambda o, x: o.log10(x))  # log10, as the original
_pure("ln", "R", REAL, lambda o, x: o.ln(x))
_pure("abs", "R", REAL, lambda o, x: o.abs(x))


def _first_of_two(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:
    """min and max: the original compares the first argument with itself and returns it; the
    second is never evaluated."""
    first = c.real_arg(c.expr(call.args[0], scope, known), call.args[0].at, f"argument of {call.name}()")
    return first


BUILTINS["min"] = Builtin(2, _first_of_two)
BUILTINS["max"] = Builtin(2, _first_of_two)


def _mod(o: Ops, a: Any, b: Any) -> Any:
    """n = (int)(a/b) as C truncates it (x86: INT_MIN out of range, NaN included); a - b n, + b below 0."""
    q = o.div(a, b)
    if isinstance(q, float):
        n = float(math.trunc(q)) if math.isfinite(q) and abs(q) < 2147483648.0 else -2147483648.0
    else:
        n = o.dr.select(o.dr.abs(q) < 2147483648.0, o.dr.trunc(q), -2147483648.0)
    r = o.sub(a, o.mul(b, n))
    return o.where(o.lt(r, 0.0), o.add(r, b), r)


def _floor(o: Ops, x: Any) -> Any:
    return o.where(o.lt(x, 0.0), o.sub(o.trunc(x), 1.0), o.trunc(x))


def _smoothstep(o: Ops, x: Any, a: Any, b: Any) -> Any:
    tt = o.div(o.sub(x, a), o.sub(b, a))
    inner = o.mul(o.mul(tt, tt), o.sub(3.0, o.mul(2.0, tt)))
    return o.where(o.lt(x, a), 0.0, o.where(o.gt(x, b), 1.0, inner))


_pure("mod", "RR", REAL, _mod)
_pure("floor", "R", REAL, _floor)
_pure("simplefloor", "R", REAL, _floor)
_pure("frac", "R", REAL, lambda o, x: o.sub(x, o.trunc(x)))
_pure("clamp", "RRR", REAL, lambda o, x, a, b: o.where(o.lt(x, a), a, o.where(o.le(x, b), x, b)))
_pure("step", "RR", REAL, lambda o, x, a: o.as_real(o.ge(x, a)))
_pure("pulse", "RRR", REAL, lambda o, x, a, b: o.sub(o.as_real(o.ge(x, a)), o.as_real(o.ge(x, b))))
_pure("smoothstep", "RRR", REAL, _smoothstep)


def _rand(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:

    if c.parse_time:
        return _const(REAL, 0.20501007820990225)  # the original's first draw (§6.6)
    site = next(c.sites)
    return E(REAL, _NOT_CONST, lambda st: st.host.random(site))


BUILTINS["rand"] = Builtin(0, _rand)


def _noise(o: Ops, p: Any) -> Any:
    from .noise import noise_dr, noise_np

    if isinstance(p, tuple):
        import numpy as np

        return float(noise_np(np.array(p, dtype=np.float64)))
    return noise_dr(o.m, p)


_pure("noise", "V", REAL, _noise)


def _chaos(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:
    from .noise import chaos_dr, chaos_np, chaos_octaves

    p, n = _args(c, call, scope, known, "VR")
    if not n.is_const:
        raise c.error(BSLTypeError, "chaos()'s octave count must be the same on every point", call.args[1].at)
    try:
        k = chaos_octaves(n.const)
    except ValueError as err:
        raise c.error(BSLLimitError, str(err), call.args[1].at) from None

    def fn(o: Ops, q: Any) -> Any:
        if isinstance(q, tuple):
            import numpy as np

            return float(chaos_np(np.array(q, dtype=np.float64), float(k)))
        return chaos_dr(o.m, q, k)

    return c._fold(REAL, [p], fn)


BUILTINS["chaos"] = Builtin(2, _chaos)

# ---------------------------------------------------------------------- §9.3

_pure("getx", "V", REAL, lambda o, v: o.comp(v, 0))
_pure("gety", "V", REAL, lambda o, v: o.comp(v, 1))
_pure("getz", "V", REAL, lambda o, v: o.comp(v, 2))
_pure("length", "V", REAL, lambda o, v: o.length(v))
_pure("distance", "VV", REAL, lambda o, a, b: o.length(o.vmap2(a, b, o.sub)))
_pure("normalize", "V", VECTOR, lambda o, v: o.normalize(v))
_pure("cmult", "VV", VECTOR, lambda o, a, b: o.vmap2(a, b, o.mul))


def _faceforward(o: Ops, n: Any, i: Any) -> Any:
    flip = o.gt(o.dot(n, i), 0.0)
    if isinstance(flip, bool):
        return o.vscale(n, -1.0) if flip else n
    return o.dr.select(flip, -o.arr_vec(n), o.arr_vec(n))


_pure("faceforward", "VV", VECTOR, _faceforward)


def _mix(o: Ops, a: Any, b: Any, x: Any) -> Any:
    return o.vmap2(a, b, lambda p, q: o.add(o.mul(o.sub(1.0, x), p), o.mul(x, q)))


_pure("mix", "VVR", VECTOR, _mix)


def _set_component(index: int | None) -> Callable[..., E]:
    """setx/setz: replace one component of a variable named directly; sety does nothing (the
    original looks the variable up under its printed value)."""

    def compile_(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:

        target, value = call.args
        v = c.expr(target, scope, known)
        if v.kind != VECTOR:
            raise c.error(BSLTypeError, f"{call.name}() needs a vector variable", target.at)
        if index is None:
            c.real_arg(c.expr(value, scope, known), value.at, f"argument of {call.name}()")  # still type-checked
            fn = v.fn
            return E(REAL, _NOT_CONST, lambda st: (fn(st), fn(st), 1.0)[2])
        if not isinstance(target, t.Name):
            raise c.error(BSLTypeError, f"{call.name}() needs a plain variable name (the original crashed)",
                          target.at)
        parts = [t.Call(call.at, f"get{axis}", (target,)) if i != index else value for i, axis in enumerate("xyz")]
        assign = t.Assign(call.at, target.name, "=", t.VectorLiteral(call.at, tuple(parts)), target.at)
        return c.expr(assign, scope, known)  # an assignment's value is 1, as setx's

    return compile_


BUILTINS["setx"] = Builtin(2, _set_component(0))
BUILTINS["sety"] = Builtin(2, _set_component(None))
BUILTINS["setz"] = Builtin(2, _set_component(2))


def _getnormal(st: State, p: Any) -> Any:
    return st.host.getnormal(st.ops.arr_vec(p), st.active)


_runtime("getnormal", "V", VECTOR, _getnormal)

# ---------------------------------------------------------------------- §9.4 lighting


def _f32(st: State, k: Any) -> Any:
    return st.host.m.Array3f(st.ops.arr_vec(k))


def _sums(st: State, shadowed: bool, specular_power: Any = None) -> tuple[Any, Any]:
    """(D, S): Σ I·c and Σ I·f32(|r•v|^p) over the point lights with c = f32(N•L) > 0 (and, when
    `shadowed`, visible), accumulated in float32 in the lights' order; sets Illum, LDir, LDist."""
    m, dr, ops = st.host.m, st.ops.dr, st.ops
    p, n = ops.arr_vec(st.vars["WPos"]), ops.arr_vec(st.vars["WNorm"])
    diffuse, specular = m.Array3f(0.0), m.Array3f(0.0)
    if not getattr(st.host, "highlights", True):  # a host that lights without highlights (the path tracer's)
        specular_power = None
    view = ops.normalize(ops.vmap2(st.vars["Eye"], p, ops.sub)) if specular_power is not None else None
    for position, intensity, radius in st.host.lights:
        away = position - p
        distance = ops.length(away)
        to_light = ops.normalize(away)
        cos = m.Float(ops.dot(n, to_light))
        lit = cos > 0.0
        if shadowed:
            lit &= st.host.visible(p, position, radius, lit if st.active is True else lit & st.active)
        st.vars["LDir"], st.vars["LDist"] = to_light, distance
        st.vars["Illum"] = dr.select(lit, m.Array3f64(intensity), ops.arr_vec(st.vars["Illum"]))
        diffuse = dr.select(lit, diffuse + intensity * cos, diffuse)
        if specular_power is not None:
            mirror = (2.0 * n) * m.Float64(cos) - to_light
            base = dr.abs(ops.dot(mirror, view))
            lobe = m.Float(ops.pow(base, specular_power))
            specular = dr.select(lit, specular + intensity * lobe, specular)
    return diffuse, specular


def _ambient_sum(st: State) -> Any:
    return st.host.ambient


def _diffuse(shadowed: bool) -> Callable[..., Any]:
    def fn(st: State, k: Any) -> Any:
        d, _ = _sums(st, shadowed)
        return st.host.m.Array3f64(_f32(st, k) * d)
    return fn


def _specular(shadowed: bool) -> Callable[..., Any]:
    def fn(st: State, k: Any, power: Any) -> Any:
        _, s = _sums(st, shadowed, power)
        return st.host.m.Array3f64(_f32(st, k) * s)
    return fn


def _phong(st: State, ka: Any, kd: Any, ks: Any, power: Any) -> Any:
    d, s = _sums(st, False, power)
    return st.host.m.Array3f64((_f32(st, ka) * _ambient_sum(st) + _f32(st, kd) * d) + _f32(st, ks) * s)


def _ambient(st: State, k: Any) -> Any:
    return st.host.m.Array3f64(_f32(st, k) * _ambient_sum(st))


_runtime("ambient", "V", VECTOR, _ambient, lit=True)
_runtime("diffuse", "V", VECTOR, _diffuse(False), lit=True)
_runtime("sdiffuse", "V", VECTOR, _diffuse(True), lit=True)
_runtime("specular", "VR", VECTOR, _specular(False), lit=True)
_runtime("sspecular", "VR", VECTOR, _specular(True), lit=True)
_runtime("phong", "VVVR", VECTOR, _phong, lit=True)


def _trace(st: State, origin: Any, direction: Any) -> Any:
    """The colour seen along a new ray (§9.4): the current Col where it hits nothing."""
    ops = st.ops
    return st.host.trace(ops.arr_vec(origin), ops.normalize(ops.arr_vec(direction)), ops.arr_vec(st.vars["Col"]),
                         st.active)


_runtime("trace", "VV", VECTOR, _trace, traces=True)


def _bump(st: State, f1: Any, f2: Any) -> Any:
    from .noise import bump_dr

    return bump_dr(st.host.m, f1, f2, context_reader("TPos")(st))


_runtime("bump", "RR", VECTOR, _bump)

# ---------------------------------------------------------------------- §9.6 mapping


def _getuv(st: State, pos: Any, u_range: Any, v_range: Any) -> Any:
    """Spherical (u, v) about the textured object's centre, each mapped into its range."""
    ops, dr, m = st.ops, st.ops.dr, st.host.m
    q = ops.arr_vec(ops.normalize(ops.vmap2(pos, st.host.centre(), ops.sub)))
    phi = dr.acos(q.z)
    theta = q.y / dr.sqrt(1.0 - q.z * q.z)
    theta_p = dr.acos(-theta) / (2.0 * math.pi)
    u = dr.select(q.x > 0.0, theta_p, 1.0 - theta_p)
    v = 1.0 - phi / math.pi

    def in_range(x: Any, r: Any) -> Any:
        lo, hi, n = (ops.comp(r, i) for i in range(3))
        inside = (x >= lo) & (x <= hi)
        scaled = ops.div(ops.mul(n, ops.sub(x, lo)), ops.sub(hi, lo))
        return dr.select(inside, scaled - dr.trunc(scaled), -1.0)

    pole = dr.abs(theta) > 1.0
    return dr.select(pole, m.Array3f64(0.0, v, 0.0), m.Array3f64(in_range(u, u_range), in_range(v, v_range), 0.0))


_runtime("getuv", "VVV", VECTOR, _getuv)


def _texturemap(c: Compiler, call: t.Call, scope: Scope, known: dict) -> E:

    name = c.expr(call.args[0], scope, known)
    if name.kind != STRING or not name.is_const:
        raise c.error(BSLTypeError, "texturemap()'s image name must be the same string on every point",
                      call.args[0].at)
    image = c.image(name.const.rstrip('"'), call.args[0].at)
    if image is None:
        return _const(VECTOR, (0.0, 0.0, 0.0))  # and uv is not evaluated (§9.6)
    uv = c.vector_arg(c.expr(call.args[1], scope, known), call.args[1].at, "argument of texturemap()")
    if c.parse_time:
        return _const(VECTOR, (0.0, 0.0, 0.0))
    fn = uv.fn

    def run(st: State) -> Any:
        ops, dr = st.ops, st.ops.dr
        value = ops.arr_vec(fn(st))
        u, v = value.x, value.y
        width, height = float(image.width), float(image.height)
        x = _fmod(dr, u * width, width)
        y = _fmod(dr, v * height, height)
        colour = st.host.texel(image, x, y)
        outside = (u < 0.0) | (v < 0.0)
        return dr.select(outside, ops.arr_vec(st.vars["Col"]), colour)

    return E(VECTOR, _NOT_CONST, run)


def _fmod(dr: Any, a: Any, b: float) -> Any:
    return a - dr.trunc(a / b) * b


BUILTINS["texturemap"] = Builtin(2, _texturemap)
