"""The job file (farm.jobfile): a folder remembers its settings and frame plan, overrides that
would mix settings are refused, failures never hide, the movie comes from the plan and is encoded
again only when something changed, a one-frame job writes a still. Each test is one finding of
issue 17, run through the real command line (worker processes, ffmpeg)."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from renderfarm.errors import RenderError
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
    failed); now it is refused with the differences, and --force starts the job afresh (its whole
    plan rendered again with the new settings)."""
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
    assert record is not None and record.plan() == [0.0, 1.0, 2.0] and record.settings["resolution"] == [16, 16]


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
    grown = cli(str(scene), "-f", "1-2", "--spp", "2", "--out", str(tmp_path / "ball"))  # a movie now
    assert grown.returncode == 0 and (tmp_path / "ball.mp4").exists(), grown.stderr
    assert not (tmp_path / "ball" / "ball.0000.png").exists()  # the one-frame job's still went with it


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


# --- what a QA pass found after the first version ------------------------------------------------

def _swing_copy(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    scene = folder / "swing.bsdl3"
    scene.write_text(SWING.read_text())
    return scene


@pytest.mark.integration
def test_a_fractional_frame_in_a_whole_frame_job_is_refused_and_force_renames_the_job(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    half = cli(str(SWING), "-f", "2.5", "-o", str(out), "--no-movie")
    assert half.returncode == 2 and "frame 2.5 needs names with decimals" in half.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == ["swing.0000.exr", "swing.0001.exr", "swing.0002.exr"]
    forced = cli(str(SWING), "-f", "2.5", "-o", str(out), "--force")
    assert forced.returncode == 0, forced.stderr
    assert "all 4 frame(s) of its plan are rendered again" in forced.stderr
    assert "the frames named swing.####.exr (whole frames) stay in the folder" in forced.stderr
    record = read_job(out)
    assert record.plan() == [0.0, 1.0, 2.0, 2.5] and record.naming.decimals == 4
    assert (out / "swing.0002.5000.exr").exists() and (out / "swing.0000.0000.exr").exists()


@pytest.mark.integration
def test_force_with_new_settings_keeps_the_plan_and_renders_all_of_it(tmp_path: Path) -> None:
    """`-f 1 --force --resolution 16x16` on a 4-frame job shrank the plan to frame 1 and left three
    32x32 frames and the old movie behind; --force without --frames threw the plan away."""
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-3", *SMALL, "-o", str(out)).returncode == 0
    forced = cli(str(SWING), "-f", "1", "--resolution", "16x16", "-o", str(out), "--force")
    assert forced.returncode == 0, forced.stderr
    assert "4 rendered" in forced.stdout and read_job(out).plan() == [0.0, 1.0, 2.0, 3.0]
    assert all(read_exr(p)[0].shape[:2] == (16, 16) for p in out.glob("*.exr"))
    assert movie_fps_and_frames(tmp_path / "swing.mp4")[1] == 4
    again = cli(str(SWING), "--spp", "1", "-o", str(out), "--force", "--no-movie")  # no --frames: the plan
    assert again.returncode == 0 and "4 rendered" in again.stdout and read_job(out).plan() == [0.0, 1.0, 2.0, 3.0]


@pytest.mark.integration
def test_a_damaged_frame_renders_again(tmp_path: Path) -> None:
    """An emptied EXR counted as done and current (then the movie failed on it, run after run)."""
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out)).returncode == 0
    (out / "swing.0001.exr").write_bytes(b"")
    again = cli(str(SWING), "-o", str(out))
    assert again.returncode == 0, again.stderr
    assert "1 rendered, 2 skipped" in again.stdout
    assert read_exr(out / "swing.0001.exr")[0].shape[:2] == (32, 32)


@pytest.mark.integration
def test_stale_frames_are_named_in_the_movie_and_the_plan_growing_is_said(tmp_path: Path) -> None:
    scene = _swing_copy(tmp_path / "scene")
    out = tmp_path / "swing"
    assert cli(str(scene), "-f", "0-3", *SMALL, "-o", str(out)).returncode == 0
    scene.write_text(scene.read_text().replace("diffuse [.2,.5,.2]", "diffuse [.5,.2,.2]"))  # the lawn turns red
    one = cli(str(scene), "-f", "1", "-o", str(out))
    assert one.returncode == 0, one.stderr
    assert "3 frame(s) of the job are stale (rendered before the scene or a setting changed): 0, 2, 3" in one.stderr
    movie = cli("movie", str(out))
    assert movie.returncode == 0 and "3 frame(s) of the job are stale" in movie.stderr
    grown = cli(str(scene), "-f", "4-5", "-o", str(out), "--no-movie")
    assert "note: 4-5 join the job's plan, now 6 frame(s)" in grown.stderr or "note: 4,5 join" in grown.stderr


