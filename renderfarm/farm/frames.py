"""Frame specs and frame file names.

Specs: comma-separated items, each a value (`12.5`, `-3`), a half-open range `start:stop[:step]`
(Python slice semantics: `0:24:0.5` is 48 frames, 0 to 23.5) or an inclusive range
`start-end[xstep]` as render farm managers and fileseq write them (`1-10` is 1 to 10, `1-10x2` is
1, 3, 5, 7, 9, `0-23.5x0.5` ends at 23.5; negative ends: `-5-5`, `-10--2x2`; the step is positive
and the range counts down when start > end, `10-1`). Forms mix: `1-10,20:30`. Frames are real
numbers."""

from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation

from renderfarm.errors import RenderError

MAX_FRAMES = 1_000_000
# Frame files are named with a frame's decimals exactly (frame_stem); beyond this many a
# value is more likely a typo than a frame, and its name would grow without bound.
MAX_DECIMALS = 9
_PLAIN_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)


_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)"
# start-end[xstep]: the "-" between the ends is the first one after the start's own sign.
_INCLUSIVE = re.compile(rf"\s*(-?{_NUMBER})\s*-\s*(-?{_NUMBER})\s*(?:x\s*(-?{_NUMBER}))?\s*")
_FORMS = ("expected a frame (12.5), an inclusive range start-end[xstep] (1-10, 1-10x2) "
          "or a half-open range start:stop[:step] (0:24:0.5)")


def _error(spec: str, what: str) -> RenderError:
    """A frame spec error that also lists the accepted forms: whatever went wrong, the user sees
    how to write it (a typo in one form is often the other form half-remembered)."""
    return RenderError(f"frame spec {spec!r}: {what}; {_FORMS}")


def _number(text: str, spec: str, part: str) -> Decimal:
    """The finite number `text`, one field of the item `part` of `spec`."""
    text = text.strip()
    if not text:  # `1:`, `:5`, `0:2:`: an end or the step left out
        raise _error(spec, f"{part!r} is missing a number")
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise _error(spec, f"{text!r} is not a number") from None
    if not value.is_finite():
        raise _error(spec, f"{text!r} is not a finite number")
    if not _PLAIN_NUMBER.fullmatch(text):  # Decimal also takes 1_0 and other scripts' digits
        raise _error(spec, f"{text!r} is not a number written with the digits 0-9")
    exponent = value.normalize().as_tuple().exponent
    if isinstance(exponent, int) and -exponent > MAX_DECIMALS:  # before a float rounds it away
        raise _error(spec, f"{text} has more than {MAX_DECIMALS} decimals")
    return value


def _count(count: int, spec: str) -> None:
    if count > MAX_FRAMES:
        raise _error(spec, f"{count} frames (more than {MAX_FRAMES})")


def _inclusive(match: re.Match[str], part: str, spec: str) -> list[Decimal]:
    """The frames of start-end[xstep], both ends included (when on the step's grid)."""
    start, end = _number(match[1], spec, part), _number(match[2], spec, part)
    step = _number(match[3], spec, part) if match[3] else Decimal(1)
    if step == 0:
        raise _error(spec, "step must not be 0")
    if step < 0:
        raise _error(spec, f"the step of {part!r} must be positive "
                     "(start-end[xstep] counts down by itself when start > end, e.g. 10-1)")
    if end < start:
        step = -step  # fileseq's and the farm managers' 10-1: 10, 9, ..., 1
    count = math.floor((end - start) / step) + 1  # exact: decimal arithmetic
    _count(count, spec)
    return [start + k * step for k in range(count)]


def parse_frames(spec: str) -> list[float]:
    """The frames of a spec, in the order written (duplicates removed, first kept).

    Ranges are computed in decimal arithmetic (start + k*step), so `0:1:0.1` gives exactly the
    frames 0, 0.1, ..., 0.9 and never 0.30000000000000004 or a spurious extra frame (and
    `0-1x0.1` gives those and 1)."""
    frames: list[float] = []
    seen: set[float] = set()
    if not spec or not spec.strip():
        raise RenderError(f"empty frame spec; {_FORMS}")
    for part in spec.split(","):
        part = part.strip()
        if not part:
            raise _error(spec, "empty item between commas")
        fields = part.split(":")
        inclusive = _INCLUSIVE.fullmatch(part) if len(fields) == 1 else None
        if inclusive:
            values = _inclusive(inclusive, part, spec)
        elif len(fields) == 1:
            try:  # Decimal's own syntax too, as before: 1e3, +5
                Decimal(part)
            except InvalidOperation:
                # "-" past a leading sign: meant as start-end, but not one
                what = "is neither a frame nor a range" if "-" in part[1:] else "is not a number"
                raise _error(spec, f"{part!r} {what}") from None
            values = [_number(part, spec, part)]
        elif len(fields) in (2, 3):
            start, stop = _number(fields[0], spec, part), _number(fields[1], spec, part)
            step = _number(fields[2], spec, part) if len(fields) == 3 else Decimal(1)
            if step == 0:
                raise _error(spec, "step must not be 0")
            count = max(0, math.ceil((stop - start) / step))
            _count(count, spec)
            values = [start + k * step for k in range(count)]
            if not values:
                raise _error(spec, f"range {part!r} is empty (half-open: stop is excluded)")
        else:
            raise _error(spec, f"{part!r} is neither a frame nor a range")
        for v in values:
            f = float(v) + 0.0  # -0 is frame 0 (one frame, one file)
            if not math.isfinite(f):  # 1e400: a finite decimal, but no frame a float can hold
                raise _error(spec, f"frame {v} is too large")
            decimals = len(format(Decimal(repr(abs(f))), "f").partition(".")[2].rstrip("0"))
            if decimals > MAX_DECIMALS:
                raise _error(spec, f"frame {v} has more than {MAX_DECIMALS} decimals")
            if f not in seen:
                seen.add(f)
                frames.append(f)
    return frames


def frame_stem(frame: float) -> str:
    """A stable, collision-free name for a real frame value: the sign, the integer part
    zero-padded to 6 digits, the fraction to at least 6 (12.5 -> frame_+000012.500000), longer
    only where the value needs it (0.3000001 -> frame_+000000.3000001: it would have been
    0.3's name). The digits are the float's shortest exact decimal (repr), so a name never
    depends on rounding. Non-negative frames below 1,000,000 sort in frame order by name (a
    longer fraction sorts after its 6-digit prefix, since "." < "0"); negative ones sort after
    them and by magnitude, as sign-magnitude numbers do (the manifest and the movie order by
    value, never by name)."""
    sign = "-" if frame < 0 else "+"
    digits = format(Decimal(repr(abs(frame))), "f")  # repr: the shortest decimal that is this float
    whole, _, frac = digits.partition(".")
    frac = frac.rstrip("0").ljust(6, "0")
    return f"frame_{sign}{int(whole):06d}.{frac}"


def frame_filename(frame: float) -> str:
    """The frame's EXR file name: frame_stem + ".exr"."""
    return f"{frame_stem(frame)}.exr"
