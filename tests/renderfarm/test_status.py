"""`render-anim status OUT_DIR` (farm.status.job_status): a job's frames done, stale, failed,
missing or never rendered, from its folder alone, with the command that finishes the job."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from bsdl.parser import parse
from renderfarm.cli import main
from renderfarm.errors import RenderError
from renderfarm.farm.frames import parse_frames
from renderfarm.farm.job import job_fingerprints, job_for_record
from renderfarm.farm.jobfile import JobRecord, read_job, write_job
from renderfarm.farm.manifest import FrameRecord, Manifest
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
    assert result.exit_code == 0 and "is gone" in result.output and "Traceback" not in result.output


def test_a_folder_made_before_job_files_is_reported_by_its_manifest(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    shutil.copytree(BEFORE / "swing-default", out)
    (out / "frame_+000001.500000.exr").unlink()
    status = job_status(out)
    assert status.record is None and [f.frame for f in status.frames] == [0.0, 1.5, 7.25]
    assert [f.state for f in status.frames] == ["done", "missing", "done"]
    assert [f.file for f in status.frames] == ["frame_+000000.000000.exr", "frame_+000001.500000.exr",
                                               "frame_+000007.250000.exr"]
    assert any("no job.json" in p for p in status.problems)
    assert status.finish_command is not None and "--frames 1.5" in status.finish_command


def test_not_a_render_folder_is_an_error_without_a_traceback(tmp_path: Path) -> None:
    with pytest.raises(RenderError, match="not a render folder"):
        job_status(tmp_path)
    for folder in (tmp_path, tmp_path / "nowhere"):
        result = CliRunner().invoke(main, ["status", str(folder)])
        assert result.exit_code == 2 and "not a render folder" in result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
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
    exist), 500 more never rendered: the status takes well under a second or two here."""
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
        (out / naming.filename(f)).touch()
    manifest.save()
    started = time.perf_counter()
    status = job_status(out, workers=4)
    seconds = time.perf_counter() - started
    assert status.counts == {**dict.fromkeys(STATES, 0), "done": 1000, "never": 500}
    assert status.seconds_left == pytest.approx(125 * 0.5)  # 500 frames, 4 workers, 0.5 s each
    assert "--frames 1000-1499" in status.finish_command
    print(f"status of 1,500 frames (1,000 fingerprinted): {seconds * 1000:.0f} ms")
    assert seconds < 5.0  # measured ~0.5 s; generous for a shared machine
