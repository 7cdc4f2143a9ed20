"""assemble: synthetic EXRs to mp4 / mpg with the bundled ffmpeg, checked by decoding the result
with the same ffmpeg (no ffprobe): frame counts, durations, sizes, colours, gaps, atomicity."""

from __future__ import annotations

import random
import re
import stat
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from renderfarm.errors import RenderError
from renderfarm.farm.frames import frame_filename
from renderfarm.io import movie
from renderfarm.io.exr import write_exr
from renderfarm.io.movie import MovieError, MovieReport, MovieSettings, assemble, find_gaps, infer_step, mpeg1_rate
from renderfarm.io.tonemap import to_srgb8

W, H = 32, 24


def _write_frames(folder: Path, values: list[float], size: tuple[int, int] = (W, H),
                  colour: tuple[float, float, float] | None = None) -> list[tuple[float, Path]]:
    """One flat-colour EXR per value (grey level rising with the value unless `colour`)."""
    width, height = size
    out = []
    for i, v in enumerate(values):
        rgb = colour if colour is not None else (0.02 + 0.1 * i,) * 3
        rgba = np.empty((height, width, 4), np.float32)
        rgba[..., :3] = rgb
        rgba[..., 3] = 1.0
        path = folder / frame_filename(v)
        write_exr(path, rgba, {"frame": v}, half=True)
        out.append((v, path))
    return out


