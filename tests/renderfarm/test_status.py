"""`render-anim status OUT_DIR` (farm.status.job_status): a job's frames done, stale, failed,
missing or never rendered, from its folder alone, with the command that finishes the job."""

from __future__ import annotations

import fcntl
import json
import os
import shlex
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from bsdl.parser import parse
from renderfarm.cli import main
from renderfarm.errors import RenderError
from renderfarm.farm.folderlock import LOCK_NAME, lock_holder, output_lock
from renderfarm.farm.frames import parse_frames
from renderfarm.farm.job import job_fingerprints, job_for_record
from renderfarm.farm.jobfile import JobRecord, read_job, write_job
from renderfarm.farm.manifest import EXR_MAGIC, FrameRecord, Manifest
from renderfarm.farm.naming import default_naming
from renderfarm.farm.status import STATES, job_status
from renderfarm.scene import backend

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "scenes" / "swing.bsdl3"
RENDER_ANIM = ROOT / ".venv" / "bin" / "render-anim"
BEFORE = Path(__file__).parent / "data" / "folder_before_restructure"
TINY = ["--resolution", "32x32", "--spp", "2", "--quality", "preview", "--workers", "1", "--no-movie"]


def _render(scene: Path, out: Path, frames: str, *extra: str) -> None:
    result = CliRunner().invoke(main, [str(scene), "--frames", frames, "--out", str(out), *TINY, *extra])
    assert result.exit_code == 0, result.output


def _scene_copy(tmp_path: Path) -> Path:
    scene = tmp_path / "swing.bsdl3"
    shutil.copy(SWING, scene)
    return scene


def _finish(status_command: str) -> None:
    """Run a printed finish command as printed (in this process)."""
    args = shlex.split(status_command)
    assert args[0] == "render-anim"
    result = CliRunner().invoke(main, [*args[1:], "--workers", "1", "--no-movie"])
    assert result.exit_code == 0, result.output


