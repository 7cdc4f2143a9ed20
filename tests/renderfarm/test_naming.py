"""Frame file names (farm.naming): the names, the patterns, their JSON form, and real sequence
tools (fileseq, ffmpeg's image2 demuxer, OpenImageIO's oiiotool) reading folders of real EXRs
named so as one sequence."""

from __future__ import annotations

import re
import shutil
import subprocess
from concurrent.futures import Future
from decimal import Decimal
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from renderfarm.errors import RenderError
from renderfarm.farm.frames import MAX_DECIMALS, frame_filename, frame_stem, parse_frames
from renderfarm.farm.manifest import EXR_MAGIC, Manifest
from renderfarm.farm.messages import FrameTask
from renderfarm.farm.naming import LEGACY_NAMING, SUBFRAME_DECIMALS, FrameNaming, default_naming
from renderfarm.farm.runner import cleanup_partial_files, run
from renderfarm.io.exr import write_exr

SWING = default_naming("swing")
SWING_SUB = SWING.for_frames(parse_frames("0:48:0.5"))


# --- names --------------------------------------------------------------------------------------

def test_default_names_are_zero_padded_frame_numbers() -> None:
    assert SWING.pattern == "swing.####" and not SWING.subframes
    assert SWING.filename(12.0) == "swing.0012.exr"
    assert SWING.filename(0.0) == SWING.filename(-0.0) == "swing.0000.exr"
    assert SWING.stem(1.0) == "swing.0001"
    assert SWING.filename(9999.0) == "swing.9999.exr"


def test_huge_frames_keep_every_digit() -> None:
    assert SWING.filename(12345.0) == "swing.12345.exr"
    assert SWING.filename(1e22) == "swing.10000000000000000000000.exr"
    assert SWING_SUB.filename(123456.5) == "swing.123456.5000.exr"
    assert FrameNaming.parse("s_#").filename(1234.0) == "s_1234.exr"


def test_negative_frames_count_the_sign_in_the_padding() -> None:
    """As printf's %04d: fileseq and oiiotool read these as one sequence with 0000.. (below)."""
    assert SWING.filename(-12.0) == "swing.-012.exr"
    assert SWING.filename(-1.0) == "swing.-001.exr"
    assert SWING.filename(-12345.0) == "swing.-12345.exr"
    assert FrameNaming.parse("s_#").filename(-5.0) == "s_-5.exr"
    assert SWING_SUB.filename(-0.5) == "swing.-000.5000.exr"
    assert SWING_SUB.filename(-12.25) == "swing.-012.2500.exr"
    assert [SWING.filename(float(f)) for f in range(-3, 1)] == [f"swing.{f:04d}.exr" for f in range(-3, 1)]


def test_a_job_with_a_fractional_frame_names_every_frame_as_a_sub_frame() -> None:
    assert SWING_SUB.subframes and SWING_SUB.decimals == SUBFRAME_DECIMALS == 4
    assert SWING_SUB.filename(12.5) == "swing.0012.5000.exr"
    assert SWING_SUB.filename(12.0) == "swing.0012.0000.exr"  # integers too: one sequence
    assert SWING.for_frames([0.0, 1.0, 2.0]) is SWING  # all integers: unchanged
    assert SWING.for_frames([]) is SWING
    assert LEGACY_NAMING.for_frames([0.5]) is LEGACY_NAMING
    # as many decimals as the job's frames need, the same for all of them
    fine = SWING.for_frames([0.0, 0.123456])
    assert fine.decimals == 6 and fine.filename(1.0) == "swing.0001.000000.exr"
    assert fine.filename(0.123456) == "swing.0000.123456.exr"
    assert SWING.for_frames([0.0, 1.5]).for_frames([2.25]).decimals == 4  # never fewer decimals


def test_names_stay_unique_past_the_namings_decimals() -> None:
    """A frame added later with more decimals than the folder's naming gets a longer fraction:
    unique, if outside the sub-frame sequence; a fractional frame in an integer folder likewise."""
    assert SWING_SUB.filename(0.3000001) == "swing.0000.3000001.exr" != SWING_SUB.filename(0.3)
    assert SWING.filename(12.5) == "swing.0012.5000.exr" != SWING.filename(12.0)
    assert SWING.filename(1e-9) == "swing.0000.000000001.exr"


