"""EXR frames to a movie file: tone-map, stream raw RGB to imageio-ffmpeg's bundled ffmpeg.

Frames are shown through one view (renderfarm.io.tonemap: "srgb" or the original's "booga"), the
one their EXR headers record unless MovieSettings.view says otherwise.

Two formats: "mp4" (H.264, libx264 crf 18, yuv420p, +faststart), the good default, and "mpg"
(MPEG-1, mpeg1video -q:v 2), which every player since the 1990s opens. Frames are read and
tone-mapped one at a time and written straight into ffmpeg's stdin, so memory use does not grow
with the length of the animation. The movie is encoded into a hidden temporary file beside the
target and moved into place only when ffmpeg has succeeded: a movie on disk is always complete.
"""

from __future__ import annotations

import math
import os
import re
import secrets
import subprocess
import tempfile
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import IO

import numpy as np

from renderfarm.errors import RenderError

from .exr import read_exr, read_exr_header
from .tonemap import to_display8
from .views import DEFAULT_VIEW, check_view, header_view

FORMATS = ("mp4", "mpg")
# The highest frame rate a movie may ask for (MovieSettings; the job file and the options check it too).
MAX_FPS = 1000.0

# The only frame rates MPEG-1 video allows (ffmpeg: "MPEG-1/2 does not support 12/1 fps").
MPEG1_RATES: tuple[Fraction, ...] = (
    Fraction(24000, 1001), Fraction(24), Fraction(25), Fraction(30000, 1001),
    Fraction(30), Fraction(50), Fraction(60000, 1001), Fraction(60),
)

# Relative tolerance when matching a requested rate to a standard one: 23.976 means 24000/1001.
_RATE_TOL = 1e-4
# How many missing / odd frame values an error or note spells out before summarising.
_LIST_MAX = 10
# How many of ffmpeg's last stderr lines an error quotes.
_STDERR_LINES = 12


class MovieError(RenderError):
    """The movie could not be made: bad frames (gaps, sizes, unreadable EXRs), no ffmpeg, or
    ffmpeg failed. No movie file was written or replaced. `unreadable`: the frame whose EXR could
    not be read, if that was why."""

    def __init__(self, message: str, unreadable: float | None = None) -> None:
        super().__init__(message)
        self.unreadable = unreadable