def test_a_complete_job_is_done_and_exits_0(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    _render(SWING, out, "0:3")
    status = job_status(out)
    assert [f.state for f in status.frames] == ["done"] * 3 and status.complete
    assert status.counts == {"done": 3, "stale": 0, "failed": 0, "missing": 0, "never": 0}
    assert status.finish_command is None and status.seconds_left == 0.0 and status.seconds_spent > 0
    assert status.scene == str(SWING.resolve()) and status.variant == backend.choose("auto").variant
    assert [f.file for f in status.frames] == [default_naming("swing").filename(f) for f in (0.0, 1.0, 2.0)]
    assert all(f.spp == 2 and f.seconds and f.fingerprint for f in status.frames)
    result = CliRunner().invoke(main, ["status", str(out)])
    assert result.exit_code == 0, result.output
    assert "3 done, 0 stale, 0 failed, 0 missing, 0 never rendered" in result.output
    assert "complete" in result.output
    data = json.loads(CliRunner().invoke(main, ["status", str(out), "--json"]).output)
    assert data["complete"] and data["counts"]["done"] == 3 and len(data["frames"]) == 3


def test_failed_missing_and_never_rendered_frames_and_the_command_that_finishes(tmp_path: Path) -> None:
    """Frame 1 failed (recorded as a run records it), frame 2's EXR was deleted, frames 4 and 5
    are in the plan but were never rendered: each is reported as such, exit status 1, and the
    printed command, run as printed, renders exactly those and completes the job."""
    out = tmp_path / "swing"
    _render(SWING, out, "0:4")
    record = read_job(out)
    write_job(out, record.with_frames("4:6"))  # as a run of 0:6 interrupted before 4 and 5 leaves it
    manifest = Manifest(out)
    failed_file = manifest.frames[record.naming.filename(1.0)]
    manifest.record(FrameRecord(1.0, failed_file.file, failed_file.fingerprint, 0, 0.0, "failed",
                                "FrameFailed: frame 1 ran for more than 0.5 s (the frame timeout)\n  and more " * 4))
    manifest.close()
    (out / record.naming.filename(2.0)).unlink()
    status = job_status(out, workers=2)
    assert {f.frame: f.state for f in status.frames} == {0.0: "done", 1.0: "failed", 2.0: "missing", 3.0: "done",
                                                         4.0: "never", 5.0: "never"}
    assert status.counts == {"done": 2, "stale": 0, "failed": 1, "missing": 1, "never": 2}
    assert not status.complete and status.frames[1].error.startswith("FrameFailed: frame 1 ran")
    assert status.seconds_left is not None and status.seconds_left > 0 and status.workers == 2
    command = status.finish_command
    assert command is not None and shlex.split(command)[:2] == ["render-anim", str(SWING.resolve())]
    args = shlex.split(command)
    assert sorted(parse_frames(args[args.index("--frames") + 1])) == [1.0, 2.0, 4.0, 5.0]
    text = status.text()
    assert "frame 1 (" in text and "the frame timeout" in text and "..." in text  # one line, truncated
    assert "\n  and more" not in text
    assert "missing (recorded as done, but the file is gone): 2" in text and "never rendered: 4,5" in text
    assert f"finish the job with: {command}" in text
    result = CliRunner().invoke(main, ["status", str(out), "--json"])
    assert result.exit_code == 1
    data = json.loads(result.output)
    assert data["counts"]["failed"] == 1 and data["finish_command"] == command
    assert [f["state"] for f in data["frames"]] == ["done", "failed", "missing", "done", "never", "never"]
    _finish(command)
    after = job_status(out)
    assert after.complete and after.counts["done"] == 6


def test_a_changed_scene_or_setting_makes_done_frames_stale(tmp_path: Path) -> None:
    scene = _scene_copy(tmp_path)
    out = tmp_path / "swing"
    _render(scene, out, "0:3")
    assert job_status(out).complete
    scene.write_text(scene.read_text().replace("background [.3,.3,.3];", "background [.4,.4,.4];"))
    status = job_status(out)
    assert [f.state for f in status.frames] == ["stale"] * 3 and not status.complete
    # Every frame of the plan is to render: the command renders the plan, without --frames.
    assert status.finish_command == f"render-anim {scene.resolve()} --out {out}"
    assert "stale (scene or settings changed since they were rendered): 0-2" in status.text()
    assert CliRunner().invoke(main, ["status", str(out)]).exit_code == 1
    _finish(status.finish_command)
    assert job_status(out).complete
    record = read_job(out)
    record.settings["spp"] = 3  # as `--force --spp 3` for the next run would record it
    write_job(out, record)
    assert [f.state for f in job_status(out).frames] == ["stale"] * 3
    # Without checking, the manifest alone: done.
    quick = job_status(out, check_current=False)
    assert quick.complete and quick.variant is None


def test_a_scene_that_is_gone_or_broken_leaves_the_manifest_s_word(tmp_path: Path) -> None:
    scene = _scene_copy(tmp_path)
    out = tmp_path / "swing"
    _render(scene, out, "0:2")
    scene.write_text("camera { this is not bsdl")
    status = job_status(out)
    assert [f.state for f in status.frames] == ["done"] * 2
    assert any("no longer parses" in p and "unknown" in p for p in status.problems)
    assert "note: the scene" in status.text()
    scene.unlink()
    status = job_status(out)
    assert [f.state for f in status.frames] == ["done"] * 2
    assert any("is gone" in p for p in status.problems)
    result = CliRunner().invoke(main, ["status", str(out)])
    # Not complete: nothing can tell, and nothing can go on, until the scene is found (its new path).
    assert result.exit_code == 1 and "is gone" in result.output and "Traceback" not in result.output
    assert "give the scene's new path" in result.output and "finish the job with" not in result.output
    # The headline does not call them current: nothing could say so.
    assert "done and current" not in result.output
    assert f"every frame is done; whether they are current is unknown: the scene {scene} is gone" in result.output
    assert status.unchecked == f"the scene {scene} is gone" and status.to_json()["current_unknown"] == status.unchecked


def test_a_folder_made_before_job_files_is_reported_by_its_manifest(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    shutil.copytree(BEFORE / "swing-default", out)
    (out / "frame_+000001.500000.exr").unlink()
    status = job_status(out)
    assert status.record is None and [f.frame for f in status.frames] == [0.0, 1.5, 7.25]
    assert [f.state for f in status.frames] == ["done", "missing", "done"]
    assert [f.file for f in status.frames] == ["frame_+000000.000000.exr", "frame_+000001.500000.exr",
                                               "frame_+000007.250000.exr"]
    assert any("no job.json (made before job files)" in p for p in status.problems)
    assert status.finish_command is not None and "--frames 1.5" in status.finish_command
    assert any("the command below renders with the default settings" in p for p in status.problems)


def test_a_complete_folder_without_a_job_file_mentions_no_command(tmp_path: Path) -> None:
    """Every recorded frame is there: no command is printed, so the note speaks of none, and the
    headline does not call frames current that nothing was compared with."""
    out = tmp_path / "swing"
    shutil.copytree(BEFORE / "swing-default", out)
    status = job_status(out)
    assert status.finish_command is None and status.complete
    text = status.text()
    assert "no job.json" in text and "command below" not in text and "finish the job" not in text
    assert "every frame is done; whether they are current is unknown: the folder has no job.json" in text


def test_not_a_render_folder_is_an_error_without_a_traceback(tmp_path: Path) -> None:
    with pytest.raises(RenderError, match="not a render folder"):
        job_status(tmp_path)
    (tmp_path / "a-file").write_text("")
    with pytest.raises(RenderError, match="a-file is not a folder"):
        job_status(tmp_path / "a-file")
    for folder, said in ((tmp_path, f"{tmp_path}: not a render folder"),
                         (tmp_path / "nowhere", f"{tmp_path / 'nowhere'} does not exist")):
        result = CliRunner().invoke(main, ["status", str(folder)])
        assert result.exit_code == 2 and said in result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
    assert "not a render folder" not in CliRunner().invoke(main, ["status", str(tmp_path / "nowhere")]).output
    (tmp_path / "job.json").write_text("{not json")
    result = CliRunner().invoke(main, ["status", str(tmp_path)])
    assert result.exit_code == 2 and "unreadable job file" in result.output


def test_the_installed_command_s_exit_codes(tmp_path: Path) -> None:
    """The real entry point: 0 complete, 1 frames left, 2 not a render folder; --json parses."""
    out = tmp_path / "swing"
    _render(SWING, out, "0:2")

    def status(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(RENDER_ANIM), "status", *args], capture_output=True, text=True, timeout=120)

    done = status(str(out), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["complete"] is True
    (out / read_job(out).naming.filename(1.0)).unlink()
    left = status(str(out))
    assert left.returncode == 1 and "1 missing" in left.stdout
    bad = status(str(tmp_path))
    assert bad.returncode == 2 and bad.stderr.startswith("error:") and "Traceback" not in bad.stderr


def test_status_of_a_1000_frame_job_is_fast(tmp_path: Path) -> None:
    """1,000 done frames, each fingerprinted as a run records it (a done frame's file only has to
    exist and start as an EXR), 500 more never rendered: the status takes well under a second or two here."""
    out = tmp_path / "long"
    scene = parse(SWING)
    naming = default_naming("swing")
    record = JobRecord(scene=str(SWING.resolve()), settings={"spp": 2, "resolution": [32, 32], "quality": "preview"},
                       movie={"fps": 24.0, "format": "mp4", "exposure": 0.0}, frames=["0:1500"], naming=naming)
    write_job(out, record)
    done = [float(f) for f in range(1000)]
    variant = backend.choose("auto").variant
    fingerprints = job_fingerprints(job_for_record(record, scene, out, frames=done), variant, {}, done)
    manifest = Manifest(out, record.scene)
    for f in done:
        manifest.frames[naming.filename(f)] = FrameRecord(f, naming.filename(f), fingerprints[f], 1, 0.5, "done",
                                                          spp=2)
        (out / naming.filename(f)).write_bytes(EXR_MAGIC)  # an EXR's start: intact (no size recorded)
    manifest.save()
    started = time.perf_counter()
    status = job_status(out, workers=4)
    seconds = time.perf_counter() - started
    assert status.counts == {**dict.fromkeys(STATES, 0), "done": 1000, "never": 500}
    assert status.seconds_left == pytest.approx(125 * 0.5)  # 500 frames, 4 workers, 0.5 s each
    assert "--frames 1000-1499" in status.finish_command
    print(f"status of 1,500 frames (1,000 fingerprinted): {seconds * 1000:.0f} ms")
    assert seconds < 5.0  # measured ~0.5 s; generous for a shared machine


def test_an_empty_or_corrupt_exr_is_missing_and_said_to_be_damaged(tmp_path: Path) -> None:
    """A done frame's file emptied (`: > file`), overwritten with something else or truncated is
    not done: "missing", with the reason, in the text, the JSON, and the command renders it."""
    out = tmp_path / "swing"
    _render(SWING, out, "0:5")
    naming = read_job(out).naming
    (out / naming.filename(1.0)).write_bytes(b"")
    (out / naming.filename(2.0)).write_bytes(b"P6\n32 32\n255\n" + bytes(3 * 32 * 32))
    data = (out / naming.filename(3.0)).read_bytes()
    (out / naming.filename(3.0)).write_bytes(data[: len(data) // 2])
    (out / naming.filename(4.0)).unlink()
    status = job_status(out)
    assert [f.state for f in status.frames] == ["done", "missing", "missing", "missing", "missing"]
    assert [f.error for f in status.frames] == [
        None, "the file is damaged: it is empty", "the file is damaged: it is not an EXR",
        f"the file is damaged: it is {len(data) // 2} bytes, {len(data)} when it was written (truncated or "
        "overwritten)", None]
    assert not status.complete
    text = status.text()
    assert "missing (recorded as done, but the file is gone): 4" in text
    assert "missing (recorded as done, but the file is damaged: empty, truncated or not an EXR): 1-3" in text
    args = shlex.split(status.finish_command)
    assert sorted(parse_frames(args[args.index("--frames") + 1])) == [1.0, 2.0, 3.0, 4.0]
    result = CliRunner().invoke(main, ["status", str(out), "--json"])
    assert result.exit_code == 1
    assert json.loads(result.output)["frames"][1]["error"] == "the file is damaged: it is empty"


def test_lock_holder_tells_who_holds_the_folder_without_taking_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert lock_holder(out) is None and not out.exists()  # nothing created by asking
    with output_lock(out):
        holder = lock_holder(out)
        assert holder is not None and holder.pid == os.getpid()
        assert holder.text.startswith(f"render-anim (pid {os.getpid()}: ")
        assert holder.since == pytest.approx(time.time(), abs=60)
        assert lock_holder(out) == holder  # asking again: the lock was not taken from the holder
    assert lock_holder(out) is None  # released: the text left in the file is no holder


def test_a_render_starting_while_a_reader_probes_is_not_refused(tmp_path: Path) -> None:
    """lock_holder's probe is a shared lock held for an instant: a render taking the lock at that
    moment waits it out instead of stopping with "in use by another process"."""
    out = tmp_path / "out"
    out.mkdir()
    with open(out / LOCK_NAME, "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)  # a probe, caught mid-way
        timer = threading.Timer(0.05, fcntl.flock, (fh.fileno(), fcntl.LOCK_UN))
        timer.start()
        try:
            with output_lock(out):
                assert lock_holder(out) is not None
        finally:
            timer.join()


def test_status_during_a_running_render_says_so_and_offers_the_command_for_after(tmp_path: Path) -> None:
    """QA: `status` while a render runs counted its frames in progress as never rendered and
    offered the finishing command, which is refused while the render holds the folder. Now it
    says a render is running (pid, since), the command is for after it ends, exit status 1."""
    scene = _scene_copy(tmp_path)
    out = tmp_path / "run"
    _render(scene, out, "0:2")
    env = {**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "2"}  # frame 2 hangs: the render runs until killed
    proc = subprocess.Popen([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--out", str(out),
                             *TINY, "--frame-timeout", "600", "--quiet"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while (lock_holder(out) is None or read_job(out).plan() != [0.0, 1.0, 2.0, 3.0]) \
                and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.1)
        status = job_status(out)
        assert status.running is not None and status.running.pid == proc.pid
        assert not status.complete and status.counts["never"] == 2
        text = status.text()
        assert f"a render is running in this folder (pid {proc.pid}, since " in text
        assert "frames not done yet may be rendering now" in text
        assert "2 done, 0 stale, 0 failed, 0 missing, 2 not rendered yet" in text and "never" not in text
        assert "not rendered yet (in progress or waiting, in the running render): 2,3" in text
        assert not any(line.startswith("finish the job with") for line in text.splitlines())
        assert f"wait for that render to end (it may finish the job itself); if frames are still left then, " \
               f"finish the job with: {status.finish_command}" in text
        result = CliRunner().invoke(main, ["status", str(out), "--json"])
        assert result.exit_code == 1
        running = json.loads(result.output)["running"]
        assert running["pid"] == proc.pid and running["since"].endswith("Z") and str(scene) in running["holder"]
        assert CliRunner().invoke(main, ["status", str(out)]).exit_code == 1
    finally:
        proc.kill()  # SIGKILL: its workers die with it, the kernel drops the lock
        proc.wait(30)
        proc.stderr.close()
    deadline = time.monotonic() + 30
    while lock_holder(out) is not None and time.monotonic() < deadline:
        time.sleep(0.05)  # its forked workers share the lock's open file until they are gone too
    after = job_status(out)
    assert after.running is None and "a render is running" not in after.text()
    assert "\nfinish the job with: " in after.text()


def test_a_folder_whose_job_file_was_removed_is_not_said_to_predate_job_files(tmp_path: Path) -> None:
    """QA: a folder without job.json whose frames have a job's names (swing.0000.exr) was said to
    be "rendered before job files". Its names tell: its job file was removed."""
    out = tmp_path / "swing"
    _render(SWING, out, "0:2")
    (out / "job.json").unlink()
    status = job_status(out)
    assert status.record is None and [f.state for f in status.frames] == ["done", "done"]
    said = [p for p in status.problems if "no job.json" in p]
    assert len(said) == 1 and "before job files" not in said[0], said
    assert f"{out} has no job.json (it was removed: frame names such as swing.0000.exr are those of a job " \
           "with a job file)" in said[0]
    assert said[0] in status.text()


def test_the_finish_command_names_the_folder_by_its_absolute_path(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """QA: `status j7` offered `--out j7`, and `status .` `--out .`, which render somewhere else
    when run from another directory (the viewer's command is absolute). Now it is absolute, from
    wherever status ran, and runs as printed from any directory."""
    out = tmp_path / "j7"
    _render(SWING, out, "0:2")
    write_job(out, read_job(out).with_frames("0:3"))  # frame 2 joins the plan, not rendered yet
    expected = f"render-anim {SWING.resolve()} --frames 2 --out {out.resolve()}"
    monkeypatch.chdir(tmp_path)
    assert job_status(Path("j7")).finish_command == expected
    assert json.loads(CliRunner().invoke(main, ["status", "j7", "--json"]).output)["finish_command"] == expected
    monkeypatch.chdir(out)
    status = job_status(Path("."))
    assert status.finish_command == expected and f"finish the job with: {expected}" in status.text()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    _finish(expected)
    assert job_status(out).complete and not any(elsewhere.iterdir())