def _probe(path: Path) -> tuple[int, int, float | None, str]:
    """(width, height, container duration or None, stderr) from `ffmpeg -i path`."""
    r = subprocess.run([movie.ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    m = re.search(r"Video: .*?, (\d+)x(\d+)", r.stderr)
    assert m, r.stderr
    d = re.search(r"Duration: (\d+):(\d+):([\d.]+)", r.stderr)
    duration = int(d[1]) * 3600 + int(d[2]) * 60 + float(d[3]) if d else None
    return int(m[1]), int(m[2]), duration, r.stderr


def _decode(path: Path) -> np.ndarray:
    """All frames of a movie as (N, H, W, 3) uint8, by decoding to raw rgb24."""
    width, height, _, _ = _probe(path)
    r = subprocess.run([movie.ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-i", str(path),
                        "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=True)
    frame = width * height * 3
    assert len(r.stdout) % frame == 0
    return np.frombuffer(r.stdout, np.uint8).reshape(-1, height, width, 3)


def _hidden_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# --- encoding -----------------------------------------------------------------------------------

@pytest.mark.integration
def test_mp4_8_frames_at_24_fps_is_a_third_of_a_second(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, list(range(8)))
    out = tmp_path / "out.mp4"
    report = assemble(frames, out, MovieSettings())
    assert isinstance(report, MovieReport)
    assert report.path == out and report.fps == 24.0 and report.duplicated == 1
    assert report.source_frames == 8 and report.frame_count == 8
    assert len(_decode(out)) == 8
    width, height, duration, info = _probe(out)
    assert (width, height) == (W, H)
    assert duration == pytest.approx(1 / 3, abs=0.011)
    assert "h264" in info and "yuv420p" in info
    assert _hidden_files(tmp_path) == []


@pytest.mark.integration
def test_mpg_at_12_fps_duplicates_each_frame_at_24(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, list(range(8)))
    out = tmp_path / "out.mpg"
    report = assemble(frames, out, MovieSettings(fps=12, format="mpg"))
    assert report.fps == 24.0 and report.duplicated == 2
    assert report.source_frames == 8 and report.frame_count == 16
    assert any("shown 2 times" in n for n in report.notes)
    decoded = _decode(out)
    assert len(decoded) == 16
    means = decoded.reshape(16, -1).mean(axis=1)
    assert np.all(np.abs(means[0::2] - means[1::2]) < 3)  # pairs: each source frame twice
    assert np.all(np.diff(means[0::2]) > 0)
    _, _, _, info = _probe(out)
    assert "mpeg1video" in info and "24 fps" in info


def test_mpg_at_a_standard_rate_is_not_duplicated(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, list(range(4)))
    report = assemble(frames, tmp_path / "out.mpg", MovieSettings(fps=25, format="mpg"))
    assert (report.fps, report.duplicated, report.frame_count, report.notes) == (25.0, 1, 4, [])


@pytest.mark.integration
def test_mpg_at_a_rate_with_no_multiple_is_approximate(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, list(range(7)))
    report = assemble(frames, tmp_path / "out.mpg", MovieSettings(fps=7, format="mpg"))
    assert report.duplicated == 1 and report.fps == pytest.approx(23.976, abs=1e-3)
    assert any("approximate" in n for n in report.notes)
    assert report.frame_count == len(_decode(tmp_path / "out.mpg"))


@pytest.mark.parametrize(("fps", "rate", "k", "exact"), [
    (12, Fraction(24), 2, True), (10, Fraction(30), 3, True), (15, Fraction(30), 2, True),
    (5, Fraction(25), 5, True), (20, Fraction(60), 3, True), (12.5, Fraction(25), 2, True),
    (24, Fraction(24), 1, True), (23.976, Fraction(24000, 1001), 1, True), (29.97, Fraction(30000, 1001), 1, True),
    (11.988, Fraction(24000, 1001), 2, True), (7, Fraction(24000, 1001), 1, False), (100, Fraction(60), 1, False),
])
def test_mpeg1_rate_choice(fps: float, rate: Fraction, k: int, exact: bool) -> None:
    assert mpeg1_rate(fps) == (rate, k, exact)


@pytest.mark.integration
def test_odd_size_mp4_is_padded_and_mpg_kept(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, list(range(3)), size=(33, 25))
    mp4 = assemble(frames, tmp_path / "odd.mp4", MovieSettings())
    assert _probe(tmp_path / "odd.mp4")[:2] == (34, 26)
    assert mp4.frame_count == 3 and any("padded to 34x26" in n for n in mp4.notes)
    mpg = assemble(frames, tmp_path / "odd.mpg", MovieSettings(format="mpg"))
    assert _probe(tmp_path / "odd.mpg")[:2] == (33, 25)
    assert mpg.frame_count == 3 and mpg.notes == []


@pytest.mark.integration
@pytest.mark.parametrize("fmt", ["mp4", "mpg"])
def test_first_frame_colour_matches_tone_mapped_exr(tmp_path: Path, fmt: str) -> None:
    colour = (0.1, 0.25, 0.4)
    frames = _write_frames(tmp_path, [0, 1], colour=colour)
    out = tmp_path / f"c.{fmt}"
    assemble(frames, out, MovieSettings(format=fmt, exposure=1.0))
    expected = to_srgb8(np.array([[colour]], np.float32), 1.0)[0, 0].astype(int)
    assert tuple(expected) != tuple(to_srgb8(np.array([[colour]]))[0, 0])  # exposure matters here
    got = _decode(out)[0][4:-4, 4:-4].reshape(-1, 3).mean(axis=0)
    assert np.all(np.abs(got - expected) <= 12), (got, expected)


@pytest.mark.integration
def test_fractional_frames_sort_by_value(tmp_path: Path) -> None:
    values = [k / 2 for k in range(8)]  # 0, 0.5, ..., 3.5; grey rises with the value
    frames = _write_frames(tmp_path, values)
    shuffled = frames[:]
    random.Random(3).shuffle(shuffled)
    out = tmp_path / "half.mp4"
    report = assemble(shuffled, out, MovieSettings())
    assert report.frame_count == 8 and report.notes == []
    means = _decode(out).reshape(8, -1).mean(axis=1)
    assert np.all(np.diff(means) > 0), means


def test_header_frame_mismatch_is_noted(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1, 2])
    swapped = [(0.0, frames[1][1]), (1.0, frames[0][1]), (2.0, frames[2][1])]
    report = assemble(swapped, tmp_path / "m.mp4", MovieSettings())
    assert any("2 EXR header frame value(s) differ" in n for n in report.notes)


# --- gaps, sizes, bad input ---------------------------------------------------------------------

def test_gap_with_expected_step_names_missing_frames(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1, 2, 4, 6, 7])
    with pytest.raises(MovieError, match=r"2 frame\(s\) missing .*: 3, 5") as info:
        assemble(frames, tmp_path / "g.mp4", MovieSettings(), expected_step=1)
    assert isinstance(info.value, RenderError)
    assert not (tmp_path / "g.mp4").exists() and _hidden_files(tmp_path) == []


def test_gap_with_inferred_step(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 0.5, 1.0, 2.0, 2.5])
    with pytest.raises(MovieError, match=r"inferred step 0.5\): 1.5"):
        assemble(frames, tmp_path / "g.mp4", MovieSettings())


def test_expected_step_catches_what_inference_cannot(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 2, 4, 6])  # every other frame of a step-1 render
    assert assemble(frames, tmp_path / "a.mp4", MovieSettings()).notes == []
    with pytest.raises(MovieError, match=r"missing .*: 1, 3, 5"):
        assemble(frames, tmp_path / "b.mp4", MovieSettings(), expected_step=1)


