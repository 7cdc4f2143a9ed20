"""BSL's values and operators (bsl-reference.md §4) over two representations at once: Python
constants (a real is a float, a vector a 3-tuple, a string a str), which the compiler folds, and
drjit arrays (m.Float64, m.Array3f64) for values that differ from point to point.

Types are static: the compiler knows each expression's type (REAL, VECTOR, STRING) from its
operands, so an operator's case is chosen once, at compile time, and a type error is found
before anything renders (the original stopped the program at the first point that met one).
Strings are always constants."""

from __future__ import annotations

import math
from typing import Any

REAL, VECTOR, STRING = "real", "vector", "string"
EPSILON = 1e-5  # BOOGA's EPSILON: the truth test of `if`, vector equality, normalize
DEGREES = math.pi / 180.0
INT_MIN = -2147483648.0  # what x86 gives for a double out of int's range


def type_name(kind: str) -> str:
    """The original's name of a type in its messages."""
    return {REAL: "Real", VECTOR: "Vector3D", STRING: "String"}.get(kind, kind)


def is_const(value: Any) -> bool:
    return isinstance(value, (float, tuple, str))


def c_format(x: float) -> str:
    """C's printf("%g")."""
    return "%g" % x  # noqa: UP031 - the C format is the point


def to_string(value: Any, kind: str) -> str:
    """A constant as BSL converts it to a string (§4.2)."""
    if kind == STRING:
        return value
    if kind == REAL:
        return c_format(value)
    return "[" + ", ".join(c_format(c) for c in value) + "]"


def numeric_string(text: str) -> float | None:
    """The value of a string that is wholly a C strtod number, else None."""
    stripped = text.lstrip()  # strtod skips leading blanks; anything after the number makes it not numeric
    if not stripped or "_" in stripped:  # Python's float() takes "1_0" (digit separators), strtod does not
        return None
    try:
        return float(stripped)  # also "nan", "inf", "infinity" in any case, as glibc's strtod
    except ValueError:
        pass
    try:
        return float.fromhex(stripped) if stripped[:2].lower() == "0x" else None  # strtod reads C99 hex floats
    except ValueError:
        return None


