"""Frame file names: the pattern a folder's EXR sequence is named by (`--name`).

A pattern is a file name stem in which one run of `#` stands for the frame number,
zero-padded to the run's length as Blender does (`shot_###` names frame 12 `shot_012.exr`);
a pattern without any gets `.####` appended (`swing` -> `swing.0012.exr`). A user's pattern
(`--name`, FrameNaming.parse) with two runs (`a##b##`) or a printf number (`%04d`) is refused:
either would leave what looks like the frame number literal in every name. A job file written
before that rule may record such a pattern: its last run is the frame, so the folder keeps its
names. The default is `<scene stem>.####` (default_naming): names that sequence tools
(fileseq, ffmpeg's image2, OpenImageIO's `#` wildcards, Nuke, RV) open as one sequence.

The rules, chosen from what the tools do with real files (tests/renderfarm/test_naming.py):

- Integer frames: the frame number padded to the run's length, never truncated (frame 12345
  with `####` is `12345`: fileseq, ffmpeg's `%04d` and oiiotool read 9998..10002 as one sequence).
- Negative frames: the sign counts in the padding, as C's and Python's `%04d` write it (`-012`
  for -12 with `####`). fileseq reads -5..5 so as ONE sequence and OpenImageIO's `#`/`%04d`
  wildcards with `--frames -5-5` expand to exactly these names; with the sign outside the padding
  (`-0012`, Blender's and ffmpeg's way) fileseq splits the folder into two sequences of different
  padding and oiiotool finds none of the negative files. ffmpeg's image2 demuxer alone wants
  `-0012` for a negative -start_number: it reads the non-negative frames of such a folder only.
- Fractional frames: fileseq's sub-frame form (`findSequencesOnDisk(allow_subframes=True)`), the
  padded integer part, `.`, and a fraction of a fixed number of decimals (at least
  SUBFRAME_DECIMALS: 12.5 -> `swing.0012.5000`, -0.5 -> `swing.-000.5000`). fileseq groups only
  names of the same decimal count (and integer-named frames apart from fractional ones), so every
  frame of a sub-frame job, integers too, takes the same count (12 -> `swing.0012.0000`):
  `FrameNaming.for_frames(frames)` decides, once, when a folder's job is created; its JSON form
  records it. A frame with more decimals than its naming's gets a longer fraction (the names
  never collide, for any frame of up to frames.MAX_DECIMALS decimals) but falls outside the
  sequence, as a fractional frame in an integer-named folder does.
- Names never collide: the frame's digits are its float's shortest exact decimal (repr), so a
  name never depends on rounding; integer names hold no `.` in the frame's place, fractional ones
  always do.

LEGACY_NAMING keeps the names of folders rendered before patterns existed (frames.frame_stem,
`frame_+000012.500000.exr`): the job file records which naming a folder uses."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

from renderfarm.errors import RenderError

from .frames import MAX_DECIMALS, frame_stem

LEGACY = "legacy"  # the legacy naming's pattern and JSON form (no user pattern lacks a '#')
SUBFRAME_DECIMALS = 4  # fileseq's own default sub-frame precision ("#.#" is 4 and 4 digits)
# Room under NAME_MAX (255 bytes) for the frame's digits, ".exr" and atomic_path's temporary
# name ("." + stem + ".XXXXXXXX.exr.tmp").
MAX_PATTERN_BYTES = 200
_LAST_RUN = re.compile(r"#+(?!.*#)", re.S)
_RUNS = re.compile(r"#+")
# printf's integer conversions as sequence tools write them (ffmpeg's image2, oiiotool, Nuke):
# %d, %4d, %04d. A literal % ("100%_###") is no such pattern.
_PRINTF = re.compile(r"%0?\d*d")
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _frame_digits(frame: float) -> tuple[str, str, str]:
    """(sign, whole digits, fraction digits without trailing zeros) of a finite frame."""
    if not math.isfinite(frame):
        raise RenderError(f"frame {frame} is not a finite number")
    sign = "-" if frame < 0 else ""  # -0.0 is frame 0
    digits = format(Decimal(repr(abs(frame))), "f")  # repr: the shortest decimal that is this float
    whole, _, frac = digits.partition(".")
    return sign, whole, frac.rstrip("0")


def _check_pattern(pattern: str) -> None:
    """RenderError unless `pattern` (with a '#') is a safe file name stem that sequence tools read."""
    shown = repr(pattern)
    if not pattern.strip():
        raise RenderError("frame name pattern is empty")
    if "/" in pattern:
        raise RenderError(f"frame name pattern {shown} contains '/': it names the files in the output "
                          "folder, not a folder (use --out for that)")
    if _CONTROL.search(pattern):
        raise RenderError(f"frame name pattern {shown} contains a control character (NUL, newline, ...)")
    if pattern.startswith("."):
        raise RenderError(f"frame name pattern {shown} starts with '.': the files would be hidden, "
                          "and sequence tools skip hidden files")
    if len(pattern.encode("utf-8", "surrogateescape")) > MAX_PATTERN_BYTES:
        raise RenderError(f"frame name pattern {pattern[:40]!r}... is longer than {MAX_PATTERN_BYTES} bytes")
    run = _LAST_RUN.search(pattern)
    if run is None:
        raise RenderError(f"frame name pattern {shown} has no '#' for the frame number")
    before, after = pattern[:run.start()], pattern[run.end():]
    # Sequence tools take the digits (and a '-') next to the number as part of it: shot1### would
    # be read as frames 1000.., shot-### as negative frames.
    if before[-1:].isdigit() or before.endswith("-") or after[:1].isdigit():
        raise RenderError(f"frame name pattern {shown}: put a separator such as '.' or '_' between the #s "
                          "and a digit or '-' next to them (sequence tools would read them as part of "
                          "the frame number)")


def _check_user_pattern(pattern: str) -> None:
    """RenderError for what a user's pattern may not hold on top of _check_pattern: a second run
    of `#` (only the last would be the frame, the other staying literal: `a##b##` -> `a##b00`)
    and a printf number (`%04d`: the frame would go into an appended `.####` instead). Not checked
    for a job file's pattern, which an older version may have accepted for a folder of frames."""
    shown = repr(pattern)
    printf = _PRINTF.search(pattern)
    if printf:
        raise RenderError(f"frame name pattern {shown} holds the printf number {printf[0]!r}: "
                          f"use {'#' * _printf_width(printf[0])} for {printf[0]} (one # per digit)")
    runs = _RUNS.findall(pattern)
    if len(runs) > 1:
        raise RenderError(f"frame name pattern {shown} has {len(runs)} runs of '#': use one run of # for the "
                          "frame number (e.g. shot_####)")


