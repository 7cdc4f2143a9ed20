"""The farm with real worker processes: EXR sequence, manifest, resume, stale frames, crashes
(every test here starts processes: `integration`; test_runner.py has the run loop's own logic)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bsdl.parser import parse
from renderfarm.farm.frames import frame_filename
from renderfarm.farm.jobfile import read_job
from renderfarm.farm.local import LocalExecutor
from renderfarm.farm.manifest import Manifest
from renderfarm.farm.messages import FrameTask, WorkerSetup
from renderfarm.farm.runner import FarmReport, frame_fingerprints, run
from renderfarm.io.exr import read_exr
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

pytestmark = pytest.mark.integration

SCENE = """using 3D;
camera { perspective { eye [0,-12,3]; lookat [0,0,1]; resolution (32, 32); } background [.2,.2,.3]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
polygon ([-5,-5,0],[5,-5,0],[5,5,0],[-5,5,0]) { matte { diffuse [.3,.6,.3]; } }
move { action (0, 8) { direction ([DX,0,0]); } sphere (1, [-2,0,1]) { matte { diffuse [.8,.2,.2]; } } }
"""


def write_scene(folder: Path, dx: str = "4") -> Path:
    path = folder / "roll.bsdl3"
    path.write_text(SCENE.replace("DX", dx))
    return path


def frame_file(out: Path, frame: float) -> str:
    """The file name frame `frame` has in the folder `out`: its job file's naming, the legacy one
    in a folder runner.run rendered into without a job."""
    record = read_job(out)
    return frame_filename(frame) if record is None else record.naming.filename(frame)


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_render_sequence_manifest_and_resume(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    r = cli(str(scene), "--frames", "0:4:0.5", "--spp", "4", "--workers", "2", "--out", str(out), "--no-movie")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.glob("*.exr"))
    assert names == sorted(frame_file(out, k * 0.5) for k in range(8))
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["frames"]) == 8 and all(f["status"] == "done" for f in manifest["frames"].values())
    image, header = read_exr(out / frame_file(out, 1.5))
    assert image.shape == (32, 32, 4) and header["frame"] == 1.5 and header["spp"] == 4
    # Second run: nothing to do.
    r = cli(str(scene), "--frames", "0:4:0.5", "--spp", "4", "--out", str(out), "--no-movie")
    assert r.returncode == 0 and "0 rendered, 8 skipped" in r.stdout + r.stderr
    # Changed settings would mix two in one sequence: refused; --force makes every frame stale.
    r = cli(str(scene), "--frames", "0:4:0.5", "--spp", "2", "--out", str(out), "--no-movie")
    assert r.returncode == 2 and "--spp: the job has 4, this run asks for 2" in r.stderr
    r = cli(str(scene), "--frames", "0:4:0.5", "--spp", "2", "--out", str(out), "--no-movie", "--force")
    assert "8 rendered, 0 skipped" in r.stdout + r.stderr


def test_changed_scene_rerenders_only_stale_frames(tmp_path: Path) -> None:
    scene = write_scene(tmp_path, "4")
    out = tmp_path / "out"
    assert cli(str(scene), "--frames", "0:3", "--spp", "2", "--out", str(out), "--no-movie").returncode == 0
    write_scene(tmp_path, "6")  # the move changes every frame but 0 (its ticks are 0 there)
    r = cli(str(scene), "--frames", "0:3", "--spp", "2", "--out", str(out), "--no-movie", "--log-json")
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    summary = events[-1]
    assert summary["skipped"] == [0.0] and sorted(summary["rendered"]) == [1.0, 2.0]


def test_rerendering_a_range_gives_the_same_pixels(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    assert cli(str(scene), "--frames", "0:4", "--spp", "4", "--out", str(out), "--no-movie").returncode == 0
    before = {f: read_exr(out / frame_file(out, f))[0] for f in (1.0, 2.0)}
    r = cli(str(scene), "--frames", "1:3", "--spp", "4", "--out", str(out), "--no-movie", "--force")
    assert r.returncode == 0 and "2 rendered" in r.stdout + r.stderr
    for f, image in before.items():
        assert np.array_equal(read_exr(out / frame_file(out, f))[0], image)


def test_interrupted_run_resumes_with_the_missing_frames(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:40", "--spp", "16", "--resolution",
            "96x96", "--workers", "1", "--out", str(out), "--no-movie", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # frames are recorded in the journal as they finish
        if (out / "manifest.json").exists() and len(Manifest(out).frames) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    finished = {name for name, rec in json.loads((out / "manifest.json").read_text())["frames"].items()
                if rec["status"] == "done"}
    assert 2 <= len(finished) < 40
    assert not list(out.glob(".*.tmp"))  # no half-written frame is left behind
    for name in finished:
        read_exr(out / name)  # every recorded frame is complete
    r = cli(str(scene), "--frames", "0:40", "--spp", "16", "--resolution", "96x96", "--out", str(out),
            "--no-movie", "--log-json")
    summary = json.loads(r.stdout.splitlines()[-1])
    assert len(summary["skipped"]) == len(finished)
    assert len(summary["rendered"]) == 40 - len(finished)


def run_in_process(tmp_path: Path, frames: list[float], settings: RenderSettings, workers: int,
                   watch=None, **executor_options) -> tuple[FarmReport, Path]:  # noqa: ANN001
    """run over a LocalExecutor of real worker processes, from this process; `watch(executor)`
    returns the event callback (it may inspect or kill the executor's workers)."""
    scene_path = write_scene(tmp_path)
    scene = parse(scene_path)
    out = tmp_path / "out"
    choice = backend.choose("auto")
    setup = WorkerSetup(str(scene_path), "auto", choice.variant, choice.llvm_path, 1, scene=scene)
    executor = LocalExecutor(setup, workers, **executor_options)
    try:
        fps = frame_fingerprints(scene, frames, settings, choice.variant, 0, {})
        report = run(frames, fps, Manifest(out), executor, lambda f: FrameTask(f, str(out), settings, 1, 0.5, 0),
                          on_event=watch(executor) if watch else None)
    finally:
        executor.shutdown()
    return report, out


def test_a_killed_worker_costs_only_its_frame(tmp_path: Path) -> None:
    """SIGKILL the worker in the middle of a frame: that frame is retried on a fresh worker and
    the run completes."""
    frames = [float(f) for f in range(6)]
    killed: list[int] = []

    def watch(executor: LocalExecutor):  # noqa: ANN202
        def on_event(kind: str, data: dict) -> None:
            if kind == "tick" and not killed:
                with executor.lock:
                    busy = [w for w in executor.workers if w.tasks]
                if busy:
                    killed.append(busy[0].process.pid)
                    os.kill(busy[0].process.pid, signal.SIGKILL)
        return on_event

    report, out = run_in_process(tmp_path, frames, RenderSettings(spp=64, resolution=(64, 64)), 2, watch)
    assert killed and report.retried >= 1
    assert not report.failed and sorted(report.rendered) == frames
    assert all((out / frame_file(out, f)).exists() for f in frames)


def test_a_dead_worker_hands_back_its_prefetched_frames(tmp_path: Path) -> None:
    """One worker holds the frame it renders plus a prefetched one; killing it charges only the
    first (one retry), the prefetched frame is rendered by the replacement without a retry."""
    frames = [float(f) for f in range(4)]
    held: list[list[float]] = []

    def watch(executor: LocalExecutor):  # noqa: ANN202
        def on_event(kind: str, data: dict) -> None:
            if kind == "tick" and not held:
                with executor.lock:
                    busy = [w for w in executor.workers if len(w.tasks) == 2]
                    if busy:
                        held.append([t.frame for t, _ in busy[0].tasks])
                        os.kill(busy[0].process.pid, signal.SIGKILL)
        return on_event

    report, _ = run_in_process(tmp_path, frames, RenderSettings(spp=64, resolution=(64, 64)), 1, watch, prefetch=1)
    assert held and len(held[0]) == 2
    assert report.retried == 1 and not report.failed and sorted(report.rendered) == frames


def test_workers_are_recycled_after_their_frame_count(tmp_path: Path) -> None:
    """--recycle-after 2 with one worker slot: five frames need three worker processes, none of
    which renders more than two (prefetching does not push a worker past its count)."""
    assert sorted(_frames_per_worker(tmp_path, 5, recycle_after=2)) == [1, 2, 2]


def _frames_per_worker(tmp_path: Path, count: int, **executor_options) -> list[int]:  # noqa: ANN003
    """Render `count` tiny frames through one worker slot; how many each worker process rendered."""
    frames = [float(f) for f in range(count)]
    pids: list[int] = []
    report, _ = run_in_process(tmp_path, frames, RenderSettings(spp=4, resolution=(16, 16)), 1,
                               lambda executor: lambda kind, data: pids.append(data["pid"]) if kind == "frame" else None,
                               **executor_options)
    assert sorted(report.rendered) == frames
    return [pids.count(p) for p in set(pids)]


def test_a_frame_that_always_kills_its_worker_is_reported(tmp_path: Path, monkeypatch) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    # The worker process reads this and dies with SIGKILL when it meets frame 2 (a stand-in for a
    # frame that crashes Mitsuba every time).
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "2"}
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--spp", "2",
                        "--out", str(out), "--no-movie", "--retries", "1"], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 1
    assert "1 frame(s) failed: 2" in r.stderr
    assert f"--frames 2 --out {out}" in r.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == sorted(frame_file(out, f) for f in (0.0, 1.0, 3.0))