def test_legacy_naming_is_frame_stem() -> None:
    for f in (0.0, 12.5, -1.5, 0.3000001, 123456.0):
        assert LEGACY_NAMING.stem(f) == frame_stem(f)
        assert LEGACY_NAMING.filename(f) == frame_filename(f)
    assert LEGACY_NAMING.legacy and not SWING.legacy


def test_non_finite_frames_are_refused() -> None:
    for naming in (SWING, SWING_SUB):
        with pytest.raises(RenderError, match="not a finite number"):
            naming.stem(float("nan"))


_FRAMES = st.decimals(min_value=-10**7, max_value=10**7, places=MAX_DECIMALS, allow_nan=False,
                      allow_infinity=False).map(float)


@settings(max_examples=300, deadline=None)
@given(st.lists(_FRAMES, min_size=2, max_size=40, unique=True),
       st.sampled_from(["swing.####", "s_#", "a#b.###", "shot_##_v.x"]))
def test_names_never_collide(frames: list[float], pattern: str) -> None:
    frames = list({0.0 if f == 0 else f for f in frames})  # -0.0 is frame 0
    for naming in (FrameNaming(pattern), FrameNaming(pattern).for_frames(frames), FrameNaming(pattern, 4)):
        names = [naming.filename(f) for f in frames]
        assert len(set(names)) == len(names), naming


# --- patterns -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "pattern", "frame", "name"), [
    ("shot_###", "shot_###", 12.0, "shot_012.exr"),  # Blender's # run
    ("swing", "swing.####", 12.0, "swing.0012.exr"),  # no #: .#### appended
    ("shot_###.exr", "shot_###", 12.0, "shot_012.exr"),  # the extension is ours to add
    ("  beauty.#####  ", "beauty.#####", 3.0, "beauty.00003.exr"),
    ("shot.####.beauty", "shot.####.beauty", 7.0, "shot.0007.beauty.exr"),
    ("my shot v2_#", "my shot v2_#", 7.0, "my shot v2_7.exr"),
    ("100%_###", "100%_###", 1.0, "100%_001.exr"),
])
def test_patterns(text: str, pattern: str, frame: float, name: str) -> None:
    naming = FrameNaming.parse(text)
    assert naming.pattern == pattern and naming.filename(frame) == name


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty"),
    ("   ", "empty"),
    (".exr", "empty"),
    ("shots/swing_###", "contains '/'"),
    ("swing\x00###", "control character"),
    ("swing\n###", "control character"),
    (".swing.####", "hidden"),
    ("x" * 300, "longer than"),
    ("shot1###", "separator"),  # read as frames 1000..
    ("shot-###", "separator"),  # read as negative frames
    ("shot_###2", "separator"),
])
def test_bad_patterns_are_render_errors(text: str, message: str) -> None:
    with pytest.raises(RenderError, match=message):
        FrameNaming.parse(text)


def test_bad_fields_are_render_errors() -> None:
    with pytest.raises(RenderError, match="no '#'"):
        FrameNaming("swing")
    with pytest.raises(RenderError, match="decimals"):
        FrameNaming("swing.####", MAX_DECIMALS + 1)
    with pytest.raises(RenderError, match="decimals"):
        FrameNaming("legacy", 4)


def test_default_naming_takes_any_scene_stem() -> None:
    assert default_naming("swing").filename(3.0) == "swing.0003.exr"
    assert default_naming("my.scene v2").filename(3.0) == "my.scene v2.0003.exr"
    assert default_naming("take#2").filename(3.0) == "take_2.0003.exr"  # a '#' would be a frame number
    assert default_naming("shot-").filename(3.0) == "shot-.0003.exr"
    assert default_naming(".hidden").filename(3.0) == "hidden.0003.exr"
    assert default_naming("").filename(3.0) == "frame.0003.exr"
    assert default_naming("a\nb").filename(3.0) == "a_b.0003.exr"
    assert len(default_naming("x" * 400).pattern.encode()) <= 200


def test_printf_pattern() -> None:
    assert SWING.printf_pattern() == "swing.%04d.exr"
    assert FrameNaming.parse("100%_###").printf_pattern() == "100%%_%03d.exr"
    for naming in (SWING_SUB, LEGACY_NAMING):
        with pytest.raises(RenderError, match="integer frames only"):
            naming.printf_pattern()