def _printf_width(conversion: str) -> int:
    """The digits a printf integer conversion pads to (%04d: 4; %d: 1)."""
    digits = conversion[1:-1].lstrip("0")
    return int(digits) if digits else 1


@dataclass(frozen=True)
class FrameNaming:
    """How a folder's frame files are named: `pattern` (the last run of `#` is the frame number,
    or LEGACY for frames.frame_stem's names) and `decimals`: 0 for a folder of integer frames,
    else the sub-frame names' decimal count (see the module docstring). Build one with parse,
    default_naming or from_json; invalid fields raise RenderError."""

    pattern: str
    decimals: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.decimals, int) or not 0 <= self.decimals <= MAX_DECIMALS:
            raise RenderError(f"frame naming decimals must be 0 to {MAX_DECIMALS}, not {self.decimals!r}")
        if self.pattern == LEGACY:
            if self.decimals:
                raise RenderError("the legacy frame naming has no decimals setting")
            return
        _check_pattern(self.pattern)

    @classmethod
    def parse(cls, text: str) -> FrameNaming:
        """The naming of a user's `--name PATTERN` (integer frames; see for_frames): surrounding
        blanks and a trailing `.exr` are dropped, `.####` is appended to a pattern without `#`;
        one run of `#` at most and no printf number (`%04d`), else RenderError."""
        pattern = text.strip()
        if pattern.lower().endswith(".exr"):
            pattern = pattern[:-4]
        _check_user_pattern(pattern)
        if pattern and "#" not in pattern:
            pattern = pattern.rstrip(".") + ".####"  # `shot.` is shot.0012, not shot..0012
        return cls(pattern)

    @property
    def legacy(self) -> bool:
        """Whether this is LEGACY_NAMING (frames.frame_stem's names)."""
        return self.pattern == LEGACY

    @property
    def subframes(self) -> bool:
        """Whether every frame is named in fileseq's sub-frame form (swing.0012.0000)."""
        return self.decimals > 0

    def for_frames(self, frames: Iterable[float]) -> FrameNaming:
        """This naming for a new folder of `frames`: the sub-frame form, with enough decimals for
        each (at least SUBFRAME_DECIMALS), as soon as one frame is fractional; itself otherwise.
        Call it when a folder's job is created, never for a folder that holds frames: their
        names would change (a later run reuses the naming its job file records)."""
        if self.legacy:
            return self
        needed = max((len(_frame_digits(f)[2]) for f in frames), default=0)
        if needed == 0:
            return self
        return FrameNaming(self.pattern, max(self.decimals, SUBFRAME_DECIMALS, needed))

    def stem(self, frame: float) -> str:
        """The frame's file name without `.exr` (e.g. swing.0012, swing.0012.5000)."""
        if self.legacy:
            return frame_stem(frame)
        sign, whole, frac = _frame_digits(frame)
        run = _LAST_RUN.search(self.pattern)
        assert run is not None  # checked in __post_init__
        # The sign counts in the padding, as printf's %04d has it (module docstring).
        token = sign + whole.rjust(len(run[0]) - len(sign), "0")
        places = self.decimals or (SUBFRAME_DECIMALS if frac else 0)
        if places:  # longer than `places` where the frame needs it: names never collide
            token += "." + frac.ljust(places, "0")
        return self.pattern[:run.start()] + token + self.pattern[run.end():]

    def filename(self, frame: float) -> str:
        """The frame's EXR file name: stem + ".exr"."""
        return f"{self.stem(frame)}.exr"

    def holds(self, frame: float) -> bool:
        """Whether `frame`'s name belongs to this naming's sequence: a whole frame in an integer
        naming, a frame of at most `decimals` decimals in a sub-frame one (any in the legacy one)."""
        if self.legacy:
            return True
        return len(_frame_digits(frame)[2]) <= self.decimals

    def describe(self) -> str:
        """The naming for messages: `swing.####.exr (whole frames)`, `... with 4 decimals`."""
        if self.legacy:
            return "frame_+000012.500000.exr (the names of folders made before job files)"
        return f"{self.pattern}.exr " + (f"with {self.decimals} decimals" if self.subframes else "(whole frames)")

    def printf_pattern(self) -> str:
        """The file names as a printf pattern (ffmpeg's image2 `-i`, oiiotool): `swing.%04d.exr`,
        with a literal `%` doubled. Integer namings only: RenderError otherwise."""
        if self.legacy or self.subframes:
            raise RenderError(f"frame naming {self.to_json()!r} has no printf pattern (integer frames only)")
        run = _LAST_RUN.search(self.pattern)
        assert run is not None
        before, after = (part.replace("%", "%%") for part in (self.pattern[:run.start()], self.pattern[run.end():]))
        return f"{before}%0{len(run[0])}d{after}.exr"

    def to_json(self) -> str | dict[str, Any]:
        """The JSON value a job file records: "legacy", the pattern (integer frames), or
        {"pattern": ..., "decimals": n} for sub-frame names."""
        if not self.subframes:
            return self.pattern
        return {"pattern": self.pattern, "decimals": self.decimals}

    @classmethod
    def from_json(cls, value: Any) -> FrameNaming:
        """The naming a job file recorded (to_json's value); RenderError if it is not one."""
        if isinstance(value, str):
            return LEGACY_NAMING if value == LEGACY else cls(value)
        if isinstance(value, dict) and set(value) == {"pattern", "decimals"} and isinstance(value["pattern"], str):
            return cls(value["pattern"], value["decimals"])
        raise RenderError(f"not a frame naming: {value!r} (expected a pattern such as \"swing.####\", "
                          "\"legacy\" or {\"pattern\": ..., \"decimals\": n})")


LEGACY_NAMING = FrameNaming(LEGACY)


def default_naming(scene_stem: str) -> FrameNaming:
    """The naming of a new folder without `--name`: `<scene stem>.####` (swing.0012.exr); call
    for_frames on it for a job with fractional frames. Characters a pattern may not hold (a
    leading '.', control characters, the '#' and '%' that mean frame numbers) are left out or
    replaced, so that any scene gets one."""
    stem = _CONTROL.sub("_", scene_stem.replace("/", "_").replace("#", "_").replace("%", "_")).lstrip(".")
    stem = stem.encode("utf-8", "surrogateescape")[:MAX_PATTERN_BYTES - 5].decode("utf-8", "ignore")
    stem = stem or "frame"
    return FrameNaming.parse(f"{stem}.####")  # the rules --name has: what a job file is checked against
