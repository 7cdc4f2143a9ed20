"""BSDL values and expressions (framework/base/src/Value.C): types, operators, built-in functions.

Values are plain immutable Python data: float (Real), str (String), a tuple of 2 or 3 floats
(Vector2D, Vector3D) and a tuple of tuples (TransMatrix2D/3D, row vectors as written).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

Value = float | str | tuple

_NUMERIC_STRING = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*\Z")


class ExpressionError(Exception):
    """An incompatible operation; the original printed a fatal error and exited."""


def type_name(value: Value) -> str:
    """The original's name for a value's type (used in messages)."""
    if isinstance(value, float):
        return "Real"
    if isinstance(value, str):
        return "String"
    if is_vector(value):
        return "Vector2D" if len(value) == 2 else "Vector3D"
    if value and len(value[0]) == 2:
        return "TransMatrix2D"
    return "TransMatrix3D"


def is_vector(value: Value) -> bool:
    return isinstance(value, tuple) and bool(value) and isinstance(value[0], float)


def is_vec3(value: Value) -> bool:
    return isinstance(value, tuple) and len(value) == 3 and isinstance(value[0], float)


def is_vec2(value: Value) -> bool:
    return isinstance(value, tuple) and len(value) == 2 and isinstance(value[0], float)


def is_matrix3(value: Value) -> bool:
    return isinstance(value, tuple) and len(value) in (3, 4) and all(is_vec3(r) for r in value)


def is_matrix2(value: Value) -> bool:
    return isinstance(value, tuple) and len(value) in (2, 3) and all(is_vec2(r) for r in value)


def numeric_string(value: str) -> float | None:
    """The number a string spells entirely, or None (the original's `"3"` counts as a Real)."""
    if _NUMERIC_STRING.match(value):
        return float(value)
    return None


def as_real(value: Value) -> float | None:
    """Value as a Real (a real, or a string that is entirely a number), else None."""
    if isinstance(value, float):
        return value
    if isinstance(value, str):
        return numeric_string(value)
    return None


def format_value(value: Value) -> str:
    """Text of a value as the original formats it (%g for numbers, `[x, y, z]` for vectors)."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return value
    return "[" + ", ".join(format_value(v) for v in value) + "]"


def make_vector(items: list[Value]) -> tuple[Value, str | None]:
    """Build a vector or matrix literal; returns (value, error message or None)."""
    n = len(items)
    if n < 2 or n > 4:
        return (0.0, 0.0, 0.0), "invalid number of elements in vector"
    reals = [as_real(v) if isinstance(v, (float, str)) else None for v in items]
    if all(r is not None for r in reals):
        if n == 4:
            return (0.0, 0.0, 0.0), "invalid number of elements in vector"
        return tuple(reals), None  # type: ignore[arg-type]
    if all(is_vec3(v) for v in items) and n in (3, 4):
        return tuple(items), None  # type: ignore[arg-type]
    if all(is_vec2(v) for v in items) and n in (2, 3):
        return tuple(items), None  # type: ignore[arg-type]
    return (0.0, 0.0, 0.0), "type/number mismatch in vector/matrix"


def _incompatible(op: str, a: Value, b: Value | None = None) -> ExpressionError:
    if b is None:
        return ExpressionError(f"operand {type_name(a)} is incompatible with unary {op}")
    return ExpressionError(f"operands {type_name(a)} and {type_name(b)} are incompatible with {op!r}")


def divide(a: float, b: float) -> float:
    """C's double division: IEEE semantics as in the C++ original (a zero divisor gives
    +-inf or NaN, no exception; the building system divides the same way)."""
    if b == 0.0:
        if a == 0.0 or math.isnan(a):
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


def _matrix4(m: tuple) -> list[list[float]]:
    """Rows of a 3D matrix literal as 4x4 (row-vector convention, translation in row 3)."""
    rows = [list(r) + [0.0] for r in m[:3]]
    rows.append(list(m[3]) + [1.0] if len(m) == 4 else [0.0, 0.0, 0.0, 1.0])
    return rows


def _matrix3(m: tuple) -> list[list[float]]:
    rows = [list(r) + [0.0] for r in m[:2]]
    rows.append(list(m[2]) + [1.0] if len(m) == 3 else [0.0, 0.0, 1.0])
    return rows


def _matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    n = len(a)
    return [[sum(a[i][k] * b[k][j] for k in range(n)) for j in range(n)] for i in range(n)]


def _pack(rows: list[list[float]]) -> tuple:
    n = len(rows)
    return tuple(tuple(r[: n - 1]) for r in rows)


def binary(op: str, a: Value, b: Value) -> Value:
    """Apply a BSDL binary operator with the original's type rules; raises ExpressionError."""
    if isinstance(a, str) and op == "+":
        return a + format_value(b)
    if isinstance(a, float) and isinstance(b, str):
        rb = numeric_string(b)
        if rb is None:
            raise _incompatible(op, a, b)
        b = rb
    if isinstance(a, float) and isinstance(b, float):
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        return divide(a, b)
    if is_vector(a) and isinstance(b, str) and op in "*/":
        rb = numeric_string(b)
        if rb is None:
            raise _incompatible(op, a, b)
        b = rb
    if is_vector(a) and is_vector(b) and len(a) == len(b) and op in "+-":
        sign = 1.0 if op == "+" else -1.0
        return tuple(x + sign * y for x, y in zip(a, b))
    if op == "*":
        if isinstance(a, float) and is_vector(b):
            return tuple(a * y for y in b)
        if is_vector(a) and isinstance(b, float):
            return tuple(x * b for x in a)
        if is_vec3(a) and is_vec3(b):
            return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
        if is_vec3(a) and is_matrix3(b):
            m = _matrix4(b)
            p = [a[0], a[1], a[2], 1.0]
            return tuple(sum(p[k] * m[k][j] for k in range(4)) for j in range(3))
        if is_vec2(a) and is_matrix2(b):
            m = _matrix3(b)
            p = [a[0], a[1], 1.0]
            return tuple(sum(p[k] * m[k][j] for k in range(3)) for j in range(2))
        if is_matrix3(a) and is_matrix3(b):
            return _pack(_matmul(_matrix4(a), _matrix4(b)))
        if is_matrix2(a) and is_matrix2(b):
            return _pack(_matmul(_matrix3(a), _matrix3(b)))
    if op == "/" and is_vector(a) and isinstance(b, float):
        return tuple(divide(x, b) for x in a)
    raise _incompatible(op, a, b)


