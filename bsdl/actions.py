"""BOOGA ActionInfo: action timing validation, computeValue and computeTicks (spec §2).

Operation order follows the original exactly so results are bit-for-bit equal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TypeVar

from bsdl.functions import ModellingFunction

_T = TypeVar("_T")


@dataclass(frozen=True, slots=True)
class ActionTiming:
    """Validated `action (startframe, endframe, times, wait)`; times 0 means endless both ways."""

    startframe: float = 0.0
    endframe: float = 1.0
    times: int = 1
    wait: float = 0.0

    @classmethod
    def create(
        cls,
        startframe: float = 0.0,
        endframe: float = 1.0,
        times: float = 1,
        wait: float = 0.0,
        *,
        compat_booga: bool = False,
    ) -> tuple[ActionTiming, list[str]]:
        """Validate like BOOGA's setParameters and return (timing, warnings)."""
        return validate_timing(startframe, endframe, times, wait, compat_booga=compat_booga)


def validate_timing(
    startframe: float,
    endframe: float,
    times: float = 1,
    wait: float = 0.0,
    *,
    compat_booga: bool = False,
) -> tuple[ActionTiming, list[str]]:
    """Spec §2.1; `compat_booga` keeps Q16 (truncate `times` before the sign check)."""
    warnings: list[str] = []
    S, E, W = float(startframe), float(endframe), float(wait)
    if not S < E:  # reset, not swapped (Q15); NaN also resets
        warnings.append(f"startframe {S:g} >= endframe {E:g} -> 0,1")
        S, E = 0.0, 1.0
    if W < 0:
        warnings.append(f"negative wait {W:g} -> 0")
        W = 0.0
    times = float(times)
    if not math.isfinite(times):
        warnings.append(f"times {times} is not finite -> 1")
        T = 1
    elif compat_booga:
        T = math.trunc(times)  # C++ (long) first, so -0.5 becomes 0 = endless (Q16)
        if T < 0:
            warnings.append("negative times -> 1")
            T = 1
    elif times < 0:  # Q16 fixed: check the sign before truncating
        warnings.append("negative times -> 1")
        T = 1
    else:
        T = math.trunc(times)
    return ActionTiming(S, E, T, W), warnings


def compute_value(fn: ModellingFunction, timing: ActionTiming, frame: float) -> float:
    """computeValue: f(AFT(S, E, frame)), ignoring times and wait (spec §2.2)."""
    return fn.value(timing.startframe, timing.endframe, float(frame))


def compute_ticks(fn: ModellingFunction, timing: ActionTiming, frame: float) -> float:
    """computeTicks: repetitions, pauses and run-to-run accumulation (spec §2.3)."""
    S, E, T = timing.startframe, timing.endframe, timing.times
    x = float(frame)

    def F(v: float) -> float:
        return fn.value(S, E, v)

    if T == 1:
        return F(x)  # W has no effect at all with a single run
    P = (E - S) + timing.wait
    a = (x - S) / P
    b = F(E) - F(S)  # gain of one run; not special-cased even when ~1e-16 (Q18)
    if T == 0:
        if a >= 0:
            k = math.floor(a)
            return b * k + F(S + P * (a - k))
        m = math.floor(abs(a))
        return (-b) * (m + 1) + F(S + P * (1 - (abs(a) - m)))
    if T <= a:
        return b * (T - 1) + F(E)  # after the last run and its pause
    if a <= 1:
        return F(x)  # before S, first run, first pause
    k = math.floor(a)
    return b * k + F(S + P * (a - k))


def tumble_parameter(fn: ModellingFunction, timing: ActionTiming, frame: float) -> float:
    """Tumble curve parameter u = clamp(computeValue, 0, 1); tumble never uses ticks (spec §5.5)."""
    return min(max(compute_value(fn, timing, frame), 0.0), 1.0)


def tumble_timing_warnings(timing: ActionTiming) -> list[str]:
    """Q6: tumble ignores times and wait; say so when they are not the defaults."""
    if timing.times != 1 or timing.wait != 0:
        return [f"tumble ignores times={timing.times} and wait={timing.wait:g}"]
    return []


def startframe_order(items: Iterable[_T], startframe: Callable[[_T], float]) -> list[_T]:
    """Order like BOOGA's adoptAction: by validated startframe, ties in input order (§4.2)."""
    return sorted(items, key=startframe)  # sorted() is stable, which gives the tie rule