def test_json_round_trip() -> None:
    assert LEGACY_NAMING.to_json() == "legacy"
    assert SWING.to_json() == "swing.####"
    assert SWING_SUB.to_json() == {"pattern": "swing.####", "decimals": 4}
    for naming in (LEGACY_NAMING, SWING, SWING_SUB, FrameNaming.parse("legacy")):
        assert FrameNaming.from_json(naming.to_json()) == naming
    assert FrameNaming.parse("legacy").filename(1.0) == "legacy.0001.exr"  # a user's pattern, not the legacy naming
    for bad in (None, 3, ["swing.####"], {"pattern": "swing.####"}, "swing/####", {"pattern": 1, "decimals": 4}):
        with pytest.raises(RenderError):
            FrameNaming.from_json(bad)


# --- the farm names files by the naming -----------------------------------------------------------

class _Recording:
    """An executor that keeps the tasks and writes each file into `folder` as a worker would."""

    def __init__(self, folder: Path) -> None:
        self.folder, self.tasks = folder, []

    def submit(self, task: FrameTask) -> Future:
        self.tasks.append(task)
        name = getattr(task, "filename", "") or frame_filename(task.frame)
        (self.folder / name).write_bytes(EXR_MAGIC + b"a stand-in frame")
        fut: Future = Future()
        fut.set_result({"file": name, "seed": 1, "seconds": 0.0})
        return fut

    def in_progress(self) -> list[float]:
        return []


def _task(f: float, filename: str = "") -> FrameTask:
    return FrameTask(f, "/out", None, 1, 0.5, 0, filename)


def test_run_names_the_tasks_and_the_manifest_by_the_naming(tmp_path: Path) -> None:
    frames = [0.0, 0.5, 1.0]
    executor = _Recording(tmp_path)
    report = run(frames, dict.fromkeys(frames, "fp"), Manifest(tmp_path), executor, _task, naming=SWING_SUB)
    assert sorted(report.rendered) == frames
    assert [t.filename for t in executor.tasks] == ["swing.0000.0000.exr", "swing.0000.5000.exr", "swing.0001.0000.exr"]
    assert sorted(Manifest(tmp_path).frames) == sorted(t.filename for t in executor.tasks)
    again = run(frames, dict.fromkeys(frames, "fp"), Manifest(tmp_path), _Recording(tmp_path), _task, naming=SWING_SUB)
    assert sorted(again.skipped) == frames  # current by the naming's names
    legacy = run(frames, dict.fromkeys(frames, "fp"), Manifest(tmp_path), executor, _task)
    assert legacy.rendered and executor.tasks[-1].filename == frame_filename(1.0)  # the default: as before


def test_run_refuses_a_task_named_against_the_naming(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="the naming"):
        run([1.0], {1.0: "fp"}, Manifest(tmp_path), _Recording(tmp_path), lambda f: _task(f, "other.exr"), naming=SWING)
    ok = run([1.0], {1.0: "fp"}, Manifest(tmp_path), _Recording(tmp_path), lambda f: _task(f, SWING.filename(f)), naming=SWING)
    assert ok.rendered == [1.0]


def test_stand_in_tasks_pass_through(tmp_path: Path) -> None:
    executor = _Recording(tmp_path)
    run([2.0], {2.0: "fp"}, Manifest(tmp_path), executor, lambda f: SimpleNamespace(frame=f, filename=""), naming=SWING)
    assert executor.tasks[0].filename == ""


def test_partial_files_of_any_naming_are_cleaned_up(tmp_path: Path) -> None:
    (tmp_path / ".swing.0012.ab12cd34.exr.tmp").write_bytes(b"half")
    (tmp_path / ".frame_+000000.000000.x.exr.tmp").write_bytes(b"half")
    (tmp_path / "swing.0012.exr").write_bytes(b"done")
    assert cleanup_partial_files(tmp_path) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["swing.0012.exr"]


# --- real sequence tools on real EXR files ----------------------------------------------------------

W, H = 8, 6


def _write(folder: Path, naming: FrameNaming, frames: list[float]) -> list[Path]:
    """One small flat EXR per frame, named by `naming`, its grey level rising with the frame."""
    paths = []
    for i, f in enumerate(frames):
        rgba = np.empty((H, W, 4), np.float32)
        rgba[..., :3] = 0.02 + 0.03 * i
        rgba[..., 3] = 1.0
        path = folder / naming.filename(f)
        write_exr(path, rgba, {"frame": f}, half=True)
        paths.append(path)
    return paths