class Ops:
    """The arithmetic of one drjit namespace `m` (e.g. drjit.llvm.ad), with Python constants
    folded: every method takes constants or arrays and returns a constant when all its inputs
    are constants."""

    def __init__(self, m: Any) -> None:
        import drjit as dr

        self.m, self.dr = m, dr

    # ------------------------------------------------------------------ representation

    def real(self, x: Any) -> Any:
        return x if isinstance(x, float) else self.m.Float64(x)

    def arr_real(self, x: Any, width: int | None = None) -> Any:
        """A real as an array (constants broadcast)."""
        if isinstance(x, float):
            return self.dr.full(self.m.Float64, x, width) if width else self.m.Float64(x)
        return x

    def arr_vec(self, v: Any) -> Any:
        return self.m.Array3f64(*v) if isinstance(v, tuple) else v

    def select(self, mask: Any, a: Any, b: Any, kind: str) -> Any:
        """`a` where mask, else `b` (both of `kind`)."""
        if mask is True:
            return a
        if mask is False:
            return b
        if isinstance(a, (float, tuple)) and isinstance(b, (float, tuple)) and a == b:
            return a
        if kind == VECTOR:
            return self.dr.select(mask, self.arr_vec(a), self.arr_vec(b))
        return self.dr.select(mask, self.arr_real(a), self.arr_real(b))

    def f32_vec(self, v: Any) -> Any:
        """A vector rounded to float32 components and widened again (BOOGA's Color)."""
        import numpy as np

        if isinstance(v, tuple):
            return tuple(float(np.float32(c)) for c in v)
        return self.m.Array3f64(self.m.Array3f(v))

    # ------------------------------------------------------------------ scalar maths

    def _map1(self, x: Any, const_fn: Any, array_fn: Any) -> Any:
        if isinstance(x, float):
            try:
                return float(const_fn(x))
            except (ValueError, OverflowError):
                return _ieee1(const_fn, x)
        return array_fn(x)

    def sin(self, x: Any) -> Any:
        return self._map1(self.mul(x, DEGREES), math.sin, self.dr.sin)

    def cos(self, x: Any) -> Any:
        return self._map1(self.mul(x, DEGREES), math.cos, self.dr.cos)

    def tan(self, x: Any) -> Any:
        return self._map1(self.mul(x, DEGREES), math.tan, self.dr.tan)

    def asin(self, x: Any) -> Any:
        return self.div(self.mul(self._map1(x, math.asin, self.dr.asin), 180.0), math.pi)

    def acos(self, x: Any) -> Any:
        return self.div(self.mul(self._map1(x, math.acos, self.dr.acos), 180.0), math.pi)

    def atan(self, x: Any) -> Any:
        return self.div(self.mul(self._map1(x, math.atan, self.dr.atan), 180.0), math.pi)

    def sqrt(self, x: Any) -> Any:
        return self._map1(x, math.sqrt, self.dr.sqrt)

    def exp(self, x: Any) -> Any:
        return self._map1(x, math.exp, self.dr.exp)

    def log10(self, x: Any) -> Any:
        return self._map1(x, math.log10, lambda a: self.dr.log(a) * (1.0 / math.log(10.0)))

    def ln(self, x: Any) -> Any:
        return self._map1(x, math.log, self.dr.log)

    def abs(self, x: Any) -> Any:
        return abs(x) if isinstance(x, float) else self.dr.abs(x)

    def trunc(self, x: Any) -> Any:
        if isinstance(x, float):
            return float(math.trunc(x)) if math.isfinite(x) else x
        return self.dr.trunc(x)

    def lt(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p < q)

    def le(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p <= q)

    def gt(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p > q)

    def ge(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p >= q)

    def eq(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p == q)

    def ne(self, a: Any, b: Any) -> Any:
        return _cmp(self, a, b, lambda p, q: p != q)

    def where(self, mask: Any, a: Any, b: Any) -> Any:
        """A real: a where mask else b (mask a Python bool or an m.Bool)."""
        if isinstance(mask, bool):
            return a if mask else b
        return self.dr.select(mask, self.arr_real(a), self.arr_real(b))

    def as_real(self, mask: Any) -> Any:
        """1.0 / 0.0 of a comparison."""
        return self.where(mask, 1.0, 0.0)

    def add(self, a: Any, b: Any) -> Any:
        return b + a if isinstance(a, float) else a + b  # an array on the left keeps its type

    def sub(self, a: Any, b: Any) -> Any:
        if isinstance(a, float) and isinstance(b, float):
            return a - b
        return (self.arr_real(a) if isinstance(a, float) else a) - b

    def mul(self, a: Any, b: Any) -> Any:
        if isinstance(a, float) and isinstance(b, float):
            return a * b
        return a * b if not isinstance(a, float) else b * a

    def div(self, a: Any, b: Any) -> Any:
        if isinstance(a, float) and isinstance(b, float):
            return _ieee_div(a, b)
        return (self.arr_real(a) if isinstance(a, float) else a) / b

    def fmod(self, a: Any, b: Any) -> Any:
        if isinstance(a, float) and isinstance(b, float):
            try:
                return math.fmod(a, b)
            except ValueError:
                return math.nan
        a, b = self.arr_real(a), b
        return a - self.dr.trunc(a / b) * b

    def pow(self, a: Any, b: Any) -> Any:
        """C's pow: negative bases with integral exponents keep their sign, others give NaN."""
        if isinstance(a, float) and isinstance(b, float):
            return _cpow(a, b)
        dr = self.dr
        if isinstance(b, float) and b == int(b) and abs(b) <= 64:
            n = int(b)
            if n == 0:
                return self.arr_real(1.0) + 0.0 * a
            result = dr.power(a, abs(n))  # multiplications: exact for small integral exponents
            return 1.0 / result if n < 0 else result
        a = self.arr_real(a)
        b = self.arr_real(b) if isinstance(b, float) else b
        magnitude = dr.exp2(b * dr.log2(dr.abs(a)))
        integral = dr.trunc(b) == b
        odd = integral & (dr.abs(b - 2.0 * dr.trunc(b * 0.5)) == 1.0)
        signed = dr.select((a < 0.0) & odd, -magnitude, magnitude)
        signed = dr.select((a < 0.0) & ~integral, dr.nan, signed)
        signed = dr.select(b == 0.0, 1.0, signed)
        return dr.select((a == 0.0) & (b > 0.0), 0.0, signed)

    # ------------------------------------------------------------------ vectors

    def vec(self, x: Any, y: Any, z: Any) -> Any:
        if isinstance(x, float) and isinstance(y, float) and isinstance(z, float):
            return (x, y, z)
        return self.m.Array3f64(self.real(x), self.real(y), self.real(z))

    def comp(self, v: Any, i: int) -> Any:
        return v[i] if isinstance(v, tuple) else (v.x, v.y, v.z)[i]

    def vmap2(self, a: Any, b: Any, fn: Any) -> Any:
        return self.vec(*(fn(self.comp(a, i), self.comp(b, i)) for i in range(3)))

    def vscale(self, v: Any, s: Any) -> Any:
        return self.vec(*(self.mul(self.comp(v, i), s) for i in range(3)))

    def dot(self, a: Any, b: Any) -> Any:
        """(a0 b0 + a1 b1) + a2 b2, in that order."""
        c = [self.mul(self.comp(a, i), self.comp(b, i)) for i in range(3)]
        return self.add(self.add(c[0], c[1]), c[2])

    def cross(self, a: Any, b: Any) -> Any:
        a0, a1, a2 = (self.comp(a, i) for i in range(3))
        b0, b1, b2 = (self.comp(b, i) for i in range(3))
        return self.vec(self.sub(self.mul(a1, b2), self.mul(a2, b1)), self.sub(self.mul(a2, b0), self.mul(a0, b2)),
                        self.sub(self.mul(a0, b1), self.mul(a1, b0)))

    def length(self, v: Any) -> Any:
        return self.sqrt(self.dot(v, v))

    def normalize(self, v: Any) -> Any:
        """v (1/|v|); a vector shorter than EPSILON becomes [0,0,0] (BOOGA warns and goes on)."""
        length = self.length(v)
        if isinstance(length, float):
            return (0.0, 0.0, 0.0) if length < EPSILON else self.vscale(v, 1.0 / length)
        scaled = self.vscale(v, 1.0 / length)
        return self.dr.select(length < EPSILON, self.m.Array3f64(0.0), scaled)

    def truth(self, value: Any, kind: str) -> Any:
        """`if`'s truth (§4.2): |x| >= EPSILON; a vector if any component is; a string if not empty."""
        if kind == STRING:
            return value != ""
        if kind == REAL:
            return abs(value) >= EPSILON if isinstance(value, float) else self.dr.abs(value) >= EPSILON
        if isinstance(value, tuple):
            return any(abs(c) >= EPSILON for c in value)
        dr = self.dr
        return (dr.abs(value.x) >= EPSILON) | (dr.abs(value.y) >= EPSILON) | (dr.abs(value.z) >= EPSILON)


    def both(self, a: Any, b: Any) -> Any:
        if isinstance(a, bool) and isinstance(b, bool):
            return a and b
        return a & b if not isinstance(a, bool) else (b if a else False)

    def either(self, a: Any, b: Any) -> Any:
        if isinstance(a, bool) and isinstance(b, bool):
            return a or b
        return a | b if not isinstance(a, bool) else (True if a else b)


def _cmp(ops: Ops, a: Any, b: Any, fn: Any) -> Any:
    if isinstance(a, float) and isinstance(b, float):
        return bool(fn(a, b))
    return fn(ops.arr_real(a) if isinstance(a, float) else a, b)


def _ieee_div(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    if a == 0.0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _ieee1(fn: Any, x: float) -> float:
    """What C's libm returns where Python's math raises: NaN for a domain error, inf for overflow."""
    try:
        fn(x)
    except OverflowError:
        return math.inf
    except ValueError:
        if fn is math.log or fn is math.log10:
            return -math.inf if x == 0.0 else math.nan
        return math.nan
    return math.nan


def _cpow(a: float, b: float) -> float:
    try:
        return math.pow(a, b)
    except OverflowError:
        return math.inf if a > 0 or b == int(b) and int(b) % 2 == 0 else -math.inf
    except ValueError:
        if a == 0.0 and b < 0:
            return math.inf
        return math.nan