@pytest.mark.integration
def test_allow_gaps_makes_the_movie_with_a_note(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1, 2, 4, 6, 7])
    out = tmp_path / "g.mp4"
    report = assemble(frames, out, MovieSettings(allow_gaps=True), expected_step=1)
    assert report.frame_count == 6 == report.source_frames
    assert any("missing" in n and "3, 5" in n for n in report.notes)
    assert len(_decode(out)) == 6


def test_find_gaps_and_infer_step_units() -> None:
    assert infer_step([0.0]) is None
    assert infer_step([0, 1, 2, 4, 5]) == 1
    assert infer_step([0, 1, 3]) == 1  # a tie goes to the smaller step, so the gap shows
    assert infer_step([0.0, 0.1, 0.2, 0.30000000000000004]) == pytest.approx(0.1)
    assert find_gaps([0, 0.1, 0.2, 0.30000000000000004, 0.5], 0.1) == ([pytest.approx(0.4)], 1, [])
    missing, count, off = find_gaps([0, 1, 1.5, 10_000], 1)
    assert count == 9_998 and len(missing) == 10 and missing[0] == 2 and off == [1.5]


def test_duplicate_frame_values_raise(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1])
    with pytest.raises(MovieError, match="more than once"):
        assemble([*frames, (1.0, frames[0][1])], tmp_path / "d.mp4", MovieSettings())


def test_different_sizes_raise_naming_the_frame(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1, 3])
    (tmp_path / "big").mkdir()
    frames += _write_frames(tmp_path / "big", [2], size=(40, 24))
    with pytest.raises(MovieError, match=r"frame 2 .* is 40x24, but frame 0 is 32x24"):
        assemble(frames, tmp_path / "s.mp4", MovieSettings())
    assert not (tmp_path / "s.mp4").exists() and _hidden_files(tmp_path) == []


def test_unreadable_exr_names_the_frame(tmp_path: Path) -> None:
    frames = _write_frames(tmp_path, [0, 1])
    frames[1][1].write_bytes(b"not an exr")
    with pytest.raises(MovieError, match="frame 1: cannot read"):
        assemble(frames, tmp_path / "u.mp4", MovieSettings())


@pytest.mark.parametrize("kwargs", [{"fps": 0}, {"fps": float("nan")}, {"format": "avi"}, {"exposure": float("inf")}])
def test_bad_settings_raise(kwargs: dict[str, object]) -> None:
    with pytest.raises(MovieError):
        MovieSettings(**kwargs)  # type: ignore[arg-type]


def test_empty_frames_and_bad_step_raise(tmp_path: Path) -> None:
    with pytest.raises(MovieError, match="no frames"):
        assemble([], tmp_path / "e.mp4", MovieSettings())
    frames = _write_frames(tmp_path, [0, 1])
    with pytest.raises(MovieError, match="expected_step"):
        assemble(frames, tmp_path / "e.mp4", MovieSettings(), expected_step=0)


