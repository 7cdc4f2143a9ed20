"""The run loop (farm.runner) and the policies both executors share (farm.policy), with stand-in
executors: no worker processes (test_farm.py has those)."""

from __future__ import annotations

import errno
import os
import time
from concurrent.futures import Future
from pathlib import Path
from types import SimpleNamespace

from renderfarm.errors import RenderError
from renderfarm.farm.frames import frame_filename
from renderfarm.farm.local import default_workers
from renderfarm.farm.manifest import Manifest
from renderfarm.farm.policy import AUTO_TIMEOUT_FLOOR, FrameTimeout, RecyclePolicy
from renderfarm.farm.runner import run
from renderfarm.farm.worker import describe_error


def test_a_frame_error_names_an_internal_fault_by_its_place_not_a_traceback() -> None:
    def fault() -> None:
        {}["missing"]  # noqa: B018 - the internal fault under test

    try:
        fault()
    except KeyError as exc:
        text = describe_error(exc)
    assert text.startswith("KeyError: 'missing' (raised at test_runner.py:") and text.endswith("in fault)")
    assert "Traceback" not in text
    try:
        raise RenderError("the scene has no camera")
    except RenderError as exc:
        assert describe_error(exc) == "RenderError: the scene has no camera"


def test_the_default_worker_count_fills_the_cores_with_render_threads(monkeypatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5, 6, 7})
    assert default_workers() == 8
    assert default_workers(2) == 4 and default_workers(3) == 2
    assert default_workers(16) == 1  # never none


class _Immediate:
    """An executor whose frames finish as they are submitted (for run's own logic)."""

    def submit(self, task: SimpleNamespace) -> Future:
        fut: Future = Future()
        fut.set_result({"file": frame_filename(task.frame), "seed": 1, "seconds": 0.0})
        return fut

    def in_progress(self) -> list[float]:
        return []


def test_the_first_frames_render_while_later_ones_are_still_checked(tmp_path: Path) -> None:
    """run checks frames against the manifest in slices: with slow fingerprints (a long
    animation), frames are handed out and recorded before the last ones are fingerprinted, and
    the plan (how many were current) follows once all are checked."""
    frames = [float(i) for i in range(400)]

    class SlowFingerprints(dict):
        def __getitem__(self, frame: float) -> str:
            time.sleep(0.001)  # ~0.4 s for all: several scan slices
            return "fp"

    events: list[str] = []
    report = run(frames, SlowFingerprints(), Manifest(tmp_path), _Immediate(), lambda f: SimpleNamespace(frame=f),
                      on_event=lambda kind, data: events.append(kind))
    assert sorted(report.rendered) == frames and events.count("frame") == 400
    assert events.index("frame") < events.index("plan") < len(events) - 1  # recorded while checking
    assert len(Manifest(tmp_path).frames) == 400


def test_a_manifest_that_cannot_be_written_stops_the_run(tmp_path: Path) -> None:
    """The journal append failing (a full disk) stops the run with the reason instead of
    raising out of run; the frames recorded before it are kept."""
    class FullAfterFive(Manifest):
        def record(self, rec) -> None:  # noqa: ANN001
            if len(self.frames) >= 5:
                raise OSError(errno.ENOSPC, "No space left on device")
            super().record(rec)

        def close(self) -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

    frames = [float(i) for i in range(20)]
    report = run(frames, {f: "fp" for f in frames}, FullAfterFive(tmp_path), _Immediate(),
                      lambda f: SimpleNamespace(frame=f))
    assert report.stopped.startswith(f"cannot record frames in {tmp_path}: [Errno 28]")
    assert len(Manifest(tmp_path).frames) == 5 and report.rendered[:5] == frames[:5]


def test_the_automatic_frame_timeout_follows_the_frame_times() -> None:
    auto = FrameTimeout()
    assert auto.limit() is None  # nothing known before 3 frames: the first ones compile
    for seconds in (0.2, 0.3, 0.25):
        auto.finished(seconds)
    assert auto.limit() == AUTO_TIMEOUT_FLOOR  # short frames: the floor
    for _ in range(10):
        auto.finished(100.0)
    assert auto.limit() == 2000.0  # 20x the median
    assert FrameTimeout(5.0).limit() == 5.0 and FrameTimeout(0.0).limit() is None


def test_recycling_is_due_after_the_frame_count_or_the_memory_growth() -> None:
    policy = RecyclePolicy(after_frames=3, growth_bytes=100)
    assert not policy.due(2, rss=150, rss_at_setup=100)
    assert policy.due(3, rss=150, rss_at_setup=100)  # the frame count
    assert policy.due(0, rss=201, rss_at_setup=100)  # grown by more than 100 bytes
    assert not policy.due(0, rss=200, rss_at_setup=100)
    assert not policy.due(0, rss=10**9, rss_at_setup=0)  # no memory reading (no /proc): never by growth
    never = RecyclePolicy(0, 0)
    assert not never.due(10**6, rss=10**12, rss_at_setup=1)


def test_a_frame_error_in_a_stand_in_executor_is_reported_not_raised(tmp_path: Path) -> None:
    """A Future failing with anything but WorkerDied fails its frame (no retry) and is recorded."""
    from renderfarm.farm.executor import FrameFailed

    class Failing(_Immediate):
        def submit(self, task: SimpleNamespace) -> Future:
            if task.frame != 1.0:
                return super().submit(task)
            fut: Future = Future()
            fut.set_exception(FrameFailed(f"frame {task.frame:g} is broken"))
            return fut

    report = run([0.0, 1.0, 2.0], {f: "fp" for f in (0.0, 1.0, 2.0)}, Manifest(tmp_path), Failing(),
                 lambda f: SimpleNamespace(frame=f), retries=3)
    assert report.rendered == [0.0, 2.0] and report.failed == {1.0: "frame 1 is broken"} and report.retried == 0
    assert Manifest(tmp_path).frames[frame_filename(1.0)].status == "failed"