def _fileseq_sequences(folder: Path, subframes: bool = False) -> list:
    fileseq = pytest.importorskip("fileseq")
    return fileseq.findSequencesOnDisk(str(folder), allow_subframes=subframes)


def test_fileseq_reads_an_integer_folder_as_one_sequence(tmp_path: Path) -> None:
    frames = parse_frames("0:24")
    _write(tmp_path, SWING, frames)
    (seq,) = _fileseq_sequences(tmp_path)
    assert seq.basename() == "swing." and seq.extension() == ".exr" and seq.zfill() == 4
    assert list(seq.frameSet()) == list(range(24))


@pytest.mark.parametrize(("spec", "expected"), [
    ("-5-5", "-5-5"),  # across 0
    ("9998-10002", "9998-10002"),  # past the padding
])
def test_fileseq_reads_negative_and_huge_frames_as_one_sequence(tmp_path: Path, spec: str, expected: str) -> None:
    _write(tmp_path, SWING, parse_frames(spec))
    (seq,) = _fileseq_sequences(tmp_path)
    assert str(seq.frameSet()) == expected


def test_fileseq_reads_a_half_frame_folder_as_one_sub_frame_sequence(tmp_path: Path) -> None:
    frames = parse_frames("0:48:0.5")
    naming = SWING.for_frames(frames)
    _write(tmp_path, naming, frames)
    assert len(list(tmp_path.glob("*.exr"))) == 96
    (seq,) = _fileseq_sequences(tmp_path, subframes=True)
    assert seq.basename() == "swing." and seq.extension() == ".exr"
    assert [float(f) for f in seq.frameSet()] == frames
    assert seq.decimalPlaces() == 4


def test_fileseq_reads_negative_and_finer_sub_frames_as_one_sequence(tmp_path: Path) -> None:
    frames = parse_frames("-2-2x0.25")
    naming = SWING.for_frames(frames)
    _write(tmp_path, naming, frames)
    (seq,) = _fileseq_sequences(tmp_path, subframes=True)
    assert [float(f) for f in seq.frameSet()] == frames
    fine = [Decimal(k) / 1000 for k in range(0, 10)]
    fine_dir = tmp_path / "fine"
    _write(fine_dir, SWING.for_frames(map(float, fine)), [float(f) for f in fine])
    (seq,) = _fileseq_sequences(fine_dir, subframes=True)
    assert seq.decimalPlaces() == 4 and [Decimal(f) for f in seq.frameSet()] == fine


def test_mixed_names_would_split_the_sub_frame_sequence(tmp_path: Path) -> None:
    """Why every frame of a sub-frame job has the decimals: fileseq keeps integer-named and
    fraction-named files in separate sequences."""
    for f in (0.0, 0.5, 1.0, 1.5):
        write_exr(tmp_path / (SWING.filename(f) if f.is_integer() else SWING_SUB.filename(f)),
                  np.ones((H, W, 4), np.float32), {}, half=True)
    assert len(_fileseq_sequences(tmp_path, subframes=True)) == 2