@pytest.mark.integration
def test_a_moved_scene_keeps_its_job(tmp_path: Path) -> None:
    scene = _swing_copy(tmp_path / "before")
    out = tmp_path / "swing"
    assert cli(str(scene), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    moved = tmp_path / "after" / "swing.bsdl3"
    moved.parent.mkdir()
    scene.rename(moved)
    run = cli(str(moved), "-o", str(out), "--no-movie")
    assert run.returncode == 0, run.stderr
    assert "is gone: the job follows" in run.stderr and "0 rendered, 3 skipped" in run.stdout
    assert read_job(out).scene == str(moved.resolve())


@pytest.mark.integration
def test_a_folder_that_lost_its_job_file_keeps_its_names(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    (out / JOB_NAME).unlink()
    again = cli(str(SWING), *SMALL, "-o", str(out), "--no-movie")
    assert again.returncode == 0, again.stderr
    assert "0 rendered, 3 skipped" in again.stdout  # its own frames, by their names, are its plan
    assert not list(out.glob("frame_*.exr")) and read_job(out).naming.pattern == "swing.####"


@pytest.mark.parametrize(("edit", "message"), [
    ([], "the file must be a JSON object"),
    ({"scene": 5}, "scene must be the scene file's path, not 5"),
    ({"frames": "0:3"}, 'frames must be a list of frame specs'),
    ({"settings": {"quality": "ultra"}}, "settings.quality must be one of preview, draft, final"),
    ({"settings": {"spp": "four"}}, 'settings.spp must be a whole number >= 1, not "four"'),
    ({"settings": {"spp": -1}}, "settings.spp must be a whole number >= 1, not -1"),
    ({"movie": {"fps": 1e9, "format": "mp4", "exposure": 0}}, "movie.fps must be a number of frames per second"),
    ("drop-scene", "scene is missing"),
])
def test_a_hand_edited_job_file_names_the_field(tmp_path: Path, edit: object, message: str) -> None:
    write_job(tmp_path, _record())
    data = json.loads((tmp_path / JOB_NAME).read_text())
    if edit == "drop-scene":
        del data["scene"]
    elif isinstance(edit, dict):
        for key, value in edit.items():
            data[key] = {**data[key], **value} if isinstance(value, dict) and key == "settings" else value
    else:
        data = edit
    (tmp_path / JOB_NAME).write_text(json.dumps(data))
    with pytest.raises(RenderError, match="unreadable job file") as caught:
        read_job(tmp_path)
    assert message in str(caught.value)


@pytest.mark.integration
def test_log_json_says_why_a_run_ends(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    bad = cli(str(SWING), "-f", "1:", "-o", str(out), "--log-json")
    assert bad.returncode == 2
    event = json.loads(bad.stdout.splitlines()[-1])
    assert event["event"] == "error" and "1:" in event["message"] and event["time"]
    crash = cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--retries", "0", "--log-json",
                env={"RENDER_ANIM_TEST_CRASH_FRAME": "1"})
    summary = json.loads(crash.stdout.splitlines()[-1])
    assert crash.returncode == 1 and summary["event"] == "summary"
    assert shlex.split(summary["rerender_command"]) == ["render-anim", str(SWING), "--frames", "1", "--out", str(out)]


@pytest.mark.integration
def test_re_denoising_keeps_frames_current(tmp_path: Path) -> None:
    """`render-anim denoise` rewrites the EXRs in place: their new sizes are recorded, so the next
    run does not take them for damaged files and render them again."""
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-1", *SMALL, "--denoise", "-o", str(out), "--no-movie").returncode == 0
    assert cli("denoise", str(out), "--denoise-quality", "high", "--no-movie").returncode == 0
    again = cli(str(SWING), "-o", str(out), "--no-movie")
    assert again.returncode == 0 and "0 rendered, 2 skipped" in again.stdout, again.stdout + again.stderr


# --- the second QA pass ----------------------------------------------------------------------------

@pytest.mark.integration
def test_force_with_another_scene_keeps_the_plan_and_the_settings(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-3", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    other = _swing_copy(tmp_path / "copy")
    refused = cli(str(other), "-o", str(out))
    assert refused.returncode == 2 and "add --force to render the job's frames from this scene" in refused.stderr
    forced = cli(str(other), "-o", str(out), "--force", "--no-movie")
    assert forced.returncode == 0, forced.stderr
    assert "it renders" in forced.stderr and "all 4 frame(s) of its plan are rendered again" in forced.stderr
    record = read_job(out)
    assert record.scene == str(other.resolve()) and record.plan() == [0.0, 1.0, 2.0, 3.0]
    assert record.settings["resolution"] == [32, 32] and "4 rendered" in forced.stdout


@pytest.mark.integration
def test_sigterm_ends_a_render_like_ctrl_c_with_the_command_that_resumes_it(tmp_path: Path) -> None:
    import signal
    import time

    out = tmp_path / "swing"
    proc = subprocess.Popen([sys.executable, "-m", "renderfarm.cli", str(SWING), "-f", "0-3", *SMALL, "-o", str(out),
                             "-j", "1", "--log-json", "--no-movie"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "2"})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out / "swing.0001.exr").exists():
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    event = json.loads(stdout.splitlines()[-1])
    assert event["event"] == "interrupted" and event["signal"] == "SIGTERM"
    assert shlex.split(event["resume_command"]) == ["render-anim", str(SWING), "--out", str(out)]  # no --force
    assert "Traceback" not in stderr
    resumed = cli(*shlex.split(event["resume_command"])[1:], "--no-movie")
    assert resumed.returncode == 0 and "2 rendered, 2 skipped" in resumed.stdout


@pytest.mark.integration
def test_out_dot_puts_the_movie_beside_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "shot"
    out.mkdir()
    run = cli(str(SWING), "-f", "0-2", *SMALL, "-o", ".", cwd=out)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "shot.mp4").exists() and not (out / ".mp4").exists()


@pytest.mark.integration
def test_a_folder_without_its_job_file_adds_frames_to_what_it_holds(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    (out / JOB_NAME).unlink()
    more = cli(str(SWING), "-f", "3", *SMALL, "-o", str(out))
    assert more.returncode == 0, more.stderr
    assert "join the frames the folder holds, now 4 frame(s)" in more.stderr and "still:" not in more.stdout
    assert read_job(out).plan() == [0.0, 1.0, 2.0, 3.0] and movie_fps_and_frames(tmp_path / "swing.mp4")[1] == 4


@pytest.mark.integration
def test_an_unreadable_frame_stops_the_movie_with_the_command_that_renders_it_again(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    exr = out / "swing.0001.exr"
    data = bytearray(exr.read_bytes())
    data[len(data) // 2:] = bytes(len(data) - len(data) // 2)  # same size, its pixels gone
    exr.write_bytes(bytes(data))
    movie = cli("movie", str(out))
    assert movie.returncode == 2 and "cannot read" in movie.stderr
    command = movie.stderr.split("render it again with `", 1)[1].split("`", 1)[0]
    assert shlex.split(command) == ["render-anim", str(SWING), "--frames", "1", "--out", str(out), "--force"]
    assert cli(*shlex.split(command)[1:]).returncode == 0 and (tmp_path / "swing.mp4").exists()


@pytest.mark.integration
def test_the_variant_and_the_view_are_compared_and_named_by_what_they_are(tmp_path: Path) -> None:
    from renderfarm.scene import backend

    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    same = cli(str(SWING), "-f", "0", "--variant", backend.choose("auto").variant, "-o", str(out), "--no-movie")
    assert same.returncode == 0, same.stderr  # what "auto" chose here: no difference
    view = cli(str(SWING), "-f", "0", "--view", "booga", "-o", str(out))
    assert view.returncode == 2 and "--view: the job has srgb (its integrator's), this run asks for booga" in view.stderr


def test_a_job_file_cannot_hold_what_the_options_refuse(tmp_path: Path) -> None:
    for field, value, message in (("naming", "a##b##", "naming: frame name pattern"),
                                  ("frames", [], "frames must be a list of frame specs")):
        write_job(tmp_path, _record())
        data = json.loads((tmp_path / JOB_NAME).read_text())
        data[field] = value
        (tmp_path / JOB_NAME).write_text(json.dumps(data))
        with pytest.raises(RenderError, match=message):
            read_job(tmp_path)


@pytest.mark.integration
def test_an_uneven_plan_is_said_in_the_movie(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-3", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    run = cli(str(SWING), "-f", "6", "-o", str(out))
    assert run.returncode == 0, run.stderr
    assert "the job's frames are not evenly spaced (0-3,6): the movie shows them one after another" in run.stderr


def test_usage_errors_and_odd_values_under_log_json_and_in_names() -> None:
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(SWING), "--spp", "0", "--log-json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    event = json.loads(r.stdout.splitlines()[-1])
    assert event["event"] == "error" and event["usage"] and "--spp" in event["message"]
    from renderfarm.farm.naming import FrameNaming

    assert FrameNaming.parse("shot.").filename(12) == "shot.0012.exr"
    with pytest.raises(RenderError, match="frame 1E[+]400 is too large"):
        parse_frames("1e400")


# --- the third QA pass ---------------------------------------------------------------------------

@pytest.mark.integration
def test_a_scene_reached_through_a_symlink_stays_current(tmp_path: Path) -> None:
    """The job recorded the symlink's target while the frames' seeds came from the link's name:
    status called every frame stale and its command rendered them all again."""
    scene = _swing_copy(tmp_path / "v")
    link = tmp_path / "v" / "current.bsdl3"
    link.symlink_to(scene.name)
    out = tmp_path / "shot"
    assert cli(str(link), "-f", "0-2", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    status = cli("status", str(out))
    assert status.returncode == 0 and "3 done, 0 stale" in status.stdout, status.stdout
    assert "0 rendered, 3 skipped" in cli(str(link), "-o", str(out), "--no-movie").stdout


@pytest.mark.integration
def test_odd_scene_names_and_minus_zero(tmp_path: Path) -> None:
    scene = tmp_path / "sh#t 50%d.bsdl3"
    scene.write_text(SWING.read_text())
    out = tmp_path / "odd"
    assert cli(str(scene), "-f", "-0,1", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    assert sorted(p.name for p in out.glob("*.exr")) == ["sh_t 50_d.0000.exr", "sh_t 50_d.0001.exr"]
    again = cli(str(scene), "-f", "0", "-o", str(out), "--no-movie")  # -0 is frame 0: current
    assert again.returncode == 0 and "0 rendered, 1 skipped" in again.stdout, again.stderr
    assert cli("status", str(out)).returncode == 0


@pytest.mark.integration
def test_an_interrupted_forced_run_resumes_the_frames_it_had_not_finished(tmp_path: Path) -> None:
    import signal
    import time

    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-3", *SMALL, "-o", str(out), "--no-movie").returncode == 0
    proc = subprocess.Popen([sys.executable, "-m", "renderfarm.cli", str(SWING), "-o", str(out), "-j", "1", "--force",
                             "--no-movie"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "2"})
    stamp = (out / "swing.0001.exr").stat().st_mtime_ns
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (out / "swing.0001.exr").stat().st_mtime_ns == stamp:
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    command = stderr.split("`", 2)[1]
    assert shlex.split(command) == ["render-anim", str(SWING), "--frames", "2,3", "--out", str(out), "--force"]
    resumed = cli(*shlex.split(command)[1:], "--no-movie")
    assert resumed.returncode == 0 and "2 rendered, 0 skipped" in resumed.stdout


@pytest.mark.integration
def test_movie_output_suffix_chooses_the_format(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    assert cli(str(SWING), "-f", "0-2", *SMALL, "-o", str(out), "--format", "mpg", "--no-movie").returncode == 0
    made = cli("movie", str(out), "--output", str(tmp_path / "other.mp4"))
    assert made.returncode == 0 and "does not end in" not in made.stderr, made.stderr
    assert (tmp_path / "other.mp4").read_bytes()[4:8] == b"ftyp"  # an MP4, not MPEG-1


@pytest.mark.integration
@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_an_interrupt_at_any_moment_of_the_start_ends_cleanly(tmp_path: Path, signame: str) -> None:
    """While Mitsuba was being imported a KeyboardInterrupt ended in 'SystemError: __import__
    returned a result with an exception set' (Ctrl-C) or a nanobind abort, exit 134 (SIGTERM)."""
    import signal
    import time

    # From 0.4 s: the command's own code runs by then (the interpreter's first ~0.15 s, before any
    # of it, are Python's: a signal there ends it as any Python program).
    for k, delay in enumerate((0.4, 0.6, 0.9, 1.3)):
        proc = subprocess.Popen([sys.executable, "-m", "renderfarm.cli", str(SWING), "-f", "0-3", *SMALL,
                                 "-o", str(tmp_path / f"run{k}"), "-j", "1", "--no-movie"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "0"})
        time.sleep(delay)
        proc.send_signal(getattr(signal, signame))
        _, stderr = proc.communicate(timeout=60)
        assert proc.returncode == (143 if signame == "SIGTERM" else 130), (delay, stderr)
        assert "Traceback" not in stderr and "Error" not in stderr and f"interrupted ({signame})" in stderr, stderr
        assert "nothing changed" in stderr or "renders what is left" in stderr or "to resume" in stderr
