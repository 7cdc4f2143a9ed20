"""The job file (farm.jobfile): a folder remembers its settings and frame plan, overrides that
would mix settings are refused, failures never hide, the movie comes from the plan and is encoded
again only when something changed, a one-frame job writes a still. Each test is one finding of
issue 17, run through the real command line (worker processes, ffmpeg)."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from renderfarm.farm.frames import parse_frames
from renderfarm.farm.jobfile import (
    JOB_NAME,
    JobRecord,
    frames_spec,
    read_job,
    render_command,
    settings_from_options,
    write_job,
)
from renderfarm.io.exr import read_exr

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "scenes" / "swing.bsdl3"
SMALL = ["--resolution", "32x32", "--spp", "2", "--quality", "preview"]

STATIC = """using 3D;
camera { perspective { eye [0,-5,1]; lookat [0,0,0]; resolution (24, 24); } background [0,0,0]; };
pointLight (1, [1,1,1]) { position [0,-4,4]; }
sphere (1, [0,0,0]) { matte { diffuse [.8,.2,.2]; } }
"""


def cli(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """The real command, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, cwd=cwd, timeout=300)


def movie_fps_and_frames(path: Path) -> tuple[float, int]:
    import imageio_ffmpeg

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True,
                           text=True)
    fps = next(float(part.split()[0]) for part in probe.stderr.split(",") if part.strip().endswith("fps"))
    return fps, frames


# --- the job file itself ------------------------------------------------------------------------

def test_frames_spec_gives_back_the_frames() -> None:
    for frames in ([0.0], [0.0, 1.0, 2.0], [0.0, 0.5, 1.0, 1.5], [1.0, 3.0, 5.0, 6.0, 10.0], [-3.0, -2.0, -1.0, 0.0],
                   [0.1, 0.2, 0.3, 7.0], [2.0, 4.0]):
        spec = frames_spec(frames)
        assert parse_frames(spec) == sorted(frames), spec
    assert frames_spec([12.0, 12.5, 13.0, 13.5, 14.0]) == "12-14x0.5"
    assert frames_spec([1.0]) == "1"


def _record(**settings: object) -> JobRecord:
    base = settings_from_options({"quality": "final", "variant": "auto", "seed": 0, "motion_blur": 1,
                                  "shutter": 0.5})
    return JobRecord("/x/swing.bsdl3", {**base, **settings}, {"fps": 24.0, "format": "mp4", "exposure": 0.0},
                     ["0:3"])


def test_differences_are_compared_by_effect() -> None:
    record = _record()
    assert record.differences({"spp": 8}) == []  # final's own 8 spp
    assert record.differences({"quality": "final", "variant": "auto"}) == []
    assert record.differences({"shutter": 0.25}) == []  # no motion blur: the shutter changes nothing
    [line] = record.differences({"spp": 16})
    assert line == "--spp: the job has 8 (from its quality preset, final), this run asks for 16"
    assert record.differences({"resolution": [64, 64], "seed": 3}) == [
        "--resolution: the job has the scene camera's, this run asks for 64x64",
        "--seed: the job has 0, this run asks for 3"]


def test_the_plan_is_the_union_of_the_specs(tmp_path: Path) -> None:
    record = _record().with_frames("2-5").with_frames("0:2")
    assert record.frames == ["0:3", "2-5"]  # 0:2 adds nothing
    assert record.plan() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    write_job(tmp_path, record)
    again = read_job(tmp_path)
    assert again is not None and again.plan() == record.plan() and again.settings == record.settings
    (tmp_path / JOB_NAME).write_text("{not json")
    with pytest.raises(Exception, match="unreadable job file"):
        read_job(tmp_path)


def test_the_render_command_is_quoted_for_a_shell() -> None:
    command = render_command("my scenes/swing.bsdl3", Path("render/my job"), [1.0, 2.0, 3.0])
    assert shlex.split(command) == ["render-anim", "my scenes/swing.bsdl3", "--frames", "1-3", "--out", "render/my job"]


# --- through the command line --------------------------------------------------------------------

@pytest.mark.integration
def test_a_failed_frame_is_never_hidden_and_the_printed_command_completes_the_job(tmp_path: Path) -> None:
    """Frame 2 of 0:6 crashes its worker every time: exit 1 (it was 2), the failed block, no movie
    (it was made from the other five, or failed with a gap error hiding the block); the printed
    command, run as printed (it dropped the run's --resolution/--spp/--quality), renders frame 2
    with the job's settings and completes the movie."""
    out = tmp_path / "swing"
    run = cli(str(SWING), "--frames", "0:6", *SMALL, "--retries", "0", "--out", str(out),
              env={"RENDER_ANIM_TEST_CRASH_FRAME": "2"})
    assert run.returncode == 1, run.stderr
    assert "1 frame(s) failed: 2" in run.stderr
    assert "no movie: 1 frame(s) of the job are missing: 2" in run.stderr
    assert not (tmp_path / "swing.mp4").exists()
    command = next(line.split("re-render them with: ", 1)[1] for line in run.stderr.splitlines()
                   if "re-render them with: " in line)
    assert shlex.split(command) == ["render-anim", str(SWING), "--frames", "2", "--out", str(out)]
    again = cli(*shlex.split(command)[1:])
    assert again.returncode == 0, again.stderr
    assert "1 rendered" in again.stdout
    rgba, _ = read_exr(out / "swing.0002.exr")
    assert rgba.shape[:2] == (32, 32)  # the job's resolution, not the scene's 512x512
    assert movie_fps_and_frames(tmp_path / "swing.mp4") == (24.0, 6)


