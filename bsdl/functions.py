"""BOOGA modelling functions (AnimationFunction): parameter validation, AFT and the 10 shapes.

Pure numerics, spec §3. Warnings are returned as strings, never printed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

EPSILON: float = 1e-5
"""BOOGA's single global tolerance (PrimitiveTypes.h); always absolute."""


def _const(t: float, start: float) -> float:
    return start  # ignores t and the frame entirely


def _id(t: float, start: float) -> float:
    return t


def _pulse(t: float, start: float) -> float:
    return 0.0 if (t < 0.25 - EPSILON or t >= 0.75 - EPSILON) else 1.0


def _quad(t: float, start: float) -> float:
    return 4 * t * t - 4 * t + 1  # this exact form, not (2(t-1/2))^2, for bit equality


def _saw(t: float, start: float) -> float:
    return 0.0 if t + EPSILON >= 1 else t


def _smoothstep(t: float, start: float) -> float:
    return t * t * (3 - 2 * t)


def _sqrt(t: float, start: float) -> float:
    return math.sqrt(abs(t * 2 - 1))


def _step(t: float, start: float) -> float:
    return 0.0 if t < 0.5 - EPSILON else 1.0


def _triangle(t: float, start: float) -> float:
    return 2 * t if t < 0.5 else 2 - 2 * t  # no epsilon here, unlike the others


def _sin(t: float, start: float) -> float:
    return math.sin(t * math.pi * 20)


_SHAPES: dict[str, Callable[[float, float], float]] = {
    "id": _id,
    "const": _const,
    "sin": _sin,
    "saw": _saw,
    "step": _step,
    "pulse": _pulse,
    "smoothstep": _smoothstep,
    "triangle": _triangle,
    "quad": _quad,
    "sqrt": _sqrt,
}

FUNCTION_NAMES: tuple[str, ...] = tuple(_SHAPES)
"""The 10 modelling function names BOOGA knows (case-sensitive)."""


def aft(start: float, end: float, step: float, S: float, E: float, x: float) -> float:
    """Interval transformation AFT: frame x on action [S, E] -> function argument t (spec §3.2)."""
    if x <= S + EPSILON:
        return start  # not stepped (Q2)
    if x < E - EPSILON and start < end:
        t = start + ((x - S) / (E - S)) * (end - start)
        if step - EPSILON > 0:
            # Staircase on the mapped argument, grid anchored at 0, +eps in the floor (Q1, Q2).
            t = step * math.floor(t / step + EPSILON)
        return t
    return end  # not stepped either (Q2)


def shape(name: str, t: float, start: float = 0.0) -> float:
    """The bare function f(t) of spec §3.3; `start` is only used by `const`."""
    return _SHAPES[name](t, start)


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