# --- atomicity and missing ffmpeg ---------------------------------------------------------------

def _failing_ffmpeg(folder: Path) -> Path:
    """A fake ffmpeg that starts writing its output file (the last argument), then fails."""
    script = folder / "fake-ffmpeg"
    script.write_text('#!/bin/sh\nfor last; do :; done\necho half-written > "$last"\n'
                      'echo "Conversion failed: simulated encoder crash" >&2\nexit 1\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def test_failed_encode_leaves_no_temp_and_keeps_existing_movie(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    frames_dir = tmp_path / "frames"
    frames_dir.mkdir()
    frames = _write_frames(frames_dir, list(range(8)))
    out_dir = tmp_path / "movies"
    out = out_dir / "anim.mp4"
    assemble(frames, out, MovieSettings())
    before = out.read_bytes()
    fake = _failing_ffmpeg(tmp_path)
    monkeypatch.setattr(movie, "ffmpeg_exe", lambda: str(fake))
    with pytest.raises(MovieError, match=r"(?s)ffmpeg failed \(exit status 1\).*simulated encoder crash"):
        assemble(frames, out, MovieSettings())
    assert out.read_bytes() == before
    assert sorted(p.name for p in out_dir.iterdir()) == ["anim.mp4"]


@pytest.mark.integration
def test_real_ffmpeg_error_is_quoted_and_cleaned_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    frames = _write_frames(tmp_path, list(range(2)), size=(33, 25))
    # Drop the pad filter: libx264 then refuses the odd size, as the notes measured.
    real_popen = subprocess.Popen

    def popen(cmd: list[str], **kw: object) -> subprocess.Popen[bytes]:
        i = cmd.index("-vf")
        return real_popen(cmd[:i] + cmd[i + 2:], **kw)  # type: ignore[call-overload]

    monkeypatch.setattr(movie.subprocess, "Popen", popen)
    with pytest.raises(MovieError, match="divisible by 2"):
        assemble(frames, tmp_path / "odd.mp4", MovieSettings())
    assert not (tmp_path / "odd.mp4").exists() and _hidden_files(tmp_path) == []


def test_missing_ffmpeg_says_how_to_fix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import imageio_ffmpeg

    frames = _write_frames(tmp_path, [0, 1])

    def no_exe() -> str:
        raise RuntimeError("No ffmpeg exe could be found.")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", no_exe)
    with pytest.raises(MovieError, match="IMAGEIO_FFMPEG_EXE"):
        assemble(frames, tmp_path / "x.mp4", MovieSettings())
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(tmp_path / "no-such-ffmpeg"))
    with pytest.raises(MovieError, match="cannot run ffmpeg"):
        assemble(frames, tmp_path / "x.mp4", MovieSettings())
    assert not (tmp_path / "x.mp4").exists() and _hidden_files(tmp_path) == []


@pytest.mark.parametrize("fps", [1e9, movie.MAX_FPS * 1.001, 1e6])
def test_a_frame_rate_above_the_bound_is_refused(fps: float) -> None:
    """1e9 fps was accepted and written as a 1001k fps file: no player shows that, it is a typo."""
    with pytest.raises(MovieError, match=re.escape(f"movie fps must be at most {movie.MAX_FPS:g}, got {fps:g}")):
        MovieSettings(fps=fps)


@pytest.mark.integration
def test_the_highest_frame_rate_is_written_as_asked(tmp_path: Path) -> None:
    """MAX_FPS itself is allowed and the file has that rate (ffmpeg says 1k fps), every frame in it."""
    frames = _write_frames(tmp_path, [0, 1, 2])
    out = tmp_path / "fast.mp4"
    report = assemble(frames, out, MovieSettings(fps=movie.MAX_FPS))
    assert report.fps == movie.MAX_FPS and report.frame_count == 3 and len(_decode(out)) == 3
    assert f"{movie.MAX_FPS / 1000:g}k fps" in _probe(out)[3]
