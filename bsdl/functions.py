"""BOOGA modelling functions (AnimationFunction): parameter validation, AFT and the 10 shapes.

Pure numerics, spec §3. Warnings are returned as strings, never printed.

Each formula is written once and serves both a Python float (the walker, one action at a time) and
a numpy float64 array (the plan, every action of a scene at once): the same IEEE operations in the
same order for each element, so both give the same bits. Both sides of a condition are computed and
one is then picked (`_where`); the side not picked is kept finite (a guarded divisor, a NaN-safe
floor) so that a float never raises for a branch the original would not have taken. `sqrt` is
correctly rounded everywhere; `math.sin` and `np.sin` (float64) both call the C library here, which
the tests check, and the posed-scene hash rounds matrices to 30 bits besides.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

EPSILON: float = 1e-5
"""BOOGA's single global tolerance (PrimitiveTypes.h); always absolute."""

Real = TypeVar("Real", float, np.ndarray)
"""A Python float or a float64 array: the functions below take either, elementwise."""


def _where(cond, a, b):  # noqa: ANN001, ANN202 - float or array in, the same out
    """np.where for arrays; for a float the chosen value (both were already evaluated)."""
    if isinstance(cond, np.ndarray):
        return np.where(cond, a, b)
    return a if cond else b


def _floor(x):  # noqa: ANN001, ANN202
    if isinstance(x, np.ndarray):
        return np.floor(x)
    return float(math.floor(x)) if math.isfinite(x) else x  # as np.floor: inf and NaN stay


def _sqrt(x):  # noqa: ANN001, ANN202
    return np.sqrt(x) if isinstance(x, np.ndarray) else math.sqrt(x)


def _sine(x):  # noqa: ANN001, ANN202
    return np.sin(x) if isinstance(x, np.ndarray) else math.sin(x)


def _const(t: Real, start: Real) -> Real:
    return start  # ignores t and the frame entirely


def _id(t: Real, start: Real) -> Real:
    return t


def _pulse(t: Real, start: Real) -> Real:
    return _where((t < 0.25 - EPSILON) | (t >= 0.75 - EPSILON), 0.0, 1.0)


def _quad(t: Real, start: Real) -> Real:
    return 4 * t * t - 4 * t + 1  # this exact form, not (2(t-1/2))^2, for bit equality


def _saw(t: Real, start: Real) -> Real:
    return _where(t + EPSILON >= 1, 0.0, t)


def _smoothstep(t: Real, start: Real) -> Real:
    return t * t * (3 - 2 * t)


def _sqrt_shape(t: Real, start: Real) -> Real:
    return _sqrt(abs(t * 2 - 1))


def _step(t: Real, start: Real) -> Real:
    return _where(t < 0.5 - EPSILON, 0.0, 1.0)


def _triangle(t: Real, start: Real) -> Real:
    return _where(t < 0.5, 2 * t, 2 - 2 * t)  # no epsilon here, unlike the others


def _sin(t: Real, start: Real) -> Real:
    return _sine(t * math.pi * 20)


_SHAPES: dict[str, Callable[[Real, Real], Real]] = {
    "id": _id,
    "const": _const,
    "sin": _sin,
    "saw": _saw,
    "step": _step,
    "pulse": _pulse,
    "smoothstep": _smoothstep,
    "triangle": _triangle,
    "quad": _quad,
    "sqrt": _sqrt_shape,
}

FUNCTION_NAMES: tuple[str, ...] = tuple(_SHAPES)
"""The 10 modelling function names BOOGA knows (case-sensitive)."""

_BY_INDEX = tuple(_SHAPES.values())


def aft(start: Real, end: Real, step: Real, S: Real, E: Real, x: Real) -> Real:
    """Interval transformation AFT: frame x on action [S, E] -> function argument t (spec §3.2).
    Floats or arrays (elementwise)."""
    # Inside [S + eps, E - eps), so E - S > 0 wherever this value is kept; the guard only spares
    # a float the division by zero of a branch it does not take.
    t = start + ((x - S) / _where(E > S, E - S, 1.0)) * (end - start)
    stepped = step - EPSILON > 0
    safe_step = _where(stepped, step, 1.0)
    # Staircase on the mapped argument, grid anchored at 0, +eps in the floor (Q1, Q2).
    t = _where(stepped, safe_step * _floor(t / safe_step + EPSILON), t)
    inside = (x < E - EPSILON) & (start < end)
    # The ends are not stepped (Q2).
    return _where(x <= S + EPSILON, start, _where(inside, t, end))


def shape(name: str, t: Real, start: Real = 0.0) -> Real:
    """The bare function f(t) of spec §3.3; `start` is only used by `const`."""
    return _SHAPES[name](t, start)


def shape_each(fn: np.ndarray, t: np.ndarray, start: np.ndarray, present: Iterable[int] | None = None) -> np.ndarray:
    """f_i(t_i) for arrays: fn[i] indexes FUNCTION_NAMES, start[i] is that function's start (for
    `const`). `present`: the indices that can occur in fn (all ten if not given)."""
    out = np.empty_like(t)
    for i in range(len(_BY_INDEX)) if present is None else present:
        sel = fn == i
        if sel.any():
            out[sel] = _BY_INDEX[i](t[sel], start[sel])
    return out


@dataclass(frozen=True, slots=True)
class ModellingFunction:
    """One action's modelling function with its (already validated) start/end/step."""

    name: str = "id"
    start: float = 0.0
    end: float = 1.0
    step: float = 0.0

    def __post_init__(self) -> None:
        # Direct construction skips validation; an unknown name would only fail later in value().
        if self.name not in _SHAPES:
            raise ValueError(
                f"unknown modelling function {self.name!r}; use create() for the id fallback"
            )

    @classmethod
    def create(
        cls, name: str = "id", start: float = 0.0, end: float = 1.0, step: float = 0.0
    ) -> tuple[ModellingFunction, list[str]]:
        """Validate like BOOGA's setParameters and return (function, warnings)."""
        return validate_function(name, start, end, step)

    def argument(self, S: float, E: float, x: float) -> float:
        """The function argument t = AFT(S, E, x)."""
        return aft(self.start, self.end, self.step, S, E, x)

    def value(self, S: float, E: float, x: float) -> float:
        """f(AFT(S, E, x)): the function evaluated at frame x of an action on [S, E]."""
        return _SHAPES[self.name](self.argument(S, E, x), self.start)


def validate_function(
    name: str, start: float = 0.0, end: float = 1.0, step: float = 0.0
) -> tuple[ModellingFunction, list[str]]:
    """Apply the unknown-name fallback and the start/end/step reset rule (spec §3.1, Q15)."""
    warnings: list[str] = []
    if name not in _SHAPES:
        warnings.append(f"unknown function {name!r} -> id")
        name = "id"
    start, end, step = float(start), float(end), float(step)
    # Written as one positive test so that NaN also fails it and resets.
    if not (0 <= start <= 1 and 0 <= end <= 1 and 0 <= step <= 1 and start <= end):
        warnings.append("bad start/end/step -> 0,1,0")
        start, end, step = 0.0, 1.0, 0.0
    return ModellingFunction(name, start, end, step), warnings
