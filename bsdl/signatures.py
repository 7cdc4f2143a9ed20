"""Positional parameter signatures of BSDL keywords and the original's conversion rules (3.2)."""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

from .values import Value, as_real, format_value, is_matrix2, is_matrix3, is_vec2, is_vec3

TYPE_NAMES = {
    "R": "Real", "S": "String", "V": "Vector3D", "2": "Vector2D", "M": "TransMatrix3D",
    "m": "TransMatrix2D", "C": "Color", "A": "Value",
}  # fmt: skip

_VEC_STRING = re.compile(r"\s*\[([^\]]*)\]\s*\Z")


@dataclass(frozen=True, slots=True)
class Param:
    code: str  # a TYPE_NAMES key
    label: str
    repeat: str = ""  # "", "?", "+", "*"


@dataclass(frozen=True, slots=True)
class Signature:
    """One accepted parameter list, e.g. `R:radius V:centre`."""

    params: tuple[Param, ...]

    @classmethod
    def parse(cls, text: str) -> Signature:
        items = []
        for word in text.split():
            code_part, _, label = word.partition(":")
            repeat = ""
            if label and label[-1] in "?+*":
                label, repeat = label[:-1], label[-1]
            items.append(Param(code_part, label or TYPE_NAMES[code_part].lower(), repeat))
        return cls(tuple(items))

    @property
    def min_count(self) -> int:
        return sum(1 for p in self.params if p.repeat in ("", "+"))

    @property
    def max_count(self) -> int | None:
        if any(p.repeat in ("+", "*") for p in self.params):
            return None
        return len(self.params)

    def describe(self, keyword: str) -> str:
        parts = []
        for p in self.params:
            text = f"{TYPE_NAMES[p.code]} {p.label}"
            parts.append({"": text, "?": f"[{text}]", "+": f"{text}, ...", "*": f"[{text}, ...]"}[p.repeat])
        return f"{keyword} ({', '.join(parts)})" if parts else f"{keyword} (no parameters)"

    @functools.lru_cache(maxsize=4096)  # noqa: B019 - signatures are immutable and few
    def layout(self, count: int) -> tuple[Param, ...] | None:
        """The parameter slot for each of `count` values, or None if the count does not fit."""
        if count < self.min_count or (self.max_count is not None and count > self.max_count):
            return None
        required_after = [0] * (len(self.params) + 1)
        for i in range(len(self.params) - 1, -1, -1):
            required_after[i] = required_after[i + 1] + (1 if self.params[i].repeat in ("", "+") else 0)
        slots: list[Param] = []
        left = count
        for i, p in enumerate(self.params):
            spare = left - required_after[i + 1]
            if p.repeat == "":
                take = 1
            elif p.repeat == "?":
                take = 1 if spare >= 1 else 0
            else:
                take = spare
            slots.extend([p] * take)
            left -= take
        return tuple(slots) if left == 0 else None


def count_message(keyword: str, signatures: tuple[Signature, ...], provided: int) -> str:
    """The original's wording for a parameter count mismatch."""
    lows = [s.min_count for s in signatures]
    highs = [s.max_count for s in signatures]
    low = min(lows)
    high = None if any(h is None for h in highs) else max(h for h in highs if h is not None)
    exact = sorted({s.min_count for s in signatures if s.max_count == s.min_count})
    if len(signatures) > 1 and high is not None and len(exact) == len(signatures):
        need = " or ".join(str(n) for n in exact)
    elif high == low:
        need = str(low)
    elif high is None:
        need = f"at least {low}"
    else:
        need = f"between {low} and {high}"
    return f"specifier {keyword}: {need} parameter(s) required, {provided} provided"


def convert(value: Value, code: str) -> Value | None:
    """Convert a value to a parameter type as the original does, or None if impossible."""
    if code == "A":
        return value
    if code == "R":
        return as_real(value)
    if code == "S":
        return value if isinstance(value, str) else format_value(value)
    if code in ("V", "C"):
        if isinstance(value, str):
            value = _scan_vector(value, 3)
        return value if value is not None and is_vec3(value) else None
    if code == "2":
        if isinstance(value, str):
            value = _scan_vector(value, 2)
        return value if value is not None and is_vec2(value) else None
    if code == "M":
        return value if is_matrix3(value) else None
    if code == "m":
        return value if is_matrix2(value) else None
    raise AssertionError(code)


def _scan_vector(text: str, size: int) -> tuple[float, ...] | None:
    # The original scans "[x,y,z]" with sscanf; we accept only well-formed text.
    m = _VEC_STRING.match(text)
    if not m:
        return None
    parts = m.group(1).split(",")
    if len(parts) != size:
        return None
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        return None
