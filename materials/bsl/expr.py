"""What the compiler's parts share: a compiled expression (its type, its value if constant, its
closure), what is known of a variable, and a run's state."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .values import Ops

_NOT_CONST = object()


@dataclass(slots=True)
class Known:
    """What compilation knows of a variable at a point of the program: its type and, where it
    holds the same value on every lane, that value."""

    kind: str
    const: Any = _NOT_CONST


@dataclass(slots=True)
class E:
    """A compiled expression: its static type, its value if constant, and the closure that
    computes it from a run's State."""

    kind: str
    const: Any
    fn: Callable[[State], Any]

    @property
    def is_const(self) -> bool:
        return self.const is not _NOT_CONST


def _const(kind: str, value: Any) -> E:
    return E(kind, value, lambda st: value)


class State:
    """One run's variables (slots and the context variables by name) and the lanes that are active."""

    __slots__ = ("ops", "host", "vars", "active")

    def __init__(self, ops: Ops, host: Any, vars: dict, active: Any) -> None:
        self.ops, self.host, self.vars, self.active = ops, host, vars, active

    def fork(self, mask: Any) -> State:
        active = mask if self.active is True else self.ops.both(self.active, mask)
        return State(self.ops, self.host, dict(self.vars), active)