def negate(a: Value) -> Value:
    """Unary minus (reals and vectors only)."""
    if isinstance(a, float):
        return -a
    if is_vector(a):
        return tuple(-x for x in a)
    raise _incompatible("-", a)


class Drand48:
    """drand48() exactly: the original's rand() used it unseeded (glibc's default state)."""

    __slots__ = ("state",)
    _A, _C, _M = 0x5DEECE66D, 0xB, 1 << 48

    def __init__(self) -> None:
        self.state = 0x1234ABCD330E

    def __call__(self) -> float:
        self.state = (self._A * self.state + self._C) % self._M
        return self.state / self._M


@dataclass(frozen=True, slots=True)
class Builtin:
    """A built-in function of the global namespace."""

    name: str
    arity: int
    fn: Callable[..., float]


def _sqrt(x: float) -> float:
    if x < 0:
        raise ValueError("illegal root operation")
    return math.sqrt(x)


def _log(base10: bool) -> Callable[[float], float]:
    def fn(x: float) -> float:
        if x < 0:
            raise ValueError("illegal log operation")
        if x == 0:
            return -math.inf
        return math.log10(x) if base10 else math.log(x)

    return fn


def _pow(b: float, e: float) -> float:
    try:
        result = math.pow(b, e)
    except OverflowError:
        return math.inf
    except ValueError:
        return math.nan
    return result


def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _degrees_inverse(fn: Callable[[float], float]) -> Callable[[float], float]:
    def wrapped(x: float) -> float:
        try:
            return math.degrees(fn(x))
        except ValueError:
            return math.nan

    return wrapped


def _trig(fn: Callable[[float], float]) -> Callable[[float], float]:
    def wrapped(x: float) -> float:
        if math.isinf(x) or math.isnan(x):
            return math.nan
        return fn(math.radians(x))

    return wrapped


BUILTINS: dict[str, Builtin] = {
    b.name: b
    for b in (
        Builtin("sin", 1, _trig(math.sin)),
        Builtin("cos", 1, _trig(math.cos)),
        Builtin("tan", 1, _trig(math.tan)),
        Builtin("asin", 1, _degrees_inverse(math.asin)),
        Builtin("acos", 1, _degrees_inverse(math.acos)),
        Builtin("atan", 1, _degrees_inverse(math.atan)),
        Builtin("sqrt", 1, _sqrt),
        Builtin("pow", 2, _pow),
        Builtin("exp", 1, _exp),
        Builtin("log", 1, _log(True)),
        Builtin("ln", 1, _log(False)),
        Builtin("rand", 0, lambda: 0.0),  # replaced per parse by a Drand48 stream (see builder)
    )
}
