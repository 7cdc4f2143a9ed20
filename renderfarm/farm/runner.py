"""The run loop: the frames of a job that are missing or stale go to an executor, and each
finished frame is recorded in the manifest as soon as it is written."""

from __future__ import annotations

import dataclasses
import queue
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from renderfarm.frame.render import frame_settings
from renderfarm.scene.translate import RenderSettings

from .executor import Executor, WorkerDied
from .manifest import FrameRecord, Manifest, fingerprint
from .messages import FrameTask
from .naming import LEGACY_NAMING, FrameNaming

SCAN_SLICE = 0.05  # seconds of checking frames against the manifest between recording finished ones


@dataclass(slots=True)
class FarmReport:
    rendered: list[float] = field(default_factory=list)
    skipped: list[float] = field(default_factory=list)
    failed: dict[float, str] = field(default_factory=dict)
    retried: int = 0
    seconds: float = 0.0
    render_seconds: float = 0.0
    stopped: str | None = None  # why the run stopped before its end (the output disk is full)
    not_rendered: list[float] = field(default_factory=list)  # frames a stopped run left out


def run(frames: list[float], fingerprints: Mapping[float, str], manifest: Manifest, executor: Executor,
        make_task: Callable[[float], FrameTask], *, force: bool = False, retries: int = 2,
        on_event: Callable[[str, dict], None] | None = None, naming: FrameNaming = LEGACY_NAMING) -> FarmReport:
    """Render the frames that are missing or stale (or all with `force`) through `executor`,
    recording each finished frame in the manifest as soon as it is written. A frame whose worker
    dies is retried on a fresh worker up to `retries` times, then reported as failed. An error
    that every later frame would meet too (the output disk is full or read-only: in a frame, or
    when recording one) stops the run (report.stopped, report.not_rendered).

    The frames are checked against the manifest in slices of SCAN_SLICE seconds between which
    finished frames are recorded: the first stale frames render while later ones are still
    fingerprinted. The "plan" event (how many are current) comes when all are checked.

    `naming` names the frame files (the output folder's, as its job file records it): the
    manifest's keys and each task's `filename`, filled in here where make_task leaves it empty."""
    report = FarmReport()
    started = time.perf_counter()
    emit = on_event or (lambda kind, data: None)
    unchecked = iter(frames)
    scanning, todo = True, 0
    attempts: dict[float, int] = {}
    pending: dict[Future, float] = {}
    # Finished futures arrive here from their done callbacks: waiting costs nothing per pending
    # frame (concurrent.futures.wait re-arms a waiter on every pending future, 9 ms at 10,000).
    finished: queue.SimpleQueue[Future] = queue.SimpleQueue()

    def submit(f: float) -> None:
        task = make_task(f)
        if isinstance(task, FrameTask):  # (tests' stand-in tasks pass as they are)
            name = naming.filename(f)
            if not task.filename:
                task = dataclasses.replace(task, filename=name)
            elif task.filename != name:  # the manifest would record a file the worker never writes
                raise ValueError(f"frame {f}: the task names {task.filename!r}, the naming {name!r}")
        fut = executor.submit(task)
        pending[fut] = f
        fut.add_done_callback(finished.put)

    def stop(reason: str) -> None:
        """End the run early: nothing more is handed out, queued frames are cancelled (those being
        rendered end with the executor's shutdown)."""
        nonlocal scanning
        if report.stopped is None:
            report.stopped, scanning = reason, False
            for other in pending:
                other.cancel()

    def record(rec: FrameRecord) -> None:
        try:
            manifest.record(rec)
        except OSError as err:  # a full or read-only disk: every later frame would fail here too
            stop(f"cannot record frames in {manifest.folder}: {err}")

    def scan_slice() -> bool:
        """Check frames for SCAN_SLICE seconds, submitting the stale ones; False when all are."""
        nonlocal todo
        until = time.perf_counter() + SCAN_SLICE
        for f in unchecked:
            if not force and manifest.is_current(naming.filename(f), fingerprints[f]):
                report.skipped.append(f)
            else:
                todo += 1
                submit(f)
            if time.perf_counter() > until:
                return True
        emit("plan", {"total": len(frames), "todo": todo, "skipped": len(report.skipped)})
        return False

    try:
        while scanning or pending:
            if scanning:
                scanning = scan_slice()
                if not (scanning or pending):
                    break  # the last frames were current or finished at once: nothing to wait for
            try:  # wakes as soon as a frame finishes; otherwise ticks the progress display
                done_now = [finished.get(timeout=0.05) if not scanning else finished.get_nowait()]
            except queue.Empty:
                if not scanning:
                    emit("tick", {"in_progress": executor.in_progress()})
                continue
            while not finished.empty():
                done_now.append(finished.get_nowait())
            for fut in done_now:
                f = pending.pop(fut)
                exc = fut.exception()
                if exc is None:
                    r = fut.result()
                    try:
                        size = (manifest.folder / r["file"]).stat().st_size  # what `intact` checks later
                    except OSError:
                        size = None
                    record(FrameRecord(f, r["file"], fingerprints[f], r["seed"], r["seconds"], "done",
                                       spp=r.get("spp"), time_limit=r.get("time_limit"), bytes=size))
                    report.rendered.append(f)
                    report.render_seconds += r["seconds"]
                    emit("frame", {"frame": f, **r})
                elif isinstance(exc, WorkerDied) and attempts.get(f, 0) < retries:
                    attempts[f] = attempts.get(f, 0) + 1
                    report.retried += 1
                    emit("retry", {"frame": f, "error": str(exc), "attempt": attempts[f]})
                    submit(f)
                else:
                    report.failed[f] = str(exc)
                    record(FrameRecord(f, naming.filename(f), fingerprints[f], 0, 0.0, "failed", str(exc)))
                    emit("failed", {"frame": f, "error": str(exc)})
                    if getattr(exc, "stops_run", False):
                        stop(str(exc))
            if report.stopped is not None:
                report.not_rendered = sorted({*pending.values(), *unchecked})  # or checked
                break
    finally:
        try:
            manifest.close()  # the journal folded into manifest.json, also after Ctrl-C
        except OSError as err:  # the journal keeps every record; the next run replays it
            report.stopped = report.stopped or f"cannot write {manifest.path}: {err}"
        report.seconds = time.perf_counter() - started
    return report


