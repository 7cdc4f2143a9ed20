"""The farm on a real Dask cluster (scheduler and workers as processes on loopback): the same
pixels as a local render, a killed worker costs nothing, and `--cluster local:N`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from renderfarm.farm.jobfile import frame_file  # noqa: E402
from renderfarm.farm.manifest import Manifest  # noqa: E402
from renderfarm.io.exr import read_exr  # noqa: E402

pytestmark = pytest.mark.integration

BIN = Path(sys.executable).parent
SCENE = """using 3D;
camera { perspective { eye [0,-12,3]; lookat [0,0,1]; resolution (32, 32); } background [.2,.2,.3]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
polygon ([-5,-5,0],[5,-5,0],[5,5,0],[-5,5,0]) { matte { diffuse [.3,.6,.3]; } }
move { action (0, 8) { direction ([4,0,0]); } sphere (1, [-2,0,1]) { matte { diffuse [.8,.2,.2]; } } }
"""


def write_scene(folder: Path) -> Path:
    path = folder / "roll.bsdl3"
    path.write_text(SCENE)
    return path


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=15)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=15)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    from distributed import Client

    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    procs: list[subprocess.Popen] = []
    workers: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        # Each in its own process group, so killing one takes its nanny and worker process together.
        proc = subprocess.Popen([str(BIN / "dask"), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        procs.append(proc)
        return proc

    def add_worker() -> subprocess.Popen:
        proc = start("worker", "--scheduler-file", str(sched_file), "--nthreads", "1", "--nworkers", "1",
                     "--no-dashboard")
        workers.append(proc)
        return proc

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(sched_file),
              "--no-dashboard")
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for _ in range(2):
            add_worker()
        with Client(scheduler_file=str(sched_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
            address = client.scheduler.address
        yield {"address": address, "workers": workers, "add_worker": add_worker, "scheduler_file": sched_file}
    finally:
        for proc in reversed(procs):
            _stop(proc)


def _same_pixels(a: Path, b: Path, frames: list[float]) -> None:
    for f in frames:
        image_a, header_a = read_exr(frame_file(a, f))
        image_b, header_b = read_exr(frame_file(b, f))
        assert np.array_equal(image_a, image_b), f"frame {f} differs"
        assert header_a["seed"] == header_b["seed"]


def test_scheduler_render_matches_a_local_render(tmp_path: Path, cluster: dict) -> None:
    scene = write_scene(tmp_path)
    local, remote = tmp_path / "local", tmp_path / "remote"
    r = cli(str(scene), "--frames", "0:4", "--spp", "4", "--workers", "1", "--out", str(local), "--no-movie")
    assert r.returncode == 0, r.stderr
    r = cli(str(scene), "--frames", "0:4", "--spp", "4", "--scheduler", cluster["address"], "--out", str(remote),
            "--no-movie")
    assert r.returncode == 0, r.stderr
    assert "dashboard" in r.stderr
    manifest = json.loads((remote / "manifest.json").read_text())
    assert len(manifest["frames"]) == 4 and all(f["status"] == "done" for f in manifest["frames"].values())
    _same_pixels(local, remote, [0.0, 1.0, 2.0, 3.0])
    assert not list(remote.glob(".*.tmp"))
    # Resume works the same: nothing left to do.
    r = cli(str(scene), "--frames", "0:4", "--spp", "4", "--scheduler", cluster["address"], "--out", str(remote),
            "--no-movie")
    assert r.returncode == 0 and "0 rendered, 4 skipped" in r.stdout + r.stderr


def test_the_whitted_integrator_renders_on_dask_as_it_does_locally(tmp_path: Path, cluster: dict) -> None:
    scene = write_scene(tmp_path)
    local, remote = tmp_path / "local", tmp_path / "remote"
    args = ("--frames", "0:2", "--spp", "4", "--integrator", "whitted", "--no-movie")
    r = cli(str(scene), *args, "--workers", "1", "--out", str(local))
    assert r.returncode == 0, r.stderr
    r = cli(str(scene), *args, "--scheduler", cluster["address"], "--out", str(remote))
    assert r.returncode == 0, r.stderr
    _same_pixels(local, remote, [0.0, 1.0])
    assert read_exr(frame_file(remote, 1.0))[1]["integrator"] == "whitted"


def test_a_killed_dask_worker_costs_nothing(tmp_path: Path, cluster: dict) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:24", "--spp", "256", "--resolution",
            "128x128", "--scheduler", cluster["address"], "--out", str(out), "--no-movie", "--log-json"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = cluster["workers"][0]
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "manifest.json").exists() and Manifest(out).frames:  # snapshot + journal
                break
            time.sleep(0.02)
        os.killpg(victim.pid, signal.SIGKILL)  # the nanny and its worker process, mid-run
        done_at_kill = len(Manifest(out).frames)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        victim.wait(timeout=15)
        cluster["workers"].remove(victim)
        cluster["add_worker"]()  # the next test gets two workers again
    assert proc.returncode == 0, stderr
    events = [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]
    summary = events[-1]
    assert done_at_kill < 24  # the kill happened while frames were outstanding
    assert sorted(summary["rendered"]) == [float(f) for f in range(24)] and not summary["failed"]
    assert sorted(p.name for p in out.glob("*.exr")) == sorted(frame_file(out, f).name for f in range(24))
    for f in range(24):
        read_exr(frame_file(out, f))


def test_local_cluster(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    local, dask_out = tmp_path / "local", tmp_path / "dask"
    r = cli(str(scene), "--frames", "0:4", "--spp", "4", "--workers", "1", "--out", str(local), "--no-movie")
    assert r.returncode == 0, r.stderr
    r = cli(str(scene), "--frames", "0:4", "--spp", "4", "--cluster", "local:2", "--out", str(dask_out),
            "--no-movie", "--log-json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert sorted(summary["rendered"]) == [0.0, 1.0, 2.0, 3.0]
    _same_pixels(local, dask_out, [0.0, 1.0, 2.0, 3.0])


def test_bad_cluster_option(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    r = cli(str(scene), "--frames", "0:2", "--cluster", "remote:2", "--out", str(tmp_path / "out"), "--no-movie")
    assert r.returncode == 2 and "local:N" in r.stderr


def test_a_frame_that_kills_every_worker_is_reported(tmp_path: Path) -> None:
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "2"}  # LocalCluster workers inherit it
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:4", "--spp", "2",
                        "--cluster", "local:2", "--out", str(out), "--no-movie"], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 1, r.stderr
    assert "1 frame(s) failed: 2" in r.stderr and "KilledWorker" in r.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == sorted(frame_file(out, f).name for f in (0.0, 1.0, 3.0))


def test_a_worker_with_other_versions_is_refused() -> None:
    from renderfarm.errors import RenderError
    from renderfarm.farm.dask_executor import DaskExecutor, environment_report
    from renderfarm.farm.messages import WorkerSetup

    good = environment_report("scalar_rgb")
    bad = {**good, "mitsuba": "0.0.1", "variant": None, "variant_error": "llvm_ad_rgb does not work: no libLLVM"}

    class StubClient:
        def wait_for_workers(self, n: int, timeout: float) -> None:
            pass

        def run(self, fn, *args):  # noqa: ANN001, ANN202
            return {"tcp://10.0.0.1:4000": good, "tcp://10.0.0.2:4000": bad}

    executor = DaskExecutor.__new__(DaskExecutor)
    executor.client = StubClient()
    executor.setup = WorkerSetup("x.bsdl3", "auto", "scalar_rgb", None, 1)
    with pytest.raises(RenderError) as err:
        executor._check_workers(1)
    message = str(err.value)
    assert "tcp://10.0.0.2:4000" in message and "mitsuba 0.0.1" in message and "no libLLVM" in message
    assert "10.0.0.1" not in message


def test_dask_workers_are_recycled_between_frames(tmp_path: Path) -> None:
    """--recycle-after on a Dask cluster: a worker process renders at most that many frames, then
    hands its next frame back and its nanny starts a fresh process; no frame fails or is lost,
    even with a single worker (whose finished frames have nowhere else to go)."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    r = cli(str(scene), "--frames", "0:5", "--spp", "2", "--cluster", "local:1", "--recycle-after", "2",
            "--out", str(out), "--no-movie", "--log-json")
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    assert sorted(events[-1]["rendered"]) == [0.0, 1.0, 2.0, 3.0, 4.0] and not events[-1]["failed"]
    per_pid: dict[int, int] = {}
    for e in events:
        if e["event"] == "frame":
            per_pid[e["pid"]] = per_pid.get(e["pid"], 0) + 1
    assert sorted(per_pid.values()) == [1, 2, 2], per_pid


def test_a_hung_frame_on_dask_restarts_its_worker_and_fails_after_the_retries(tmp_path: Path) -> None:
    """--frame-timeout on a Dask cluster: a task running past it has its worker restarted (a
    hung frame would hold it for ever); after --retries restarts the frame fails with the
    reason, and the other frames render."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "RENDER_ANIM_TEST_HANG_FRAME": "1"}  # LocalCluster workers inherit it
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0:3", "--spp", "2",
                        "--cluster", "local:1", "--frame-timeout", "1.5", "--retries", "1", "--out", str(out),
                        "--no-movie"], capture_output=True, text=True, timeout=240, env=env)
    assert r.returncode == 1, r.stderr
    assert "1 frame(s) failed: 1" in r.stderr
    assert "frame 1 ran for more than 1.5 s (the frame timeout) on 2 worker(s), each restarted" in r.stderr
    assert sorted(p.name for p in out.glob("*.exr")) == sorted(frame_file(out, f).name for f in (0.0, 2.0))