@pytest.mark.integration
def test_a_gap_is_named_not_a_changed_step(tmp_path: Path) -> None:
    """Frame 1 of 0:3 fails: the movie was made from 0 and 2 with an inferred step of 2; now it is
    a named gap, and --allow-gaps makes the movie with a note naming it."""
    out = tmp_path / "swing"
    run = cli(str(SWING), "-f", "0:3", *SMALL, "--retries", "0", "-o", str(out), "-q",
              env={"RENDER_ANIM_TEST_CRASH_FRAME": "1"})
    assert run.returncode == 1 and "missing: 1;" in run.stderr and not (tmp_path / "swing.mp4").exists()
    allowed = cli("movie", str(out), "--allow-gaps")
    assert allowed.returncode == 0, allowed.stderr
    assert "1 frame(s) of the job are missing: 1; the movie goes straight" in allowed.stderr
    assert movie_fps_and_frames(tmp_path / "swing.mp4")[1] == 2


@pytest.mark.integration
def test_an_override_that_would_mix_settings_is_refused(tmp_path: Path) -> None:
    """`--frames 1 --resolution 16x16` into a 32x32 job rendered without a word (then the movie
    failed); now it is refused with the differences, and --force starts the job afresh."""
    out = tmp_path / "swing"
    assert cli(str(SWING), "--frames", "0:3", *SMALL, "--out", str(out), "--no-movie").returncode == 0
    mixed = cli(str(SWING), "--frames", "1", "--resolution", "16x16", "--spp", "4", "--out", str(out))
    assert mixed.returncode == 2
    assert "would mix two in one sequence" in mixed.stderr
    assert "--resolution: the job has 32x32, this run asks for 16x16" in mixed.stderr
    assert "--spp: the job has 2, this run asks for 4" in mixed.stderr
    assert "Traceback" not in mixed.stderr
    same = cli(str(SWING), "--frames", "1", "--spp", "2", "--out", str(out), "--no-movie")  # as the job: fine
    assert same.returncode == 0 and "0 rendered, 1 skipped" in same.stdout
    forced = cli(str(SWING), "--frames", "1", "--resolution", "16x16", "--out", str(out), "--force", "--no-movie")
    assert forced.returncode == 0, forced.stderr
    record = read_job(out)
    assert record is not None and record.plan() == [1.0] and record.settings["resolution"] == [16, 16]


@pytest.mark.integration
def test_movie_settings_are_the_jobs_and_an_unchanged_movie_is_not_encoded_again(tmp_path: Path) -> None:
    """After `movie --fps 12`, a render that skipped every frame re-encoded the movie at 24 fps;
    `render` had no --fps/--format/--exposure."""
    out = tmp_path / "swing"
    first = cli(str(SWING), "--frames", "0:4", *SMALL, "--out", str(out), "--fps", "10")
    assert first.returncode == 0, first.stderr
    movie = tmp_path / "swing.mp4"
    assert movie_fps_and_frames(movie) == (10.0, 4)
    assert read_job(out).movie == {"fps": 10.0, "format": "mp4", "exposure": 0.0}
    assert cli("movie", str(out), "--fps", "12").returncode == 0
    stamp = movie.stat().st_mtime_ns
    skipped = cli(str(SWING), "--out", str(out))  # the job's frames and settings
    assert skipped.returncode == 0 and "0 rendered, 4 skipped" in skipped.stdout
    assert "not encoded again" in skipped.stderr and movie.stat().st_mtime_ns == stamp
    assert movie_fps_and_frames(movie) == (12.0, 4)
    brighter = cli(str(SWING), "--out", str(out), "--exposure", "1", "--format", "mpg")
    assert brighter.returncode == 0 and (tmp_path / "swing.mpg").exists()
    assert read_job(out).movie == {"fps": 12.0, "format": "mpg", "exposure": 1.0}


@pytest.mark.integration
def test_a_one_frame_job_writes_a_still_not_a_movie(tmp_path: Path) -> None:
    scene = tmp_path / "ball.bsdl3"
    scene.write_text(STATIC)
    run = cli(str(scene), "--spp", "2", "--out", str(tmp_path / "ball"))
    assert run.returncode == 0, run.stderr
    assert "still:" in run.stdout and not (tmp_path / "ball.mp4").exists()
    from PIL import Image

    with Image.open(tmp_path / "ball" / "ball.0000.png") as png:
        assert png.size == (24, 24)
        assert max(png.convert("RGB").getpixel((12, 12))) > 0  # the lit red ball


def test_a_mistyped_command_is_named() -> None:
    from click.testing import CliRunner

    from renderfarm.cli import main

    result = CliRunner().invoke(main, ["inof", str(SWING)])
    assert result.exit_code == 2
    assert "No such command 'inof'. Did you mean 'info'?" in result.output
    assert "unexpected extra argument" not in result.output


@pytest.mark.integration
def test_a_dry_run_prints_the_plan_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "shot"
    run = cli(str(SWING), "-f", "0-11", *SMALL, "-o", str(out), "-j", "1", "--name", "shot_###", "--dry-run")
    assert run.returncode == 0, run.stderr
    assert "shot_000.exr" in run.stdout and "shot_011.exr" in run.stdout and "32x32" in run.stdout
    assert not out.exists()  # nothing written: no folder, no job file
    real = cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "-j", "1", "--name", "shot_###", "--no-movie")
    assert real.returncode == 0, real.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == ["shot_000.exr", "shot_001.exr", "shot_002.exr"]
    renamed = cli(str(SWING), "-f", "3", "-o", str(out), "--name", "take_####")
    assert renamed.returncode == 2 and "--name: the job's frames are named shot_###" in renamed.stderr