def _ffmpeg_frames(folder: Path, naming: FrameNaming, start: int) -> np.ndarray:
    """The frames ffmpeg's image2 demuxer decodes from `folder` (printf pattern, -start_number)."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    r = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error",
                        "-start_number", str(start), "-i", str(folder / naming.printf_pattern()),
                        "-f", "rawvideo", "-pix_fmt", "gray", "-"], capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode()
    return np.frombuffer(r.stdout, np.uint8).reshape(-1, H, W)


@pytest.mark.integration
def test_ffmpeg_reads_an_integer_folder_as_one_sequence(tmp_path: Path) -> None:
    _write(tmp_path, SWING, parse_frames("0:24"))
    frames = _ffmpeg_frames(tmp_path, SWING, 0)
    assert len(frames) == 24
    grey = frames[:, 0, 0].astype(int)
    assert (np.diff(grey) > 0).all()  # in frame order
    _write(tmp_path / "late", SWING, parse_frames("9995-10004"))  # past the padding: %04d prints 10000
    assert len(_ffmpeg_frames(tmp_path / "late", SWING, 9995)) == 10


def _oiiotool() -> str:
    oiio = pytest.importorskip("OpenImageIO")
    exe = Path(oiio.__file__).parent / "bin" / "oiiotool"
    found = str(exe) if exe.exists() else shutil.which("oiiotool")
    if found is None:
        pytest.skip("no oiiotool")
    return found


def _oiio_files(folder: Path, wildcard: str, *frames_arg: str) -> list[tuple[int, str]]:
    """(frame number, file) of each file oiiotool opens for a numeric wildcard (`#` = 4 digits)."""
    r = subprocess.run([_oiiotool(), *frames_arg, str(folder / wildcard), "--echo", "{FRAME_NUMBER} {TOP.filename}"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = [line.split(" ", 1) for line in r.stdout.splitlines() if line.strip()]
    return [(int(n), Path(name).name) for n, name in lines]


@pytest.mark.integration
def test_openimageio_reads_an_integer_folder_as_one_sequence(tmp_path: Path) -> None:
    """The wheel has no Filesystem sequence helpers in Python: its oiiotool expands `#` by
    scanning the folder (no --frames), as it does for a command over a whole sequence."""
    frames = parse_frames("0:24")
    _write(tmp_path, SWING, frames)
    assert _oiio_files(tmp_path, "swing.#.exr") == [(int(f), SWING.filename(f)) for f in frames]
    late = parse_frames("9998-10002")
    _write(tmp_path / "late", SWING, late)
    assert _oiio_files(tmp_path / "late", "swing.#.exr") == [(int(f), SWING.filename(f)) for f in late]


@pytest.mark.integration
def test_openimageio_opens_negative_frames_by_their_names(tmp_path: Path) -> None:
    """oiiotool's `#` with --frames -5-5 asks for exactly the names the naming gives negative
    frames (swing.-005.exr: the sign within the padding)."""
    frames = parse_frames("-5-5")
    _write(tmp_path, SWING, frames)
    assert _oiio_files(tmp_path, "swing.#.exr", "--frames", "-5-5") == [(int(f), SWING.filename(f)) for f in frames]


@pytest.mark.integration
def test_a_real_render_opens_as_one_sequence_in_each_tool(tmp_path: Path) -> None:
    """What the command line writes (not a stand-in): an integer render is one sequence for
    fileseq, ffmpeg's image2 and OpenImageIO; a half-frame render one sub-frame sequence for fileseq."""
    import sys

    root = Path(__file__).resolve().parents[2]
    small = ["--resolution", f"{W}x{H}", "--spp", "1", "--quality", "preview", "--no-movie", "-q"]
    for spec, folder in (("0-3", "whole"), ("0:2:0.5", "halves")):
        r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(root / "scenes" / "swing.bsdl3"), "-f", spec,
                            "-o", str(tmp_path / folder), *small], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    whole = tmp_path / "whole"
    exrs = [s for s in _fileseq_sequences(whole) if s.extension() == ".exr"]  # beside job.json, manifest.json
    (seq,) = exrs
    assert seq.basename() == "swing." and list(seq.frameSet()) == [0, 1, 2, 3]
    assert len(_ffmpeg_frames(whole, SWING, 0)) == 4
    assert _oiio_files(whole, "swing.#.exr") == [(f, SWING.filename(f)) for f in range(4)]
    (sub,) = [s for s in _fileseq_sequences(tmp_path / "halves", subframes=True) if s.extension() == ".exr"]
    assert [float(f) for f in sub.frameSet()] == [0.0, 0.5, 1.0, 1.5] and sub.decimalPlaces() == 4


@pytest.mark.parametrize(("text", "message"), [
    ("a##b##", "2 runs of '#': use one run of # for the frame number"),
    ("a##b.####", "2 runs of '#'"),  # the first run would stay literal in every name
    ("shot_#_v#.exr", "2 runs of '#'"),
    ("%04d", "use #### for %04d"),  # the frame would land in an appended .####: %04d.0000.exr
    ("shot.%04d.exr", "use #### for %04d"),
    ("shot.%d", "use # for %d"),
    ("shot_%3d", "use ### for %3d"),
])
def test_a_second_run_of_hashes_or_a_printf_number_is_refused(text: str, message: str) -> None:
    with pytest.raises(RenderError, match=re.escape(message)):
        FrameNaming.parse(text)


def test_a_job_files_pattern_with_two_runs_keeps_its_names() -> None:
    """A folder whose job file an older version wrote with such a pattern still resumes with the
    names it holds (the last run is the frame); only a new --name is refused. A literal % that is
    no printf number stays accepted."""
    assert FrameNaming.from_json("a##b.####").filename(7.0) == "a##b.0007.exr"
    assert FrameNaming.parse("100%_###").filename(1.0) == "100%_001.exr"