def test_bad_scene_fails_before_any_worker_starts(tmp_path: Path) -> None:
    bad = tmp_path / "bad.bsdl3"
    bad.write_text("using 3D;\nsphere (1, [0,0,0]) {\n")
    r = cli(str(bad), "--frames", "0:2", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "syntax error" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_scene_without_a_camera_fails_before_any_worker_starts(tmp_path: Path) -> None:
    """No camera that is on: one error from the main process (was: every frame failing in the
    workers with the same message)."""
    scene = tmp_path / "nocam.bsdl3"
    scene.write_text("using 3D;\npointLight (1, [1,1,1]) { position [5,-10,10]; }\nsphere (1, [0,0,0]) { matte { diffuse [1,1,1]; } }\n")
    r = cli(str(scene), "--frames", "0:3", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == f"error: {scene}: the scene has no camera that is on (the original: 'camera declaration missing')"
    assert not (tmp_path / "out").exists()


def probe_movie(path: Path) -> tuple[int, int, int, float]:
    """(frames, width, height, duration in s) of a movie, decoded with the bundled ffmpeg."""
    import re

    from renderfarm.io.movie import ffmpeg_exe

    info = subprocess.run([ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr
    size = re.search(r"Video: .*?, (\d+)x(\d+)", info)
    d = re.search(r"Duration: (\d+):(\d+):([\d.]+)", info)
    width, height = int(size[1]), int(size[2])
    raw = subprocess.run([ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-i", str(path), "-f", "rawvideo",
                          "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    return len(raw) // (width * height * 3), width, height, int(d[1]) * 3600 + int(d[2]) * 60 + float(d[3])


def test_corpus_animation_end_to_end_with_movie(tmp_path: Path) -> None:
    """The everyday command on a corpus animation: EXRs, manifest, and an H.264 movie of the right
    length; then a partial re-render re-assembles the movie from all frames on disk."""
    corpus = Path(__file__).resolve().parents[3] / "shared" / "corpus" / "animation" / "windmill.bsdl3"
    if not corpus.exists():
        pytest.skip("corpus not available")
    out = tmp_path / "windmill"
    r = cli(str(corpus), "--frames", "0:6:0.5", "--resolution", "48x32", "--spp", "4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    movie = tmp_path / "windmill.mp4"
    frames, width, height, duration = probe_movie(movie)
    assert (frames, width, height) == (12, 48, 32)
    assert duration == pytest.approx(0.5, abs=0.05)
    before = movie.stat().st_mtime_ns
    r = cli(str(corpus), "--frames", "2:3:0.5", "--resolution", "48x32", "--spp", "4", "--out", str(out), "--force")
    assert r.returncode == 0 and "2 rendered" in r.stdout + r.stderr
    assert probe_movie(movie)[0] == 12 and movie.stat().st_mtime_ns != before


def test_a_fallback_material_is_warned_once_per_run(tmp_path: Path) -> None:
    """Objects whose material renders only approximately (a shader program that is missing) are
    said on stderr once per run, not per frame and not silently."""
    scene = tmp_path / "shaded.bsdl3"
    scene.write_text(SCENE.replace("matte { diffuse [.8,.2,.2]; }", 'shader "marble.bsl";'))
    r = cli(str(scene), "--frames", "0:3", "--spp", "1", "--resolution", "16x16", "--out", str(tmp_path / "out"),
            "--no-movie", "--quiet", "--no-denoise")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("shader program 'marble.bsl' not found") == 1 and "Traceback" not in r.stderr


def test_workers_are_recycled_after_memory_growth(tmp_path: Path) -> None:
    """--recycle-growth: a worker whose RSS grew past the limit since its start-up takes no new
    frame and is replaced; with a 1-byte limit every worker renders at most the frame it had
    prefetched besides its first."""
    per_worker = _frames_per_worker(tmp_path, 4, recycle_growth=1)
    assert len(per_worker) >= 2 and max(per_worker) <= 2


def test_a_second_render_into_a_busy_folder_stops_at_once(tmp_path: Path) -> None:
    """While a render holds the output folder, another one into it (which would delete the
    first one's partial frames and fold a stale manifest over its records) fails with the
    holder's pid and touches nothing; once the holder is gone, even killed, the folder is free."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from renderfarm.farm.folderlock import output_lock\n"
        f"with output_lock(Path({str(out)!r})):\n    print('held', flush=True); time.sleep(120)")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        (out / ".frame_+000000.000000.exr.tmp").write_bytes(b"the holder's frame, half written")
        r = cli(str(scene), "--frames", "0:2", "--spp", "2", "--out", str(out), "--no-movie")
        assert r.returncode == 2 and f"in use by render-anim (pid {holder.pid}" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
        assert sorted(p.name for p in out.iterdir()) == [".frame_+000000.000000.exr.tmp", ".render-anim.lock"]
    finally:
        holder.kill()  # SIGKILL: the kernel drops its lock
        holder.wait()
    r = cli(str(scene), "--frames", "0:2", "--spp", "2", "--out", str(out), "--no-movie")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == [frame_file(out, 0.0), frame_file(out, 1.0)]


def test_killing_the_main_process_takes_its_workers_along(tmp_path: Path) -> None:
    """SIGKILL the main process while its workers render long frames: they die with it at once
    (instead of rendering the frames they hold for nobody), and a re-run renders everything."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:2", "--spp", "4096", "--resolution",
            "96x96", "--workers", "2", "--out", str(out), "--no-movie", "--quiet"]  # frames of several seconds
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline:
            workers = _children(proc.pid)
            time.sleep(0.05)
        time.sleep(1.0)  # both are set up and rendering
    finally:
        proc.kill()
        proc.wait()
    assert len(workers) == 2
    deadline = time.monotonic() + 2.0
    while workers and time.monotonic() < deadline:
        workers = {p for p in workers if _proc_state(p) not in ("gone", "Z")}
        time.sleep(0.05)
    assert not workers, f"workers {workers} outlived their main process"
    r = cli(str(scene), "--frames", "0:2", "--spp", "4", "--resolution", "96x96", "--out", str(out), "--no-movie",
            "--force")  # other settings than the killed job's
    assert r.returncode == 0, r.stderr
    assert not list(out.glob(".*.tmp")) and len(list(out.glob("*.exr"))) == 2


def _children(pid: int) -> set[int]:
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def _proc_group(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[2])


def _proc_state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "gone"


def test_a_full_disk_stops_the_run_and_a_rerun_resumes(tmp_path: Path) -> None:
    """A frame that cannot be written because the disk is full (ENOSPC; the test hook fails
    frames from 3 on) stops the run instead of failing every later frame: exit 1, the reason,
    the finished frames kept, no movie attempted; once there is room the same command resumes."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = (str(scene), "--frames", "0:40", "--spp", "2", "--workers", "1", "--out", str(out), "--log-json")
    env = {**os.environ, "RENDER_ANIM_TEST_DISK_FULL_FROM": "3"}
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True, timeout=300,
                       env=env)
    assert r.returncode == 1, r.stderr
    assert "the run stopped: OSError: [Errno 28] No space left on device" in r.stderr and "Traceback" not in r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert sorted(summary["rendered"]) == [0.0, 1.0, 2.0] and summary["movie"] is None
    assert 1 <= len(summary["failed"]) <= 2 and len(summary["failed"]) + len(summary["not_rendered"]) == 37
    assert not (tmp_path / "out.mp4").exists()
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert len(summary["skipped"]) == 3 and len(summary["rendered"]) == 37 and summary["movie"]


def test_an_output_folder_that_cannot_be_made_is_an_error_not_a_traceback(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    (tmp_path / "file").write_text("not a folder")
    r = cli(str(scene), "--frames", "0", "--spp", "2", "--out", str(tmp_path / "file" / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith(f"error: {tmp_path / 'file' / 'out'}: Not a directory"), r.stderr


def test_a_hung_frame_is_killed_after_the_frame_timeout_and_retried(tmp_path: Path) -> None:
    """A frame that hangs (the test hook sleeps an hour at frame 2) does not stall the run: past
    --frame-timeout its worker is killed, the frame retried on a fresh worker, then reported;
    the other frames render."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "2"}
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--spp", "2",
                        "--workers", "2", "--frame-timeout", "1.5", "--retries", "1", "--out", str(out), "--no-movie"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 1, r.stderr
    assert "1 frame(s) failed: 2" in r.stderr
    assert "frame 2 ran for more than 1.5 s (the frame timeout); its worker" in r.stderr and "retrying" in r.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == sorted(frame_file(out, f) for f in (0.0, 1.0, 3.0))
    assert time.monotonic() - started < 60


def test_an_interrupt_during_long_frames_ends_the_run_at_once(tmp_path: Path) -> None:
    """SIGINT to the main process alone (as a job scheduler sends it) while both workers render
    frames of several seconds: the run ends within a few seconds (the frames in flight are
    abandoned, not waited for), with the resume hint and no traceback."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--spp", "4096", "--resolution",
            "96x96", "--workers", "2", "--out", str(out), "--no-movie", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # both are set up and rendering
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and took < 5.0, (took, err)
    assert "renders what is left" in err and "Traceback" not in err


def test_ctrl_c_in_a_terminal_reaches_only_the_main_process(tmp_path: Path) -> None:
    """A terminal's Ctrl-C signals the whole foreground process group. The workers sit in their
    own group: no worker traceback, no Mitsuba "winding down" (which would cut a frame short
    and return it as finished), and the run ends at once with the resume hint."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--spp", "4096", "--resolution",
            "96x96", "--workers", "2", "--out", str(out), "--no-movie", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # both are set up and rendering
        groups = {_proc_group(p) for p in _children(proc.pid)}
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal does
        err, _ = proc.communicate(timeout=60)  # Mitsuba logs to standard output
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert len(groups) == 2 and proc.pid not in groups  # each worker leads a group of its own
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "winding down" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().endswith("renders what is left")


def test_another_scene_into_a_used_folder_is_refused_unless_forced(tmp_path: Path) -> None:
    """Frames of two scenes in one folder would make one movie: a render into a folder whose
    manifest names another scene stops (nothing touched); with --force the job renders its whole
    plan (0-3 and the frames asked) from the new scene, and only the new scene's frames count."""
    first = write_scene(tmp_path)
    (tmp_path / "b").mkdir()
    second = write_scene(tmp_path / "b", dx="-4")  # same file name, another folder
    out = tmp_path / "out"
    assert cli(str(first), "--frames", "0:4", "--spp", "2", "--out", str(out), "--no-movie").returncode == 0
    before = (out / "manifest.json").read_text()
    r = cli(str(second), "--frames", "0:2", "--spp", "2", "--out", str(out), "--no-movie")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"holds frames rendered from {first.resolve()}, not {second.resolve()}" in r.stderr
    assert (out / "manifest.json").read_text() == before
    r = cli(str(second), "--frames", "0:2", "--spp", "2", "--out", str(out), "--force", "--log-json")
    assert r.returncode == 0, r.stderr
    manifest = Manifest(out)
    assert manifest.recorded_scene == str(second.resolve())
    assert sorted(f for f, _ in manifest.done_frames()) == [0.0, 1.0, 2.0, 3.0]
    summary = json.loads(r.stdout.splitlines()[-1])
    assert sorted(summary["rendered"]) == [0.0, 1.0, 2.0, 3.0] and summary["movie"]  # every frame from the new scene


# --- a really full disk (bug: OpenEXR's RuntimeError was not recognised as one) -----------------

@pytest.fixture
def small_disk(tmp_path: Path):  # noqa: ANN201 - a generator fixture
    """A 300 KiB tmpfs mounted at tmp_path/"disk" (a real file system that fills up), unmounted
    afterwards; the test is skipped where mounting one is not permitted (not root, a container
    without CAP_SYS_ADMIN)."""
    import shutil

    folder = tmp_path / "disk"
    folder.mkdir()
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("mounting a small tmpfs (a disk that fills up) needs root and mount(8)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(folder)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"mounting a small tmpfs is not permitted here: {r.stderr.strip()}")
    try:
        yield folder
    finally:
        if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)  # busy: detach it anyway


def test_an_exr_that_does_not_fit_on_the_disk_is_an_enospc_os_error(small_disk: Path) -> None:
    """OpenEXR says RuntimeError('Failed to write pixel data ... No space left on device.');
    write_exr raises it as OSError ENOSPC naming the frame, which stops the run, worded without
    the 'raised at' of an internal fault, and leaves no partial file."""
    from renderfarm.farm.worker import describe_error, stops_the_run
    from renderfarm.io.exr import write_exr

    noise = np.random.default_rng(1).random((256, 256, 4), dtype=np.float32)  # ~1 MiB: cannot compress to 300k
    with pytest.raises(OSError) as info:
        write_exr(small_disk / "big.exr", noise, {})
    err = info.value
    assert err.errno == 28 and err.filename == str(small_disk / "big.exr")
    assert isinstance(err.__cause__, RuntimeError) and "No space left on device" in str(err.__cause__)
    assert stops_the_run(err)
    assert describe_error(err) == f"OSError: [Errno 28] No space left on device: '{small_disk / 'big.exr'}'"
    assert list(small_disk.iterdir()) == []


@pytest.mark.parametrize(("message", "free", "read_only", "code"), [
    ('Cannot open image file "x". Read-only file system.', 10, False, 30),
    ('Failed to write pixel data to image file "x". Disk quota exceeded.', 10, False, 122),
    ('Failed to write pixel data to image file "x".', 0, False, 28),  # no words: the folder's free blocks
    ('Failed to write pixel data to image file "x".', 10, True, 30),  # no words: the folder's read-only flag
    ('Failed to write pixel data to image file "x".', 10, False, None),  # not the disk: as it was raised
])
def test_the_exr_writers_disk_errors_are_recognised(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, message: str,
                                                    free: int, read_only: bool, code: int | None) -> None:
    """The forms of OpenEXR's RuntimeError a full, read-only or over-quota disk gives (a fake
    writer raises them; statvfs is faked where the message does not say)."""
    import OpenEXR

    from renderfarm.farm.worker import stops_the_run
    from renderfarm.io import exr

    class FailingFile:
        def __init__(self, *args: object) -> None:
            pass

        def __enter__(self) -> FailingFile:
            return self

        def __exit__(self, *args: object) -> None:
            pass

        def write(self, path: str) -> None:
            raise RuntimeError(message)

    real = os.statvfs(tmp_path)
    fake = os.statvfs_result((*real[:4], free, real[5], real[6], free, real[8] | (os.ST_RDONLY if read_only else 0),
                              real[9]))
    monkeypatch.setattr(OpenEXR, "File", FailingFile)
    monkeypatch.setattr(exr.os, "statvfs", lambda folder: fake)
    with pytest.raises((OSError, RuntimeError)) as info:
        exr.write_exr(tmp_path / "f.exr", np.zeros((2, 2, 4), np.float32), {})
    if code is None:
        assert type(info.value) is RuntimeError and not stops_the_run(info.value)
    else:
        assert isinstance(info.value, OSError) and info.value.errno == code and stops_the_run(info.value)
    assert list(tmp_path.iterdir()) == []  # the temporary file removed


def test_a_really_full_disk_stops_the_run_and_a_rerun_resumes_once_there_is_room(tmp_path: Path,
                                                                                  small_disk: Path) -> None:
    """QA's case without the test hook: frames into a 300k tmpfs fill it; the run stops at the
    first frame that does not fit (not 27 failures one after another), with the reason and no
    traceback; grown, the same command renders only the rest."""
    scene = write_scene(tmp_path)
    out = small_disk / "out"
    args = (str(scene), "--frames", "0:40", "--spp", "2", "--resolution", "48x48", "--workers", "1", "--out",
            str(out), "--no-movie", "--log-json")
    r = cli(*args)
    assert r.returncode == 1, r.stderr
    assert "the run stopped: OSError: [Errno 28] No space left on device" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "raised at" not in r.stderr, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    rendered = sorted(summary["rendered"])
    assert rendered and 1 <= len(summary["failed"]) <= 2, summary
    assert len(rendered) + len(summary["failed"]) + len(summary["not_rendered"]) == 40
    assert subprocess.run(["mount", "-o", "remount,size=32m", str(small_disk)]).returncode == 0
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert sorted(summary["skipped"]) == rendered and len(summary["rendered"]) == 40 - len(rendered)