def cleanup_partial_files(folder: Path) -> int:
    """Remove temporary frame files a killed run left behind (finished frames are never temporary):
    io.atomic's `.<stem>.XXXXXXXX.exr.tmp`, whatever the folder's naming."""
    count = 0
    for tmp in Path(folder).glob(".*.exr.tmp"):
        try:
            tmp.unlink()
            count += 1
        except OSError:
            pass
    return count


class FrameFingerprints(Mapping):
    """Each frame's fingerprint, computed when first asked for (then kept): its posed-scene hash
    (cheap with the pose plan), the settings it renders with (frame.render.frame_settings: its seed,
    the variant's BSDFs) and what else the run fixes (`run`: variant, motion blur, versions).
    Lazy, so that runner.run hands out the first frames before the last ones are posed (a long
    animation's 43,200 frames take 15 s to fingerprint)."""

    def __init__(self, scene, frames: list[float], settings: RenderSettings, variant: str,  # noqa: ANN001
                 base_seed: int, run: dict[str, Any], pose_cache: dict | None = None) -> None:
        self.scene, self.frames, self.settings = scene, frames, settings
        self.variant, self.base_seed, self.run = variant, base_seed, run
        self._known: dict[float, str] = {}
        self._pose_cache = {} if pose_cache is None else pose_cache  # shareable with the caller's poses

    def __getitem__(self, frame: float) -> str:
        fp = self._known.get(frame)
        if fp is None:
            from bsdl.pose import pose

            posed = pose(self.scene, frame, compat=self.settings.compat, cache=self._pose_cache)
            fp = self._known[frame] = fingerprint(posed.hash, {
                **frame_settings(self.scene, frame, self.settings, self.variant, self.base_seed).fingerprint(),
                **self.run})
        return fp

    def __iter__(self) -> Iterator[float]:
        return iter(self.frames)

    def __len__(self) -> int:
        return len(self.frames)


def frame_fingerprints(scene, frames: list[float], settings: RenderSettings, variant: str, base_seed: int,  # noqa: ANN001
                       run: dict[str, Any], pose_cache: dict | None = None) -> FrameFingerprints:
    """The frames' fingerprints (FrameFingerprints: computed as they are asked for)."""
    return FrameFingerprints(scene, frames, settings, variant, base_seed, run, pose_cache)