@dataclass(frozen=True)
class MovieSettings:
    """How to encode: frames per second, "mp4" or "mpg", exposure in stops, whether missing
    frames in the sequence are tolerated (noted) instead of an error, and the view (tonemap.VIEWS;
    None: the one the frames' EXR headers record)."""

    fps: float = 24.0
    format: str = "mp4"
    exposure: float = 0.0
    allow_gaps: bool = False
    view: str | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and self.fps > 0):
            raise MovieError(f"movie fps must be a positive number, got {self.fps!r}")
        # Above this no display or player shows the frames, and the encoders cannot keep the rate
        # (1e9 fps came out as a 1001k fps file: the mp4 time base rounds it): a typo, refused.
        if self.fps > MAX_FPS:
            raise MovieError(f"movie fps must be at most {MAX_FPS:g}, got {self.fps:g}")
        if self.format not in FORMATS:
            raise MovieError(f"movie format must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if not math.isfinite(self.exposure):
            raise MovieError(f"movie exposure must be a finite number of stops, got {self.exposure!r}")
        if self.view is not None:
            try:
                check_view(self.view)
            except RenderError as err:
                raise MovieError(f"movie {err}") from None


@dataclass
class MovieReport:
    """What was written. `frame_count` counts the frames in the file, `source_frames` the EXRs
    used; they differ by `duplicated` when MPEG-1 needed a standard rate (12 fps -> 24, x2).
    `fps` is the file's frame rate, `view` the view its frames were shown through."""

    path: Path
    frame_count: int
    source_frames: int
    fps: float
    duplicated: int = 1
    view: str = DEFAULT_VIEW
    notes: list[str] = field(default_factory=list)
    still: bool = False  # a one-frame job's PNG still instead of a movie


def ffmpeg_exe() -> str:
    """The ffmpeg binary: imageio-ffmpeg's bundled one, or IMAGEIO_FFMPEG_EXE when set."""
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise MovieError(f"cannot make a movie: imageio-ffmpeg is not installed ({exc}); "
                         "fix: pip install imageio-ffmpeg") from None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # it raises RuntimeError, but a broken install may raise anything
        raise MovieError(f"cannot make a movie: no ffmpeg binary found ({exc}); fix: reinstall "
                         "imageio-ffmpeg (pip install --force-reinstall imageio-ffmpeg) or set "
                         "IMAGEIO_FFMPEG_EXE to an ffmpeg executable") from None


def _fmt(value: float) -> str:
    """A frame value for messages: 3, 2.5, -0.25 (never 0.30000000000000004)."""
    text = f"{round(value, 6):.6f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def _fmt_list(values: Sequence[float], total: int) -> str:
    text = ", ".join(_fmt(v) for v in values[:_LIST_MAX])
    return text + (f", ... ({total} in all)" if total > len(values[:_LIST_MAX]) else "")


def _rate_arg(rate: Fraction) -> str:
    """ffmpeg's -r takes a rational; passing 24000/1001 exactly keeps NTSC timing exact."""
    return str(rate.numerator) if rate.denominator == 1 else f"{rate.numerator}/{rate.denominator}"


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _RATE_TOL * max(abs(a), abs(b))


def _as_rate(fps: float) -> Fraction:
    """fps as a rational, snapping to a standard rate (23.976 -> 24000/1001) when it is one."""
    for rate in MPEG1_RATES:
        if _close(fps, float(rate)):
            return rate
    return Fraction(fps).limit_denominator(1_000_000)


def mpeg1_rate(fps: float) -> tuple[Fraction, int, bool]:
    """(output rate, duplication factor, exact) for MPEG-1, which allows only MPEG1_RATES.

    A standard rate is used as is. Otherwise the smallest standard rate that is a whole multiple
    k >= 2 of fps, each frame shown k times (12 -> 24 x2, 10 -> 30 x3, 5 -> 25 x5): timing exact.
    Otherwise the smallest standard rate >= fps (60 above 60 fps) and ffmpeg repeats (or drops)
    frames unevenly: the duration is kept but motion is not evenly timed (exact=False)."""
    if (rate := _as_rate(fps)) in MPEG1_RATES:
        return rate, 1, True
    for rate in MPEG1_RATES:
        k = round(float(rate) / fps)
        if k >= 2 and _close(float(rate), k * fps):
            return rate, k, True
    above = [rate for rate in MPEG1_RATES if float(rate) >= fps]
    return (above[0] if above else MPEG1_RATES[-1]), 1, False


def infer_step(values: Sequence[float]) -> float | None:
    """The step of a sorted frame sequence: the most common difference between neighbours (the
    smallest of equally common ones, so that an ambiguous sequence reports gaps rather than
    hiding them). None for fewer than two frames."""
    diffs = Counter(round(b - a, 6) for a, b in zip(values, values[1:]) if b > a)
    if not diffs:
        return None
    best = max(diffs.values())
    return min(d for d, n in diffs.items() if n == best)


def find_gaps(values: Sequence[float], step: float) -> tuple[list[float], int, list[float]]:
    """(first missing values, number missing, values off the grid) of sorted frame values on
    the grid first + k*step up to the last one. Works from the present frames, so a tiny step
    over a long range costs nothing."""
    first = values[0]
    tol = max(1e-6, abs(step) * 1e-4)  # frame names keep 6 decimals; steps add rounding error
    indices: list[int] = []
    off_grid: list[float] = []
    for v in values:
        k = round((v - first) / step)
        if abs(first + k * step - v) <= tol:
            indices.append(k)
        else:
            off_grid.append(v)
    missing: list[float] = []
    count = 0
    for a, b in zip(indices, indices[1:]):
        if b - a > 1:
            count += b - a - 1
            missing.extend(first + k * step for k in range(a + 1, min(b, a + 1 + _LIST_MAX - len(missing))))
    return missing, count, off_grid


def choose_view(recorded: Sequence[str], asked: str | None, notes: list[str]) -> str:
    """The one view a movie shows all its frames through: `asked` if given, else the one the
    frames record; when they disagree (frames rendered for another view stay current, since a
    view changes no pixel), the most common one (the first frame's on a tie), with a note: a
    movie must not change its look from one frame to the next."""
    if asked is not None:
        return asked
    counts = Counter(recorded)
    best = max(counts.values(), default=0)
    view = next((v for v in recorded if counts[v] == best), DEFAULT_VIEW)
    if len(counts) > 1:
        spelled = ", ".join(f"{n} {v}" for v, n in counts.most_common())
        notes.append(f"the frames record different views ({spelled}); the movie shows them all "
                     f"as {view} (choose with --view)")
    return view


def _stderr_tail(fh: IO[bytes]) -> str:
    fh.seek(0)
    text = fh.read().decode("utf-8", "replace")
    # ffmpeg separates its progress updates with \r; treat them as lines too.
    lines = [ln.strip() for ln in re.split(r"[\r\n]+", text) if ln.strip()]
    return "\n".join(lines[-_STDERR_LINES:])


def _frames_written(fh: IO[bytes]) -> int | None:
    """The frame count from ffmpeg's final report ("frame=   16 ... dup=8 drop=0")."""
    fh.seek(0)
    found = re.findall(rb"frame=\s*(\d+)", fh.read())
    return int(found[-1]) if found else None


def _check_frames(frames: list[tuple[float, Path]], settings: MovieSettings,
                  expected_step: float | None, notes: list[str], *, infer: bool = True) -> list[tuple[float, Path]]:
    """Sort by frame value; reject duplicates, and gaps unless allowed (then note them)."""
    if not frames:
        raise MovieError("no frames to make a movie from")
    ordered = sorted(((float(v), Path(p)) for v, p in frames), key=lambda fp: fp[0])
    values = [v for v, _ in ordered]
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise MovieError(f"frame values must be finite numbers, got {bad[:_LIST_MAX]}")
    dupes = sorted({a for a, b in zip(values, values[1:]) if abs(b - a) <= 1e-9})
    if dupes:
        raise MovieError(f"frame value(s) {_fmt_list(dupes, len(dupes))} given more than once")
    if expected_step is not None:
        if not (math.isfinite(expected_step) and expected_step > 0):
            raise MovieError(f"expected_step must be a positive number, got {expected_step!r}")
        step: float | None = float(expected_step)
        how = "step"
    elif infer:
        step = infer_step(values)
        how = "inferred step"
    else:
        return ordered
    if step is None:
        return ordered
    missing, count, off_grid = find_gaps(values, step)
    if count:
        text = (f"{count} frame(s) missing between {_fmt(values[0])} and {_fmt(values[-1])} "
                f"({how} {_fmt(step)}): {_fmt_list(missing, count)}")
        if not settings.allow_gaps:
            raise MovieError(text + "; render them, or allow gaps to make the movie anyway")
        notes.append(text + "; the movie goes straight from each frame to the next one present")
    if off_grid:
        notes.append(f"{len(off_grid)} frame(s) off the {how} {_fmt(step)} from {_fmt(values[0])}: "
                     f"{_fmt_list(off_grid, len(off_grid))}; they are included in order")
    return ordered


def assemble(frames: list[tuple[float, Path]], out_path: Path, settings: MovieSettings,
             expected_step: float | None = None, *, plan_checked: bool = False) -> MovieReport:
    """Encode (frame value, EXR path) pairs, in any order, into `out_path` as settings say.

    Frames are sorted by value. With `expected_step` (the step of the rendered sequence) every
    value first + k*step up to the last frame must be present; without it the step is inferred
    as the most common difference. A gap raises MovieError naming the missing frames unless
    settings.allow_gaps (then it is noted). All frames must have the same size. The file is
    written to a temporary name in the same folder and renamed when complete, so an existing
    movie is replaced only by a finished new one; on failure MovieError quotes ffmpeg's stderr.
    `plan_checked`: the caller has checked the frames against its frame plan (gaps included), so
    no step is inferred from them."""
    out_path = Path(out_path)
    notes: list[str] = []
    ordered = _check_frames(frames, settings, expected_step, notes, infer=not plan_checked)
    if out_path.is_dir():
        raise MovieError(f"movie output {out_path} is a folder")
    if out_path.suffix.lower().lstrip(".") not in ({"mp4"} if settings.format == "mp4" else {"mpg", "mpeg"}):
        notes.append(f"file name {out_path.name} does not end in .{settings.format}; "
                     f"written as {settings.format} anyway")

    # Sizes from the headers first: a wrong-size frame near the end fails in milliseconds, not
    # after encoding everything before it.
    sizes: list[tuple[int, int]] = []
    views: list[str] = []
    for value, path in ordered:
        try:
            size, header = read_exr_header(path)
        except Exception as exc:
            raise MovieError(f"frame {_fmt(value)}: cannot read {path}: {exc}", unreadable=value) from None
        try:
            views.append(header_view(header, path))
        except RenderError as err:  # a view this version does not know: fatal unless one is given
            if settings.view is None:
                raise MovieError(f"frame {_fmt(value)}: {err}") from None
            views.append(settings.view)
        sizes.append(size)
    view = choose_view(views, settings.view, notes)
    width, height = sizes[0]
    for (value, path), size in zip(ordered, sizes):
        if size != (width, height):
            raise MovieError(f"frame {_fmt(value)} ({path}) is {size[0]}x{size[1]}, but frame "
                             f"{_fmt(ordered[0][0])} is {width}x{height}; all frames must be the same size")

    in_rate = _as_rate(settings.fps)
    out_rate = in_rate
    duplicated = 1
    if settings.format == "mp4":
        # libx264 with yuv420p refuses odd sizes ("width not divisible by 2"); pad by one pixel.
        codec = ["-c:v", "libx264", "-crf", "18", "-preset", "medium", "-pix_fmt", "yuv420p"]
        if width % 2 or height % 2:
            codec += ["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"]
            notes.append(f"{width}x{height} padded to {width + width % 2}x{height + height % 2} "
                         "(H.264 yuv420p needs even sizes)")
        muxer = ["-movflags", "+faststart", "-f", "mp4"]  # index first: playback starts at once
    else:
        out_rate, duplicated, exact = mpeg1_rate(settings.fps)
        if duplicated > 1:
            # Feed at exactly out_rate/k so ffmpeg repeats each frame exactly k times.
            in_rate = out_rate / duplicated
            notes.append(f"MPEG-1 does not allow {_fmt(settings.fps)} fps: written at "
                         f"{_fmt(float(out_rate))} fps with each frame shown {duplicated} times")
        elif not exact:
            notes.append(f"MPEG-1 does not allow {_fmt(settings.fps)} fps: written at "
                         f"{_fmt(float(out_rate))} fps with frames repeated or dropped unevenly; "
                         "timing is approximate (use mp4 for exact timing)")
        codec = ["-c:v", "mpeg1video", "-q:v", "2", "-pix_fmt", "yuv420p", "-r", _rate_arg(out_rate)]
        muxer = ["-f", "mpeg"]

    exe = ffmpeg_exe()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    # Hidden, unique (two runs must not share it), and with the format's extension for clarity;
    # the muxer is named with -f anyway, so the target's own extension does not matter.
    tmp = out_path.parent / f".{out_path.stem}.{os.getpid()}-{secrets.token_hex(4)}.tmp.{settings.format}"
    cmd = [exe, "-hide_banner", "-nostats", "-y",
           "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", _rate_arg(in_rate), "-i", "-",
           *codec, *muxer, str(tmp)]

    mislabelled: list[str] = []  # header "frame" differs: did the caller pair the paths wrongly?
    # stderr goes to a file, not a pipe: an undrained pipe would block ffmpeg (and then us,
    # writing its stdin) once it filled up.
    with tempfile.TemporaryFile() as err:
        proc: subprocess.Popen[bytes] | None = None
        try:
            try:
                proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
            except OSError as exc:
                raise MovieError(f"cannot run ffmpeg {exe!r}: {exc}; fix: reinstall imageio-ffmpeg or set "
                                 "IMAGEIO_FFMPEG_EXE to a working ffmpeg executable") from None
            assert proc.stdin is not None
            broken = False
            for value, path in ordered:
                try:
                    rgba, header = read_exr(path)
                except Exception as exc:
                    raise MovieError(f"frame {_fmt(value)}: cannot read {path}: {exc}", unreadable=value) from None
                if rgba.shape[:2] != (height, width):
                    raise MovieError(f"frame {_fmt(value)} ({path}) is {rgba.shape[1]}x{rgba.shape[0]}, "
                                     f"expected {width}x{height}; all frames must be the same size")
                stored = header.get("frame")
                if isinstance(stored, (int, float)) and abs(float(stored) - value) > 1e-6:
                    mislabelled.append(f"{path.name} says {_fmt(float(stored))}, given as {_fmt(value)}")
                # to_display8 shows NaN black and inf white (a stray firefly is no arbitrary byte).
                pixels = np.ascontiguousarray(to_display8(rgba[..., :3], view, settings.exposure))
                try:
                    proc.stdin.write(memoryview(pixels).cast("B"))
                except (BrokenPipeError, OSError):
                    broken = True  # ffmpeg quit early; its stderr says why
                    break
            try:
                proc.stdin.close()
            except (BrokenPipeError, OSError):
                broken = True
            rc = proc.wait()
            if rc != 0 or broken or not tmp.is_file():
                raise MovieError(f"ffmpeg failed (exit status {rc}) making {out_path}:\n{_stderr_tail(err)}")
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())  # the rename must not outrun the data after a crash
            os.replace(tmp, out_path)
        except BaseException:
            if proc is not None:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                try:
                    if proc.stdin is not None:
                        proc.stdin.close()
                except OSError:
                    pass  # flushing into a dead ffmpeg; nothing more to say
            try:
                tmp.unlink()
            except OSError:
                pass
            raise
        written = _frames_written(err)

    if mislabelled:
        notes.append(f"{len(mislabelled)} EXR header frame value(s) differ from the frame given: "
                     + "; ".join(mislabelled[:_LIST_MAX]) + ("; ..." if len(mislabelled) > _LIST_MAX else ""))

    expected = len(ordered) * duplicated
    if written is None:
        written = expected  # ffmpeg's report is missing only if its log format changed
    return MovieReport(path=out_path, frame_count=written, source_frames=len(ordered),
                       fps=float(out_rate), duplicated=duplicated, view=view, notes=notes)
